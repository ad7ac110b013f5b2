#include "denoising_features.h"

#include <algorithm>
#include <cmath>

#include "direct_light.h"
#include "surface_bsdf.h"

namespace appm {

namespace {

// A path that has looked through this many sharp surfaces stops (Cycles
// follows the path's own bounces; glass between two panes needs four).
constexpr int kMaxSharpBounces = 8;

// Cycles writes a surface's features once diffuse lobes hold more than a
// quarter of its sampling weight, and looks through it otherwise.
constexpr float kDiffuseShareToWrite = 0.25f;

struct Features {
    Vec3 albedo{0, 0, 0}, normal{0, 0, 0};
};

// One camera path's features: emission and the world it sees directly (or
// through sharp surfaces) count as albedo, as in Cycles, which weights them by
// the path's throughput as well as by the sharp surfaces' albedo.
Features trace_features(const PassInput& in, int fx, int fy, uint64_t sample) {
    const Scene& scene = in.scene;
    PixelRay ray = pixel_ray(in, fx, fy, sample);
    SampleStream& samples = ray.samples;
    Vec3 origin = ray.origin, direction = ray.direction;
    float t_far = ray.t_far;
    // The guides' weight (the sharp surfaces' albedo, as Cycles) and the path's
    // own (its BSDF samples): Cycles counts what the path sees lit by both.
    Vec3 throughput{1, 1, 1}, path_weight{1, 1, 1};
    const bool transparent = in.settings.transparent_background;
    Features f;
    RayKind kind = kCameraRay;
    for (int bounce = 0; bounce <= kMaxSharpBounces; ++bounce) {
        RayHit hit = scene.intersect(origin, direction, t_far, kind);
        if (scene.held_out(hit, kind)) break;
        const bool camera_ray = kind == kCameraRay;  // still, straight through Transparent BSDFs
        SurfacePoint sp;
        if (hit.hit()) sp = scene.surface_point(hit, direction, camera_ray);
        f.albedo += throughput * path_weight * emission_along_ray(scene, origin, direction, hit, sp.emission, !camera_ray,
                                                    !(transparent && camera_ray), [](int, float) { return 1.0f; });
        if (!hit.hit()) break;
        const Material& m = *sp.material;
        const Vec3 wo = -direction;
        if (m.is_plain_diffuse()) {
            f.albedo += throughput * plain_diffuse_albedo(m, sp);
            f.normal = in.camera.to_camera_space(sp.shading_normal);
            break;
        }
        SurfaceBsdf bsdf(m, sp, wo, Transport::Radiance);
        const DenoisingSplit split = bsdf.denoising_split();
        if (split.diffuse_share > kDiffuseShareToWrite || split.specular_lobes == 0) {
            f.albedo += throughput * split.diffuse_albedo;
            if (split.diffuse_share > 0) f.normal = in.camera.to_camera_space(sp.shading_normal);
            break;
        }
        // Through the sharp lobes, weighted by their albedo (not by the
        // sample's weight: the guide must not be noisy where the image is not).
        const float u = samples.next1();
        BsdfSample bs = bsdf.sample(split.specular_lobes, u, samples.next2());
        if (is_black(bs.weight)) break;
        throughput *= split.specular_albedo;
        path_weight *= bs.weight;
        if (max_component(throughput) < 1e-4f) break;
        direction = bs.direction;
        kind = ray_kind_after(bs, kind);
        float offset = scene.ray_offset(sp.position);
        origin = sp.position + sp.facing_normal * (bs.transmitted ? -offset : offset);
        t_far = INFINITY;
    }
    return f;
}

// A pixel takes varying_samples where the spread (standard deviation) of its
// first paths' features, in any albedo or normal component, exceeds this:
// an edge or a surface looked through (spreads of 0.1 and more), not a smooth
// texture or bump, whose spread within a pixel is a few thousandths and whose
// 16-path mean is then already within about 0.001.
// TUNE-BY-MEASUREMENT: docs/denoised.md, "The guides at edges".
constexpr float kVaryingSpread = 0.02f;

// Sums of a pixel's paths' features (for their mean), and of their offsets
// from the first path's and those offsets' squares (for their spread: offsets
// keep the sum of squares free of cancellation where the albedo is an
// emitter's or the world's, bright as they are).
struct FeatureSums {
    Features sum, first, offset, offset_square;
    int count = 0;
    void add(const Features& f) {
        if (count++ == 0) first = f;
        sum.albedo += f.albedo, sum.normal += f.normal;
        const Vec3 da = f.albedo - first.albedo, dn = f.normal - first.normal;
        offset.albedo += da, offset.normal += dn;
        offset_square.albedo += da * da, offset_square.normal += dn * dn;
    }
    bool spread_exceeds(float spread) const {
        const float n = static_cast<float>(count);
        const float bound = spread * spread * n;  // sum of squared deviations over n paths
        const Vec3 da = offset_square.albedo - offset.albedo * offset.albedo / n,
                   dn = offset_square.normal - offset.normal * offset.normal / n;
        return std::max({da.x, da.y, da.z, dn.x, dn.y, dn.z}) > bound;
    }
};

}  // namespace

void trace_denoising_feature_rows(const PassInput& in, int samples, int varying_samples, float* albedo, float* normal,
                                  bool bottom_up, int row_begin, int row_end) {
    const int width = in.camera.width(), height = in.camera.height();
    for (int row = row_begin; row < row_end; ++row) {
        for (int column = 0; column < width; ++column) {
            const int fx = column + in.camera.crop_x(), fy = row + in.camera.crop_y();
            FeatureSums sums;
            for (int s = 0; s < samples; ++s) sums.add(trace_features(in, fx, fy, static_cast<uint64_t>(s)));
            const int taken = varying_samples > samples && sums.spread_exceeds(kVaryingSpread)
                                  ? varying_samples : samples;
            for (int s = samples; s < taken; ++s) sums.add(trace_features(in, fx, fy, static_cast<uint64_t>(s)));
            const float scale = 1.0f / static_cast<float>(taken);
            const size_t index = (output_row(row, height, bottom_up) * width + column) * 3;
            const Vec3 a = sums.sum.albedo * scale, n = sums.sum.normal * scale;
            albedo[index] = a.x, albedo[index + 1] = a.y, albedo[index + 2] = a.z;
            normal[index] = n.x, normal[index + 1] = n.y, normal[index + 2] = n.z;
        }
    }
}

}  // namespace appm
