// Step 2 of a pass with direct_light 'SAMPLED': the light that reaches each
// visible point straight from an emitter. One emitter per pixel and pass,
// chosen in proportion to power, one point of it (light_sampling.h), one
// shadow ray. The photon pass then leaves out exactly this light (a photon's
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
};
ShadowedLightSample sample_shadowed_light(const Scene& scene, Vec3 position, Vec3 facing, Vec3 shading,
                                          SampleStream& samples, uint64_t& shadow_rays);

// Sets points[i].direct for the visible points of rows [row_begin, row_end) of
// the crop window; counts the shadow rays traced.
void estimate_direct_light_rows(const DirectLightInput& in, std::vector<VisiblePoint>& points, int row_begin,
                                int row_end, uint64_t& shadow_rays);

}  // namespace appm
