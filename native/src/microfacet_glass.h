// Rough dielectric transmission: GGX microfacets that reflect and refract
// (Walter et al. 2007, "Microfacet Models for Refraction through Rough
// Surfaces"), sampled by visible normals (microfacet.h). Directions are local
// (shading normal +Z), `from` on the +Z side; eta is the index of the far
// side over that of `from`'s side.
#pragma once
#include <cmath>

#include "microfacet.h"

namespace appm {

// Fresnel reflectance for the cosine c > 0 between the direction and the
// microfacet normal, relative index eta (far side over near side); 1 under
// total internal reflection.
inline float fresnel_relative(float c, float eta) {
    float sin2_t = (1.0f - c * c) / (eta * eta);
    if (sin2_t >= 1.0f) return 1.0f;
    float cos_t = std::sqrt(1.0f - sin2_t);
    float rp = (eta * c - cos_t) / (eta * c + cos_t), rs = (c - eta * cos_t) / (c + eta * cos_t);
    return 0.5f * (rp * rp + rs * rs);
}

// The direction `from` refracted through the microfacet h (from . h > 0),
// or false under total internal reflection.
inline bool refract_through(Vec3 from, Vec3 h, float eta, Vec3& out) {
    float c = dot(from, h);
    float sin2_t = (1.0f - c * c) / (eta * eta);
    if (sin2_t >= 1.0f) return false;
    float cos_t = std::sqrt(1.0f - sin2_t);
    out = normalize(-from * (1.0f / eta) + h * (c / eta - cos_t));
    return true;
}

// The generalized half vector of a refraction from `from` to `to` (to.z < 0),
// on from's side; false where no microfacet refracts one into the other.
inline bool refraction_half_vector(Vec3 from, Vec3 to, float eta, Vec3& h) {
    Vec3 sum = from + to * eta;
    if (!(dot(sum, sum) > 1e-12f)) return false;  // eta near 1 and `to` straight through: no microfacet
    h = normalize(sum);
    if (h.z < 0) h = -h;
    return dot(from, h) > 0 && dot(to, h) < 0 && h.z > 0;
}

// The white lobe's single-scattering albedo from `from` at cosine mu: the
// mean over visible normals of F G2/G1 (reflected) + (1 - F) G2/G1
// (refracted), by the midpoint rule over the sampling square (deterministic).
inline double ggx_glass_albedo(float alpha, float eta, double mu) {
    constexpr int kGrid = 96;
    const float alpha2 = alpha * alpha;
    Vec3 from{static_cast<float>(std::sqrt(std::max(0.0, 1.0 - mu * mu))), 0.0f, static_cast<float>(mu)};
    const float lambda_from = ggx_lambda(from, alpha2);
    double sum = 0;
    for (int a = 0; a < kGrid; ++a)
        for (int b = 0; b < kGrid; ++b) {
            Vec3 h = sample_ggx_visible_normal(from, alpha, {(a + 0.5f) / kGrid, (b + 0.5f) / kGrid});
            float c = dot(from, h);
            if (c <= 0) continue;
            float f = fresnel_relative(c, eta);
            Vec3 r = reflect(-from, h);
            if (r.z > 0) sum += f * (1.0f + lambda_from) / (1.0f + lambda_from + ggx_lambda(r, alpha2));
            Vec3 t;
            if (f < 1.0f && refract_through(from, h, eta, t) && t.z < 0) {
                Vec3 below{t.x, t.y, -t.z};
                sum += (1.0f - f) * (1.0f + lambda_from) / (1.0f + lambda_from + ggx_lambda(below, alpha2));
            }
        }
    return sum / (kGrid * kGrid);
}

}  // namespace appm
