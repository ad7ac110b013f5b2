// The surface models: Lambert, ideal mirror, smooth dielectric, and GGX
// glossy reflection (microfacet.h, glossy_bsdf.h). Directions point away from
// the surface unless named `incoming` (which points towards it, along the
// travelling ray).
#pragma once
#include <algorithm>
#include <cmath>

#include "microfacet.h"
#include "sampler.h"
#include "vec3.h"

namespace appm {

// Metal is an input kind only (the Principled BSDF's metallic): the scene
// stores it as Glossy with the F82-tint Fresnel.
enum class MaterialKind : int { Diffuse = 0, Mirror = 1, Glass = 2, Glossy = 3, Metal = 4 };

struct Material {
    MaterialKind kind = MaterialKind::Diffuse;
    Vec3 color{0.8f, 0.8f, 0.8f};  // albedo (diffuse) or tint (mirror, glass, glossy)
    float ior = 1.45f;
    float alpha = 0;  // GGX roughness (glossy): Blender's roughness squared
    GgxAlbedoTable glossy_albedo;  // E(mu) for alpha (glossy only)
    // Glossy Fresnel: the constant colour (Glossy BSDF), or the F82-tint
    // conductor of the Principled BSDF's metallic (Cycles 4.x), F0 = colour,
    // F(mu) = Schlick(F0, mu) - f82_b mu (1 - mu)^6.
    bool f82 = false;
    Vec3 f82_b{0, 0, 0};
    Vec3 emission{0, 0, 0};  // radiance, emitted on both sides
    bool emits() const { return !is_black(emission); }
    // A diffuse base that reflects anything: where camera paths stop.
    bool has_diffuse_base() const { return kind == MaterialKind::Diffuse && !is_black(color); }
    // A glossy lobe rough enough to gather photons at: alpha at least
    // gather_alpha (Settings::glossy_gather_roughness squared).
    bool gathers_glossy(float gather_alpha) const {
        return kind == MaterialKind::Glossy && alpha >= gather_alpha && !is_black(color);
    }
};

// Cosine-weighted direction about +Z (Malley: uniform disk, lifted). pdf = cos / pi.
inline Vec3 sample_cosine_hemisphere(Sample2 s) {
    // Concentric mapping of the square to the disk keeps the stratification.
    float a = 2.0f * s.u - 1.0f, b = 2.0f * s.v - 1.0f;
    float r, phi;
    if (a == 0 && b == 0) {
        r = 0;
        phi = 0;
    } else if (a * a > b * b) {
        r = a;
        phi = (kPi / 4) * (b / a);
    } else {
        r = b;
        phi = (kPi / 2) - (kPi / 4) * (a / b);
    }
    float x = r * std::cos(phi), y = r * std::sin(phi);
    float z = std::sqrt(std::max(0.0f, 1.0f - x * x - y * y));
    return {x, y, z};
}

// Uniform direction on the unit sphere. pdf = 1 / (4 pi).
inline Vec3 sample_uniform_sphere(Sample2 s) {
    float z = 1.0f - 2.0f * s.u;
    float r = std::sqrt(std::max(0.0f, 1.0f - z * z));
    float phi = 2.0f * kPi * s.v;
    return {r * std::cos(phi), r * std::sin(phi), z};
}

// Uniform point on the unit disk (concentric mapping). pdf = 1 / pi.
inline void sample_unit_disk(Sample2 s, float& x, float& y) {
    Vec3 d = sample_cosine_hemisphere(s);
    x = d.x;
    y = d.y;
}

// Unpolarised Fresnel reflectance of a smooth dielectric. cos_incident > 0:
// arriving from the outside (index 1) onto a medium of index `ior`;
// cos_incident < 0: from inside. Returns 1 under total internal reflection.
inline float fresnel_dielectric(float cos_incident, float ior) {
    float eta = ior;
    if (cos_incident < 0) {
        eta = 1.0f / eta;
        cos_incident = -cos_incident;
    }
    float sin2_t = (1.0f - cos_incident * cos_incident) / (eta * eta);
    if (sin2_t >= 1.0f) return 1.0f;
    float cos_t = std::sqrt(1.0f - sin2_t);
    float r_parallel = (eta * cos_incident - cos_t) / (eta * cos_incident + cos_t);
    float r_perpendicular = (cos_incident - eta * cos_t) / (cos_incident + eta * cos_t);
    return 0.5f * (r_parallel * r_parallel + r_perpendicular * r_perpendicular);
}

struct GlassSample {
    Vec3 direction;
    bool reflected;
    float eta_ratio;  // eta_transmitted / eta_incident (1 when reflected)
};

// Chooses reflection with probability F (so the Fresnel weight cancels) or
// refraction otherwise. `incoming` is the travelling direction, n the
// geometric normal (either side), u a uniform number.
inline GlassSample sample_glass(Vec3 incoming, Vec3 n, float ior, float u) {
    float cos_incident = -dot(incoming, n);  // > 0 when arriving from n's side (outside)
    float f = fresnel_dielectric(cos_incident, ior);
    if (u < f) return {reflect(incoming, n), true, 1.0f};
    float eta = cos_incident > 0 ? ior : 1.0f / ior;
    Vec3 nn = cos_incident > 0 ? n : -n;  // normal on the incident side
    float ci = std::fabs(cos_incident);
    float sin2_t = (1.0f - ci * ci) / (eta * eta);
    float cos_t = std::sqrt(std::max(0.0f, 1.0f - sin2_t));
    Vec3 t = incoming / eta + nn * (ci / eta - cos_t);
    return {normalize(t), false, eta};
}

}  // namespace appm
