#include "direct_light.h"

#include <algorithm>
#include <cmath>

#include "bsdf.h"
#include "light_sampling.h"
#include "surface_bsdf.h"

namespace appm {

namespace {
// Keeps the direct-light samples independent of the camera (seed * 2 + 1) and
// photon (seed * 2) streams.
constexpr uint64_t kDirectLightStream = 0x9e6c63d0676a9a99ull;
}  // namespace

ShadowedLightSample sample_shadowed_light(const Scene& scene, Vec3 position, Vec3 facing, Vec3 shading,
                                          SampleStream& samples, uint64_t& shadow_rays, bool without_world,
                                          const Sample3* first) {
    ShadowedLightSample out;
    // The emitter by its importance at this receiver (light_tree.h), and the
    // point on it, from one stratified triple.
    Sample3 s = first ? *first : samples.next3();
    LightChoice choice = scene.light_tree().choose(scene.emitters(), position, shading, s.w, without_world);
    if (choice.emitter < 0) return out;
    const float choice_probability = choice.probability;
    const Emitter& emitter = scene.emitters()[choice.emitter];
    out.emitter = &emitter;
    LightSample ls = sample_light(emitter, position, shading, {s.u, s.v});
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
    if (emitter.casts_shadow) {
        ++shadow_rays;
        if (t_far > 0 && scene.occluded(origin, direction, t_far)) return out;
    }
    out.direction = ls.direction;
    out.irradiance = ls.irradiance * (1.0f / choice_probability);
    out.pdf = ls.pdf * choice_probability;
    return out;
}

float bsdf_hit_weight(const Scene& scene, int emitter, Vec3 from, Vec3 normal, Vec3 direction, float distance,
                      float bsdf_pdf, bool without_world) {
    float light_density = scene.light_tree().probability(scene.emitters(), emitter, from, normal, without_world) *
                          light_pdf(scene.emitters()[emitter], from, normal, direction, distance);
    return power_heuristic(bsdf_pdf, light_density);
}

Vec3 reflected_direct_light(const Scene& scene, const SurfaceBsdf& bsdf, uint32_t lobes, Vec3 position, Vec3 facing,
                            Vec3 shading, SampleStream& samples, uint64_t& rays, const Sample3* first) {
    Vec3 direct{0, 0, 0};
    const bool bsdf_sampled = bsdf.has_smooth_lobe(lobes) && !bsdf.diffuse_only(lobes);
    // A point that samples its BSDF takes the uniform world by those samples
    // alone: its density is near the BSDF's already, and a light sample spent
    // on the world would mostly be weighted away, leaving the passes that
    // chose it without the other lights (measured: 30% relative noise per
    // pass on the default cube's Principled BSDF under the grey world, 1% without).
    // A world with a map (a sun in an HDRI) needs its light samples there too.
    const bool without_world = bsdf_sampled && !scene.world_has_map();
    // Rough glass also passes light from the far side: a second light
    // sample there (its own strategy, with the normals turned), against
    // which refracted BSDF samples are weighted.
    const bool far_side = bsdf.refracts_smoothly(lobes);
    for (int side = 0; side < (far_side ? 2 : 1); ++side) {
        const float sign = side == 0 ? 1.0f : -1.0f;
        ShadowedLightSample ls = sample_shadowed_light(scene, position, facing * sign, shading * sign, samples, rays,
                                                       without_world, side == 0 ? first : nullptr);
        if (is_black(ls.irradiance)) continue;
        BsdfEvaluation e = bsdf.evaluate(ls.direction, lobes);
        direct += e.f * ls.irradiance * (bsdf_sampled ? light_sample_weight(ls, e.pdf) : 1.0f);
    }
    if (!bsdf_sampled) return direct;
    // The light sample seldom falls in a sharp lobe, the BSDF sample seldom meets a small light.
    BsdfSample bs = bsdf.sample(lobes, samples.next1(), samples.next2());
    if (is_black(bs.weight)) return direct;
    Vec3 origin = position + facing * (bs.transmitted ? -scene.ray_offset(position) : scene.ray_offset(position));
    ++rays;
    RayHit hit = scene.intersect(origin, bs.direction, INFINITY, ray_kind_after(bs, kTransmissionRay));
    direct += bs.weight * emission_along_ray(scene, origin, bs.direction, hit, scene.emission_at(hit, bs.direction),
                                             true, true, [&](int emitter, float distance) {
                                                 // A delta direction is the continuation's to count
                                                 // (no light sample finds it); a refracted one is
                                                 // weighted against the far side's light sample.
                                                 if (bs.delta) return 0.0f;
                                                 if (!combined_with_bsdf_samples(scene.emitters()[emitter]))
                                                     return 0.0f;
                                                 return bsdf_hit_weight(scene, emitter, position,
                                                                        bs.transmitted ? -shading : shading,
                                                                        bs.direction, distance, bs.pdf,
                                                                        without_world);
                                             });
    return direct;
}

namespace {
// The emitters a Lambert point's BSDF sample is combined with: those a ray
// can meet, except a point light's soft falloff, whose light samples follow
// Blender's model (a disk facing each receiver, E = I cos / (d^2 + r^2)) and
// not the sphere a ray meets: combining the two would mix two integrals, and
// its rare BSDF hits on a small bright sphere are fireflies. It is taken by
// its light samples alone; so is the uniform world, whose light samples are
// already cosine-weighted (exact at a Lambert point: a BSDF sample would only
// add the light choice's noise). A world with a map is combined: its light
// samples follow the map, not the cosine.
bool lambert_bsdf_samples(const Emitter& e) {
    return combined_with_bsdf_samples(e) && !(e.kind == Emitter::Kind::World && !e.environment) &&
           !(e.kind == Emitter::Kind::Point && e.soft_falloff);
}
}  // namespace

Vec3 lambert_direct_light(const Scene& scene, Vec3 position, Vec3 facing, Vec3 shading, SampleStream& samples,
                          uint64_t& rays, const Sample3& first, bool bsdf_sampled, bool mapped) {
    auto shadowing = [&](Vec3 direction) { return mapped ? bump_shadowing_term(facing, shading, direction, true) : 1.0f; };
    // Returned as E, the cosine-weighted integral of the incoming light (the
    // caller's weight holds colour / pi).
    Vec3 irradiance{0, 0, 0};
    ShadowedLightSample ls = sample_shadowed_light(scene, position, facing, shading, samples, rays, false, &first);
    if (!is_black(ls.irradiance)) {
        const float bsdf_pdf = std::max(dot(ls.direction, shading), 0.0f) * (1.0f / kPi);
        const bool combined = bsdf_sampled && lambert_bsdf_samples(*ls.emitter) && ls.pdf > 0;
        irradiance += ls.irradiance * ((combined ? power_heuristic(ls.pdf, bsdf_pdf) : 1.0f) * shadowing(ls.direction));
    }
    if (!bsdf_sampled) return irradiance;
    const Vec3 direction = Frame(shading).to_world(sample_cosine_hemisphere(samples.next2()));
    const float cosine = dot(direction, shading);
    if (!(cosine > 0) || dot(direction, facing) <= 0) return irradiance;
    const float pdf = cosine * (1.0f / kPi);
    const Vec3 origin = position + facing * scene.ray_offset(position);
    ++rays;
    RayHit hit = scene.intersect(origin, direction, INFINITY, kDiffuseRay);
    // cos / pdf = pi: E takes pi L per sample.
    irradiance += kPi * shadowing(direction) * emission_along_ray(scene, origin, direction, hit, scene.emission_at(hit, direction), true, true,
                                           [&](int emitter, float distance) {
                                               if (!lambert_bsdf_samples(scene.emitters()[emitter])) return 0.0f;
                                               return bsdf_hit_weight(scene, emitter, position, shading, direction,
                                                                      distance, pdf, false);
                                           });
    return irradiance;
}

bool lambert_points_sample_bsdf(const Scene& scene) {
    // Near an emitter with a size (a corner of emitting walls, a lamp over a
    // table) a light sample alone has unbounded variance. (any_of: an
    // emissive mesh answers at its first triangle.)
    const std::vector<Emitter>& emitters = scene.emitters();
    return std::any_of(emitters.begin(), emitters.end(), lambert_bsdf_samples);
}

Vec3 visible_point_direct_light(const Scene& scene, const VisiblePoint& vp, SampleStream& samples, uint64_t& rays,
                                const Sample3& first, bool lambert_bsdf_sampled) {
    if (!vp.material)
        return vp.weight * lambert_direct_light(scene, vp.position, vp.normal, vp.shading_normal, samples, rays,
                                                first, lambert_bsdf_sampled, vp.mapped_normal);
    SurfaceBsdf bsdf(*vp.material, visible_surface_point(vp), vp.outgoing, Transport::Radiance);
    return vp.weight * reflected_direct_light(scene, bsdf, vp.lobes, vp.position, vp.normal, vp.shading_normal,
                                              samples, rays, &first);
}

void estimate_direct_light_rows(const PassInput& in, VisiblePoint* points, const RowBlock& block,
                                uint64_t& shadow_rays) {
    const Scene& scene = in.scene;
    if (scene.light_tree().empty()) return;
    const uint64_t stream_seed = mix64(mix64(in.settings.seed) ^ kDirectLightStream);
    const bool bsdf_sampled_too = lambert_points_sample_bsdf(scene);
    for (int row = block.row_begin; row < block.row_end; ++row) {
        for (int column = 0; column < block.width; ++column) {
            VisiblePoint& vp = points[block.local(row, column)];
            vp.direct = {0, 0, 0};
            // (direct_done: the camera pass took it, the material being split between its branches.)
            if (!vp.valid || vp.direct_done) continue;
            // One sequence per pixel (of the full frame), indexed by pass: the
            // light points are stratified over passes.
            int fx = column + in.camera.crop_x(), fy = row + in.camera.crop_y();
            SampleStream samples = pixel_samples(stream_seed, in, fx, fy);
            // The first light sample from the camera ray's point (its jitter's companions).
            const Sample3 first = camera_samples(in, fx, fy).next5().light;
            vp.direct = visible_point_direct_light(scene, vp, samples, shadow_rays, first, bsdf_sampled_too);
        }
    }
}

}  // namespace appm
