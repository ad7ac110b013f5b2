// Step 2 of a pass with direct_light 'SAMPLED': the light that reaches each
// visible point straight from an emitter. One emitter per pixel and pass,
// chosen in proportion to power, one point of it (light_sampling.h), one
// shadow ray. Glossy points add a BSDF sample that may meet an emitter, and
// the two are combined by multiple importance sampling (power heuristic): a
// light sample seldom falls in a sharp lobe, a BSDF sample seldom meets a
// small light. The photon pass then leaves out exactly this light (a photon's
// first hit straight from an emitter), so nothing is counted twice.
#pragma once
#include <cstdint>
#include <vector>

#include "camera.h"
#include "progressive_statistics.h"
#include "scene.h"
#include "settings.h"

namespace appm {

struct DirectLightInput {
    const Scene& scene;
    const Camera& camera;
    const Settings& settings;
    uint64_t pass_index;
};

// One light sample with its shadow ray, from a point with geometric normal
// `facing` and shading normal `shading` (both on the side the light must
// arrive from). `light` is the unoccluded incident direction; `irradiance`
// is Li cos / (pdf * choice probability), black when occluded or invalid.
struct ShadowedLightSample {
    Vec3 direction;
    Vec3 irradiance;
    const Emitter* emitter = nullptr;
    float pdf = 0;  // solid-angle density of direction, choice probability included (0: a delta light)
};
ShadowedLightSample sample_shadowed_light(const Scene& scene, Vec3 position, Vec3 facing, Vec3 shading,
                                          SampleStream& samples, uint64_t& shadow_rays);

// Veach's power heuristic for one sample of each of two strategies.
inline float power_heuristic(float pdf, float other) {
    float a = pdf * pdf, b = other * other;
    return a + b > 0 ? a / (a + b) : 0.0f;
}

// The MIS weight of emitter `emitter` met at `distance` by a ray sampled from
// a glossy lobe with density bsdf_pdf, at `from` with shading normal `normal`,
// against the light sample that could have chosen the same direction.
float bsdf_hit_weight(const Scene& scene, int emitter, Vec3 from, Vec3 normal, Vec3 direction, float distance,
                      float bsdf_pdf);

// The light sample's MIS weight at a glossy point: 1 for lights that BSDF
// sampling cannot meet.
inline float light_sample_weight(const ShadowedLightSample& ls, float bsdf_pdf) {
    return found_by_bsdf_sampling(*ls.emitter) && ls.pdf > 0 ? power_heuristic(ls.pdf, bsdf_pdf) : 1.0f;
}

// Sets points[i].direct for the visible points of rows [row_begin, row_end) of
// the crop window; counts the shadow rays traced.
void estimate_direct_light_rows(const DirectLightInput& in, std::vector<VisiblePoint>& points, int row_begin,
                                int row_end, uint64_t& shadow_rays);

}  // namespace appm
