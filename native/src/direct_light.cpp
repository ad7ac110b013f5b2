#include "direct_light.h"

#include <algorithm>
#include <cmath>

#include "glossy_bsdf.h"
#include "light_sampling.h"

namespace appm {

namespace {
// Keeps the direct-light samples independent of the camera (seed * 2 + 1) and
// photon (seed * 2) streams.
constexpr uint64_t kDirectLightStream = 0x9e6c63d0676a9a99ull;
}  // namespace

ShadowedLightSample sample_shadowed_light(const Scene& scene, Vec3 position, Vec3 facing, Vec3 shading,
                                          SampleStream& samples, uint64_t& shadow_rays) {
    ShadowedLightSample out;
    const EmitterDistribution& distribution = scene.emitter_distribution();
    float choice_probability;
    const Emitter& emitter = scene.emitters()[distribution.sample(samples.next1(), choice_probability)];
    out.emitter = &emitter;
    LightSample ls = sample_light(emitter, position, shading, samples.next2());
    // The light must also arrive on the geometric side the camera sees.
    if (!ls.valid() || dot(ls.direction, facing) <= 0) return out;
    Vec3 origin = position + facing * scene.ray_offset(position);
    Vec3 direction = ls.direction;
    float t_far = INFINITY;
    if (std::isfinite(ls.distance)) {
        // Aim at the light's point from the offset origin (a parallel ray
        // would meet a grazing light plane early, by offset / cos), and stop
        // short of it: lights may lie on geometry, emissive triangles are geometry.
        Vec3 target = position + ls.direction * ls.distance;
        Vec3 to_target = target - origin;
        float distance = length(to_target);
        direction = to_target / distance;
        t_far = distance - std::max(scene.ray_offset(target), 1e-4f * distance);
    }
    ++shadow_rays;
    if (t_far > 0 && scene.occluded(origin, direction, t_far)) return out;
    out.direction = ls.direction;
    out.irradiance = ls.irradiance * (1.0f / choice_probability);
    return out;
}

void estimate_direct_light_rows(const DirectLightInput& in, std::vector<VisiblePoint>& points, int row_begin,
                                int row_end, uint64_t& shadow_rays) {
    const Scene& scene = in.scene;
    const EmitterDistribution& distribution = scene.emitter_distribution();
    if (distribution.empty()) return;
    const int width = in.camera.width();
    const uint64_t stream_seed = mix64(mix64(in.settings.seed) ^ kDirectLightStream);
    for (int row = row_begin; row < row_end; ++row) {
        for (int column = 0; column < width; ++column) {
            VisiblePoint& vp = points[static_cast<size_t>(row) * width + column];
            vp.direct = {0, 0, 0};
            if (!vp.valid) continue;
            // One sequence per pixel (of the full frame), indexed by pass: the
            // light points are stratified over passes.
            int fx = column + in.camera.crop_x(), fy = row + in.camera.crop_y();
            SampleStream samples(stream_seed ^ mix64((static_cast<uint64_t>(fy) << 32) | static_cast<uint32_t>(fx)),
                                 in.pass_index);
            ShadowedLightSample ls =
                sample_shadowed_light(scene, vp.position, vp.normal, vp.shading_normal, samples, shadow_rays);
            if (is_black(ls.irradiance)) continue;
            if (vp.glossy) {
                // The full BSDF between the camera's and the light's directions.
                vp.direct = vp.weight * evaluate_glossy(*vp.glossy, vp.shading_normal, vp.outgoing, ls.direction).f *
                            ls.irradiance;
            } else {
                // Lambert: (throughput * colour / pi) * E.
                vp.direct = vp.weight * ls.irradiance;
            }
        }
    }
}

}  // namespace appm
