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

#include "pass_input.h"
#include "progressive_statistics.h"

namespace appm {

// One light sample with its shadow ray, from a point with geometric normal
// `facing` and shading normal `shading` (both on the side the light must
// arrive from). `light` is the unoccluded incident direction; `irradiance`
// is Li cos / (pdf * choice probability), black when occluded (unless the
// light casts no shadow) or invalid.
struct ShadowedLightSample {
    Vec3 direction;
    Vec3 irradiance;
    const Emitter* emitter = nullptr;
    float pdf = 0;  // solid-angle density of direction, choice probability included (0: a delta light)
};
// without_world: the light tree leaves out the (uniform) world, which the
// receiver's BSDF samples take alone.
// first: the triple to draw with instead of the stream's next (the visible
// point's first light sample, drawn with the camera ray's jitter).
ShadowedLightSample sample_shadowed_light(const Scene& scene, Vec3 position, Vec3 facing, Vec3 shading,
                                          SampleStream& samples, uint64_t& shadow_rays, bool without_world = false,
                                          const Sample3* first = nullptr);

// Veach's power heuristic for one sample of each of two strategies.
inline float power_heuristic(float pdf, float other) {
    float a = pdf * pdf, b = other * other;
    return a + b > 0 ? a / (a + b) : 0.0f;
}

// The emitted radiance a ray from `origin` (already off its surface) meets:
// every area or sphere light before its hit (with `lights`), the emission
// `hit_emission` of the triangle it hits (Scene::emission_at: textured
// emission varies over a triangle), and the world where it misses (with
// `world`), each times weight(emitter index, distance).
template <typename Weight>
Vec3 emission_along_ray(const Scene& scene, Vec3 origin, Vec3 direction, const RayHit& hit, Vec3 hit_emission,
                        bool lights, bool world, Weight&& weight) {
    Vec3 sum{0, 0, 0};
    const std::vector<Emitter>& emitters = scene.emitters();
    if (lights)
        for_each_visible_light(emitters, scene.light_emitter_count(), origin, direction,
                               hit.hit() ? hit.distance : INFINITY,
                               [&](int index, float distance) { sum += emitters[index].radiance * weight(index, distance); });
    if (hit.hit()) {
        int index = scene.triangle_emitter(hit.triangle);
        if (index >= 0) sum += hit_emission * weight(index, hit.distance);
    } else if (world) {
        // (A scene without geometry has no world emitter to sample: nothing to weight against.)
        int index = scene.world_emitter();
        sum += scene.world_radiance(direction) * (index >= 0 ? weight(index, INFINITY) : 1.0f);
    }
    return sum;
}

// The MIS weight of emitter `emitter` met at `distance` by a ray sampled from
// a BSDF with density bsdf_pdf, at `from` with shading normal `normal`,
// against the light sample that could have chosen the same direction.
float bsdf_hit_weight(const Scene& scene, int emitter, Vec3 from, Vec3 normal, Vec3 direction, float distance,
                      float bsdf_pdf, bool without_world);

// Whether a light's samples are combined with BSDF samples by MIS: for
// lights that BSDF sampling can meet, except those that cast no shadow. A BSDF
// sample meets those only in front of the first surface it hits, where their
// light samples reach every surface: they are taken by their light samples alone.
inline bool combined_with_bsdf_samples(const Emitter& e) { return found_by_bsdf_sampling(e) && e.casts_shadow; }

// The light sample's MIS weight at a point that also samples its BSDF: 1
// for lights that are not combined with BSDF samples.
inline float light_sample_weight(const ShadowedLightSample& ls, float bsdf_pdf) {
    return combined_with_bsdf_samples(*ls.emitter) && ls.pdf > 0 ? power_heuristic(ls.pdf, bsdf_pdf) : 1.0f;
}

// The direct irradiance E at a Lambert point (its BSDF colour / pi is the
// caller's): the light sample `first`, and with bsdf_sampled a cosine-weighted
// BSDF sample too, combined by the power heuristic.
// `mapped`: the shading normal is a normal map's (bump_shadowing_term, the facing normal standing in
// for the mesh's own).
Vec3 lambert_direct_light(const Scene& scene, Vec3 position, Vec3 facing, Vec3 shading, SampleStream& samples,
                          uint64_t& rays, const Sample3& first, bool bsdf_sampled, bool mapped);

class SurfaceBsdf;

// The direct light that the lobes `lobes` of `bsdf` reflect towards its view
// at a point: one light sample and one BSDF sample of those lobes (its ray
// may meet an emitter), combined by MIS; the BSDF sample only where a lobe
// is not Lambert. Conditional on `lobes`: the caller weighs it.
Vec3 reflected_direct_light(const Scene& scene, const SurfaceBsdf& bsdf, uint32_t lobes, Vec3 position, Vec3 facing,
                            Vec3 shading, SampleStream& samples, uint64_t& rays, const Sample3* first = nullptr);

// Whether Lambert points add a cosine-weighted BSDF sample to their light
// sample (lambert_direct_light): where the scene has an emitter with a size
// (area, sphere, emissive triangles).
bool lambert_points_sample_bsdf(const Scene& scene);

// The direct light a visible point reflects towards its path (its weight
// included): lambert_direct_light or reflected_direct_light by its lobes.
Vec3 visible_point_direct_light(const Scene& scene, const VisiblePoint& vp, SampleStream& samples, uint64_t& rays,
                                const Sample3& first, bool lambert_bsdf_sampled);

// Sets the direct light of the block's visible points (points[block.local(row,
// column)]); counts the shadow rays traced.
void estimate_direct_light_rows(const PassInput& in, VisiblePoint* points, const RowBlock& block,
                                uint64_t& shadow_rays);

}  // namespace appm
