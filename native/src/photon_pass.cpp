#include "photon_pass.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "bsdf.h"
#include "surface_bsdf.h"

namespace appm {

namespace {

// The surfaces a photon's first flight from its light reaches: from origin +
// direction * t_near on, nearest first, up to the first that casts a shadow
// (seen by shadow rays; with `every`, a light without shadows, all of them),
// at most kMaxSurfacesOnLine. Each hit's distance is measured from origin +
// direction * t_near.
constexpr int kMaxSurfacesOnLine = 64;
int surfaces_on_line(const Scene& scene, Vec3 origin, Vec3 direction, float t_near, bool every,
                     std::array<RayHit, kMaxSurfacesOnLine>& hits, PhotonTraceCounters& counters) {
    int n = 0;
    float travelled = 0;
    Vec3 from = origin + direction * t_near;
    float offset = 0;
    while (n < kMaxSurfacesOnLine) {
        RayHit hit = scene.intersect(from + direction * offset, direction, INFINITY, kAnyRay);
        ++counters.segments;
        if (!hit.hit()) break;
        travelled += offset + hit.distance;
        from = from + direction * (offset + hit.distance);
        const bool casts_shadow = scene.seen_by(hit.triangle, kShadowRay);
        hit.distance = travelled;
        hits[n++] = hit;
        if (!every && casts_shadow) break;
        offset = scene.ray_offset(from);
    }
    return n;
}

}  // namespace

bool emit_scene_photon(const Scene& scene, const EmitterDistribution& distribution, SampleStream& samples,
                       EmittedPhoton& photon, uint32_t& source) {
    if (distribution.empty()) return false;
    float choice_probability;
    source = distribution.sample(samples.next1(), choice_probability);
    photon = emit_photon(scene.emitters()[source], samples);
    photon.power = photon.power / choice_probability;
    return true;
}

bool trace_photons(const Scene& scene, const Settings& settings, const Methods& methods,
                   const EmitterDistribution& emitters, uint64_t first, uint64_t count, uint32_t first_path,
                   uint32_t* sources, std::vector<Photon>& out, PhotonTraceCounters& counters,
                   const std::atomic<bool>& cancel) {
    if (emitters.empty()) return true;
    const uint64_t stream_seed = mix64(settings.seed * 2);
    const float gather_alpha = gather_alpha_of(settings);
    // Final gathering reads a photon by its history (caustic or not): at a
    // surface with lobes of both kinds, the photon takes one kind by its
    // probability, as camera paths do, so that its history is one or the other.
    const bool split_by_kind = gathers_finally(methods);
    for (uint64_t i = first; i < first + count; ++i) {
        if ((i & 255) == 0 && cancel.load(std::memory_order_relaxed)) return false;
        SampleStream samples(stream_seed, i);
        EmittedPhoton emitted;
        uint32_t source = 0;
        emit_scene_photon(scene, emitters, samples, emitted, source);
        const uint32_t path = first_path + static_cast<uint32_t>(i - first);
        sources[i - first] = source;
        Vec3 power = emitted.power;
        if (is_black(power)) continue;
        Vec3 origin = emitted.origin, direction = emitted.direction;
        // Emissive triangles emit from their own surface (and lights may sit on
        // geometry): skip the self-hit at the emission point.
        float t_near = scene.ray_offset(origin);
        const float t_first = t_near;
        bool caustic = true;  // every bounce so far through a continued lobe
        const bool through_everything = !scene.emitters()[source].casts_shadow;
        // Surfaces that cast no shadow are lit and let the light on: the first flight reaches them all.
        const bool through_some = through_everything || scene.has_shadowless_surfaces();
        // Object visibility, read backwards: a photon from surface x reaches y as the camera's path
        // would go from y to x, by a ray of the kind of y's lobe, which must see x. So photons meet
        // whatever any ray sees, and at y the surface they left (`left`, none from the light; a
        // Transparent BSDF passed straight through is not one) must be seen by that lobe's kind.
        int64_t left = -1;
        auto sees_left = [&](RayKind receiving) {
            return left < 0 || scene.seen_by(static_cast<uint32_t>(left), receiving);
        };
        auto soft_falloff = [&](float distance) {
            const float d2 = (distance + t_first) * (distance + t_first);
            return emitted.soft_radius2 > 0 ? d2 / (d2 + emitted.soft_radius2) : 1.0f;
        };
        for (int bounce = 0; bounce <= settings.max_bounces; ++bounce) {
            // Photons stay where visible points gather them: where the
            // photons, not the light samples, count this light.
            const bool deposit = estimator_of(methods, bounce) == Estimator::Photons;
            // What a deposit here carries of `power` (below 1 where power was raised for the scattering).
            float deposit_share = 1;
            RayHit hit;
            if (bounce == 0 && through_some) {
                // A light without shadows, or surfaces without: its first flight reaches every
                // surface on the line up to one that casts a shadow, each taking the photon; it
                // scatters on from one of the n, chosen uniformly, with n times its power.
                std::array<RayHit, kMaxSurfacesOnLine> hits;
                const int n = surfaces_on_line(scene, origin, direction, t_near, through_everything, hits, counters);
                if (n == 0) break;
                // (A light without shadows always draws the choice, as it did before surfaces could cast none.)
                const int chosen =
                    n > 1 || through_everything ? std::min(static_cast<int>(samples.next1() * n), n - 1) : 0;
                for (int k = 0; k < n && deposit; ++k) {
                    if (k == chosen) continue;
                    SurfacePoint other = scene.surface_point(hits[k], direction);
                    const Material& om = *other.material;
                    const bool gathers = om.is_plain_diffuse() ||
                                         SurfaceBsdf(om, other, -direction, Transport::Importance).gather_lobes(gather_alpha);
                    if (gathers)
                        out.push_back({other.position, other.facing_normal,
                                       power * (soft_falloff(hits[k].distance) / scene.opacity(hits[k])),
                                       encode_direction(-direction), path, caustic});
                }
                hit = hits[chosen];
                // The chosen surface's point, from its triangle and barycentrics (surface_point): the
                // distance only weighs the soft falloff.
                power *= static_cast<float>(n);
                deposit_share = 1.0f / static_cast<float>(n);
            } else {
                hit = scene.intersect(origin + direction * t_near, direction, INFINITY, kAnyRay);
                ++counters.segments;
                if (!hit.hit()) break;
            }
            t_near = 0;
            if (bounce == 0) power *= soft_falloff(hit.distance);
            SurfacePoint sp = scene.surface_point(hit, direction);
            const Material& m = *sp.material;
            float offset = scene.ray_offset(sp.position);
            if (m.is_plain_diffuse()) {
                if (!sees_left(kDiffuseRay)) break;
                if (deposit)
                    out.push_back({sp.position, sp.facing_normal, power * (deposit_share / scene.opacity(hit)),
                                   encode_direction(-direction), path, caustic});
                left = hit.triangle;
                caustic = false;
                // The most common surface: Russian roulette on the albedo keeps the power steady.
                Vec3 albedo = plain_diffuse_albedo(m, sp);
                float survive = std::min(1.0f, max_component(albedo));
                if (!(survive > 0) || samples.next1() >= survive) break;
                power *= albedo * (1.0f / survive);
                direction = Frame(sp.shading_normal).to_world(sample_cosine_hemisphere(samples.next2()));
                if (dot(direction, sp.facing_normal) <= 0) break;
                origin = sp.position + sp.facing_normal * offset;
                continue;
            }
            SurfaceBsdf bsdf(m, sp, -direction, Transport::Importance);
            const uint32_t gathered = bsdf.gather_lobes(gather_alpha);
            if (deposit && gathered && sees_left(kDiffuseRay))
                out.push_back({sp.position, sp.facing_normal, power * (deposit_share / scene.opacity(hit)),
                               encode_direction(-direction), path, caustic});
            float u = samples.next1();  // the lobe, and a glass lobe's reflection or refraction
            uint32_t lobes = m.all_lobes();
            float branch_probability = 1;
            if (split_by_kind && gathered) {
                const uint32_t continued = lobes & ~gathered;
                const float p_gathered = bsdf.probability(gathered);
                if (!continued) {
                    caustic = false;
                } else if (u < p_gathered) {
                    branch_probability = p_gathered;
                    u /= p_gathered;
                    lobes = gathered;
                    caustic = false;
                } else {
                    branch_probability = 1 - p_gathered;
                    u = (u - p_gathered) / branch_probability;
                    lobes = continued;
                }
            }
            BsdfSample bs = bsdf.sample(lobes, u, samples.next2());
            bs.weight *= 1.0f / branch_probability;
            // Russian roulette on the sample's weight keeps the photon power steady.
            float survive = std::min(1.0f, max_component(bs.weight));
            if (!(survive > 0) || samples.next1() >= survive) break;
            power *= bs.weight * (1.0f / survive);
            if (!bs.unbent) {
                if (!sees_left(ray_kind_after(bs, kDiffuseRay))) break;
                left = hit.triangle;
            }
            direction = bs.direction;
            origin = sp.position + sp.facing_normal * (bs.transmitted ? -offset : offset);
            if (is_black(power)) break;
        }
    }
    return true;
}

}  // namespace appm
