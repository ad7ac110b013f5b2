// Sampling shapes and the smooth dielectric shared by the lobes
// (surface_bsdf.h). Directions point away from the surface unless named
// `incoming` (which points towards it, along the travelling ray).
#pragma once
#include <algorithm>
#include <cmath>

#include "sampler.h"
#include "vec3.h"

namespace appm {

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

// Cycles' bump_shadowing_term, for a point whose shading normal n comes from a normal map over the
// mesh's own normal `smooth`: 0 for a direction `wo` on the other side of `smooth` than n puts it (no
// light through opaque geometry); for diffuse lobes also a smooth fall-off as wo grazes `smooth`, the
// more the map tilts n (a GGX shadowing term of alpha^2 = tan^2(tilt) / 8, after Chiang et al. 2019).
inline float bump_shadowing_term(Vec3 smooth, Vec3 n, Vec3 wo, bool diffuse) {
    const float cos_smooth_wo = dot(smooth, wo), cos_smooth_n = dot(smooth, n);
    if (cos_smooth_wo * cos_smooth_n * dot(n, wo) < 0.0f) return 0.0f;
    if (!diffuse) return 1.0f;
    const float cos_i = std::fabs(cos_smooth_wo), cos_d = std::fabs(cos_smooth_n);
    if (cos_d >= 1.0f || cos_i >= 1.0f) return 1.0f;
    if (cos_i < 1e-6f) return 0.0f;
    const float alpha2 = std::clamp(0.125f * (1.0f / (cos_d * cos_d) - 1.0f), 0.0f, 1.0f);
    const float tan2_i = (1.0f - cos_i * cos_i) / (cos_i * cos_i);
    return 2.0f / (1.0f + std::sqrt(1.0f + alpha2 * tan2_i));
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
