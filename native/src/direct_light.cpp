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
    out.pdf = ls.pdf * choice_probability;
    return out;
}

namespace {

// The BSDF-sampled half of the direct light at a glossy visible point: the
// emitter the sampled ray meets first (an area or sphere light, an emissive
// triangle, or the world), weighted against the light sample's density.
Vec3 glossy_direct_by_bsdf_sample(const Scene& scene, const VisiblePoint& vp, Sample2 s, uint64_t& rays) {
    BsdfSample bs = sample_glossy(*vp.glossy, vp.shading_normal, vp.outgoing, s, CompensationAt::Outgoing);
    if (is_black(bs.weight) || dot(bs.direction, vp.normal) <= 0) return {0, 0, 0};
    Vec3 origin = vp.position + vp.normal * scene.ray_offset(vp.position);
    ++rays;
    RayHit hit = scene.intersect(origin, bs.direction, INFINITY);
    const std::vector<Emitter>& emitters = scene.emitters();
    VisibleLight light = nearest_visible_light(emitters, origin, bs.direction, hit.hit() ? hit.distance : INFINITY);
    int index = light.index;
    float distance = light.distance;
    Vec3 radiance;
    if (index >= 0) {
        radiance = emitters[index].radiance;
    } else if (hit.hit()) {
        index = scene.triangle_emitter(hit.triangle);
        if (index < 0) return {0, 0, 0};
        radiance = emitters[index].radiance;
        distance = hit.distance;
    } else {
        index = scene.world_emitter();
        if (index < 0) return {0, 0, 0};
        radiance = scene.world_radiance();
        distance = INFINITY;
    }
    return vp.weight * bs.weight * radiance *
           bsdf_hit_weight(scene, index, vp.position, vp.shading_normal, bs.direction, distance, bs.pdf);
}

}  // namespace

float bsdf_hit_weight(const Scene& scene, int emitter, Vec3 from, Vec3 normal, Vec3 direction, float distance,
                      float bsdf_pdf) {
    float light_density = scene.emitter_distribution().probability(static_cast<uint32_t>(emitter)) *
                          light_pdf(scene.emitters()[emitter], from, normal, direction, distance);
    return power_heuristic(bsdf_pdf, light_density);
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
            if (vp.glossy) {
                // The full BSDF between the camera's and the light's directions,
                // MIS-weighted where a BSDF sample could have found the light too.
                if (!is_black(ls.irradiance)) {
                    BsdfEvaluation e = evaluate_glossy(*vp.glossy, vp.shading_normal, vp.outgoing, ls.direction);
                    vp.direct = vp.weight * e.f * ls.irradiance * light_sample_weight(ls, e.pdf);
                }
                vp.direct += glossy_direct_by_bsdf_sample(scene, vp, samples.next2(), shadow_rays);
            } else if (!is_black(ls.irradiance)) {
                // Lambert: (throughput * colour / pi) * E.
                vp.direct = vp.weight * ls.irradiance;
            }
        }
    }
}

}  // namespace appm
