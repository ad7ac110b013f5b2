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

// The F82-tint Fresnel (Hoffman 2019, as Cycles 4.x's metallic): Schlick's
// curve with F0, pulled down near grazing so that at mu = 1/7 it is `tint`
// times Schlick's value.
inline Vec3 f82_tint_b(Vec3 f0, Vec3 tint) {
    const float mu = 1.0f / 7.0f, x = 1.0f - mu;
    const float x5 = x * x * x * x * x;
    Vec3 schlick = f0 + (Vec3{1, 1, 1} - f0) * x5;
    return schlick * (Vec3{1, 1, 1} - tint) * (1.0f / (mu * x5 * x));
}

inline Vec3 glossy_fresnel(const Material& m, float cos_d) {
    if (!m.f82) return m.color;
    float x = std::clamp(1.0f - cos_d, 0.0f, 1.0f);
    float x5 = x * x * x * x * x;
    Vec3 f = m.color + (Vec3{1, 1, 1} - m.color) * x5 - m.f82_b * (cos_d * x5 * x);
    return {std::max(f.x, 0.0f), std::max(f.y, 0.0f), std::max(f.z, 0.0f)};
}

// The cosine-weighted hemispherical average 2 int F(mu) mu dmu, which the
// energy compensation uses as the lobe's Fresnel colour: F0 for the Glossy
// BSDF; F0 20/21 + 1/21 - b / 126 for F82 tint.
inline Vec3 glossy_fresnel_average(const Material& m) {
    if (!m.f82) return m.color;
    return m.color * (20.0f / 21.0f) + Vec3{1, 1, 1} * (1.0f / 21.0f) - m.f82_b * (1.0f / 126.0f);
}

// Cycles' Glossy BSDF of Blender roughness r: alpha = r^2 (r clamped to 1);
// a lobe sharper than kSingularAlpha2 becomes a mirror (constant Fresnel
// only: a metal keeps its angle-dependent Fresnel as a glossy lobe of the
// smallest alpha). `f82_tint` null: the constant colour; else the
// Principled metallic's Specular Tint.
inline Material make_glossy_material(float roughness, Vec3 color, const Vec3* f82_tint = nullptr) {
    Material m;
    m.color = color;
    if (f82_tint) {
        m.f82 = true;
        m.f82_b = f82_tint_b(color, *f82_tint);
    }
    float r = std::clamp(roughness, 0.0f, 1.0f);
    m.alpha = r * r;
    if (m.alpha * m.alpha <= kSingularAlpha2 && !m.f82) {
        m.kind = MaterialKind::Mirror;
        m.alpha = 0;
    } else {
        m.alpha = std::max(m.alpha, std::sqrt(kSingularAlpha2) * 1.01f);  // a smooth metal: the sharpest lobe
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
    Vec3 fresnel = glossy_fresnel(m, dot(wo, normalize(wo + wi)));
    out.f = fresnel * ggx_energy_scale(m.glossy_albedo, o.z, glossy_fresnel_average(m)) * e.f;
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
    // Reflection: wo and wi make the same angle with their half vector.
    Vec3 fresnel = glossy_fresnel(m, dot(o, normalize(o + g.wi)));
    out.weight = fresnel * ggx_energy_scale(m.glossy_albedo, mu, glossy_fresnel_average(m)) * g.weight;
    out.pdf = g.pdf;
    return out;
}

}  // namespace appm
