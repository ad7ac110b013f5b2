// The Glossy BSDF in world space (Cycles' Glossy with the default
// multiscatter GGX): a GGX lobe about the shading normal, tinted by the
// colour, with the energy compensation of microfacet.h. Used by the camera
// pass (to continue sharp lobes and to stop at rough ones), direct light,
// the gather (each photon's direction against the camera's) and the photon
// pass (photons scatter by the same sampling).
#pragma once
#include "bsdf.h"
#include "microfacet.h"

namespace appm {

// Cycles' Glossy BSDF of Blender roughness r: alpha = r^2 (r clamped to 1);
// a lobe sharper than kSingularAlpha2 becomes a mirror.
inline Material make_glossy_material(float roughness, Vec3 color) {
    Material m;
    m.color = color;
    float r = std::clamp(roughness, 0.0f, 1.0f);
    m.alpha = r * r;
    if (m.alpha * m.alpha <= kSingularAlpha2) {
        m.kind = MaterialKind::Mirror;
        m.alpha = 0;
    } else {
        m.kind = MaterialKind::Glossy;
        m.glossy_albedo = GgxAlbedoTable(m.alpha);
    }
    return m;
}

struct BsdfEvaluation {
    Vec3 f;           // the BSDF value (no cosine)
    float pdf = 0;    // solid-angle density with which sample_glossy picks wi
};

// f(wo, wi) for outgoing wo (towards the viewer) and incident wi (towards the
// light), both unit and away from the surface; n is the shading normal on
// wo's side.
inline BsdfEvaluation evaluate_glossy(const Material& m, Vec3 n, Vec3 wo, Vec3 wi) {
    Frame frame(n);
    Vec3 o = frame.to_local(wo), i = frame.to_local(wi);
    GgxEvaluation e = evaluate_ggx(o, i, m.alpha * m.alpha);
    BsdfEvaluation out;
    if (e.f <= 0) return out;
    out.f = m.color * ggx_energy_scale(m.glossy_albedo, o.z, m.color) * e.f;
    out.pdf = e.pdf;
    return out;
}

struct BsdfSample {
    Vec3 direction;  // wi, world space
    Vec3 weight;     // f cos_i / pdf; black when the sample failed
    float pdf = 0;
};

// Samples wi given wo by the visible normals. `scale_at` says at which of the
// two directions the energy compensation is read: the camera side sees it at
// wo; a photon (which travels the other way: wo is where it came from) sees it
// at the direction it leaves in, so the weight matches evaluate_glossy with
// the arguments swapped.
enum class CompensationAt { Outgoing, Sampled };

inline BsdfSample sample_glossy(const Material& m, Vec3 n, Vec3 wo, Sample2 s, CompensationAt at) {
    Frame frame(n);
    Vec3 o = frame.to_local(wo);
    GgxSample g = sample_ggx(o, m.alpha, s);
    BsdfSample out;
    if (g.weight <= 0) return out;
    float mu = at == CompensationAt::Outgoing ? o.z : g.wi.z;
    out.direction = frame.to_world(g.wi);
    out.weight = m.color * ggx_energy_scale(m.glossy_albedo, mu, m.color) * g.weight;
    out.pdf = g.pdf;
    return out;
}

}  // namespace appm
