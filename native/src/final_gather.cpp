#include "final_gather.h"

#include <cmath>

#include "bsdf.h"
#include "camera_pass.h"
#include "direct_light.h"
#include "surface_bsdf.h"

namespace appm {

namespace {
// Keeps the final-gather samples independent of the camera, photon and
// direct-light streams.
constexpr uint64_t kFinalGatherStream = 0x5851f42d4c957f2dull;
}  // namespace

void trace_final_gather_rows(const PassInput& in, const VisiblePoint* points, VisiblePoint* gather_points,
                             const RowBlock& block, bool with_direct_light, uint64_t& rays) {
    const Scene& scene = in.scene;
    const uint64_t stream_seed = mix64(mix64(in.settings.seed) ^ kFinalGatherStream);
    const bool lambert_bsdf_sampled = lambert_points_sample_bsdf(scene);
    const bool has_light = !scene.light_tree().empty();
    for (int row = block.row_begin; row < block.row_end; ++row) {
        for (int column = 0; column < block.width; ++column) {
            const size_t index = block.local(row, column);
            const VisiblePoint& x = points[index];
            VisiblePoint y;
            if (x.valid) {
                int fx = column + in.camera.crop_x(), fy = row + in.camera.crop_y();
                SampleStream samples = pixel_samples(stream_seed, in, fx, fy);
                // The direction by x's gathering lobes (x.weight holds the path to x).
                Vec3 direction, throughput;
                RayKind kind = kDiffuseRay;
                if (!x.material) {
                    // Lambert, its colour / pi in the weight: f cos / pdf = colour.
                    direction = Frame(x.shading_normal).to_world(sample_cosine_hemisphere(samples.next2()));
                    throughput = dot(direction, x.normal) > 0 ? x.weight * kPi : Vec3{0, 0, 0};
                } else {
                    SurfaceBsdf bsdf(*x.material, visible_surface_point(x), x.outgoing, Transport::Radiance);
                    const float u = samples.next1();
                    BsdfSample bs = bsdf.sample(x.lobes, u, samples.next2());
                    direction = bs.direction;
                    kind = ray_kind_after(bs, kDiffuseRay);
                    throughput = dot(direction, x.normal) > 0 ? x.weight * bs.weight : Vec3{0, 0, 0};
                }
                if (!is_black(throughput)) {
                    const Vec3 origin = x.position + x.normal * scene.ray_offset(x.position);
                    PathStart start{origin, direction, INFINITY, throughput, 0.0f, false, kind};
                    follow_to_gather_point(in, start, samples, y, rays);
                    if (with_direct_light && y.valid && !y.direct_done && has_light)
                        y.direct = visible_point_direct_light(scene, y, samples, rays, samples.next3(),
                                                              lambert_bsdf_sampled);
                }
            }
            gather_points[index] = y;
        }
    }
}

}  // namespace appm
