// GGX (Trowbridge-Reitz) microfacet reflection, isotropic, with the Smith
// height-correlated masking-shadowing G2 = 1 / (1 + Lambda(wo) + Lambda(wi))
// and the visible-normal sampling of Heitz (2018), "Sampling the GGX
// Distribution of Visible Normals". All directions are in the local shading
// frame (normal +Z) and point away from the surface.
//
// Energy lost to multiple scattering between microfacets is restored as
// Cycles 4.x does (Turquin 2019, with the multiple-scattering Fresnel of Kulla
// and Conty 2017): the single-scattering lobe is scaled by
// 1 + F_ms (1 - E(mu_o)) / E(mu_o), F_ms = F E_avg / (1 - F (1 - E_avg)),
// where E is the lobe's directional albedo at the viewing cosine mu_o, E_avg
// its cosine-weighted average and F its Fresnel colour. A white lobe then
// reflects exactly all light; a tinted one F E + F F_ms (1 - E). Measured
// against Cycles 5.0 in a furnace (measure/cycles_albedo.py): within 5e-4.
#pragma once
#include <algorithm>
#include <array>
#include <cmath>

#include "sampler.h"
#include "vec3.h"

namespace appm {

// Blender's roughness as the GGX alpha: roughness^2, the roughness clamped to [0, 1].
inline float alpha_of_roughness(float roughness) {
    const float r = std::clamp(roughness, 0.0f, 1.0f);
    return r * r;
}

// Below this alpha^2 Cycles treats the lobe as a perfect mirror; so do we.
constexpr float kSingularAlpha2 = 1e-7f;

// D(h) = alpha^2 / (pi (sin^2 + alpha^2 cos^2)^2) for a local unit h. The
// sine from h's x and y, not 1 - cos^2: for the sharp lobes cos_h rounds to 1.
inline float ggx_distribution(Vec3 h, float alpha2) {
    float t = (h.x * h.x + h.y * h.y) + h.z * h.z * alpha2;
    return alpha2 / (kPi * t * t);
}

// Smith Lambda(w) = (sqrt(1 + alpha^2 tan^2) - 1) / 2 for a local unit w, w.z > 0.
inline float ggx_lambda(Vec3 w, float alpha2) {
    float tan2 = (w.x * w.x + w.y * w.y) / std::max(w.z * w.z, 1e-12f);
    return 0.5f * (std::sqrt(1.0f + alpha2 * tan2) - 1.0f);
}

// A normal drawn from the distribution of normals visible from wo (Heitz
// 2018): stretch to the unit-roughness configuration, sample the projected
// hemisphere, unstretch. Its density is G1(wo) max(0, wo.h) D(h) / cos_o.
inline Vec3 sample_ggx_visible_normal(Vec3 wo, float alpha, Sample2 s) {
    Vec3 vh = normalize(Vec3{alpha * wo.x, alpha * wo.y, wo.z});
    float lensq = vh.x * vh.x + vh.y * vh.y;
    Vec3 t1 = lensq > 0 ? Vec3{-vh.y, vh.x, 0} * (1.0f / std::sqrt(lensq)) : Vec3{1, 0, 0};
    Vec3 t2 = cross(vh, t1);
    float r = std::sqrt(s.u), phi = 2.0f * kPi * s.v;
    float p1 = r * std::cos(phi), p2 = r * std::sin(phi);
    float blend = 0.5f * (1.0f + vh.z);
    p2 = (1.0f - blend) * std::sqrt(std::max(0.0f, 1.0f - p1 * p1)) + blend * p2;
    Vec3 nh = t1 * p1 + t2 * p2 + vh * std::sqrt(std::max(0.0f, 1.0f - p1 * p1 - p2 * p2));
    return normalize(Vec3{alpha * nh.x, alpha * nh.y, std::max(1e-7f, nh.z)});
}

// The single-scattering lobe with Fresnel 1: value f cos_i and density of wi
// given wo (visible-normal sampling). Zero below either horizon.
struct GgxEvaluation {
    float f = 0;    // D G2 / (4 cos_o cos_i)
    float pdf = 0;  // D G1(wo) / (4 cos_o): the density of wi sampled from wo
    float pdf_reverse = 0;  // D G1(wi) / (4 cos_i): the density of wo sampled from wi
};

inline GgxEvaluation evaluate_ggx(Vec3 wo, Vec3 wi, float alpha2) {
    GgxEvaluation e;
    if (wo.z <= 0 || wi.z <= 0) return e;
    Vec3 h = normalize(wo + wi);
    float d = ggx_distribution(h, alpha2);
    float lo = ggx_lambda(wo, alpha2), li = ggx_lambda(wi, alpha2);
    e.f = d / ((1.0f + lo + li) * 4.0f * wo.z * wi.z);
    e.pdf = d / ((1.0f + lo) * 4.0f * wo.z);
    e.pdf_reverse = d / ((1.0f + li) * 4.0f * wi.z);
    return e;
}

struct GgxSample {
    Vec3 wi;
    float weight = 0;  // f cos_i / pdf = G2 / G1(wo); 0 when the sample is below the horizon
    float pdf = 0;
};

inline GgxSample sample_ggx(Vec3 wo, float alpha, Sample2 s) {
    GgxSample out;
    if (wo.z <= 0) return out;
    Vec3 h = sample_ggx_visible_normal(wo, alpha, s);
    out.wi = reflect(-wo, h);
    if (out.wi.z <= 0) return out;
    float alpha2 = alpha * alpha;
    float lo = ggx_lambda(wo, alpha2), li = ggx_lambda(out.wi, alpha2);
    out.weight = (1.0f + lo) / (1.0f + lo + li);
    out.pdf = ggx_distribution(h, alpha2) / ((1.0f + lo) * 4.0f * wo.z);
    return out;
}

// Directional albedo E(mu) of the single-scattering white GGX lobe for one
// alpha, tabulated over mu = cos_o in [0, 1]. Quadrature over half vectors h
// in the coordinates (u, phi), u = tan^2 / (alpha^2 + tan^2), where D(h) cos_h
// is uniform and the integrand is G2 (wo.h) / (cos_o cos_h). GGX's long tail
// (the mass beyond 45 degrees is alpha^2 / (1 + alpha^2)) sits at u near 1, so
// u = 1 - (1 - t)^4 with t on a midpoint grid: deterministic, error < 1e-4.
// With a weight w(cos_d) of the angle between the view and h, the table holds
// instead the E-weighted mean of w (the Principled specular's Fresnel blend).
class GgxAlbedoTable {
public:
    static constexpr int kSize = 33;
    GgxAlbedoTable() = default;  // empty: for lobes without a microfacet lobe
    explicit GgxAlbedoTable(float alpha) : GgxAlbedoTable(alpha, [](double) { return 1.0; }, false) {}
    template <typename Weight>
    GgxAlbedoTable(float alpha, Weight&& weight, bool mean_of_weight) {
        constexpr int kT = 256, kPhi = 64;
        const double a2 = static_cast<double>(alpha) * alpha;
        for (int i = 0; i < kSize; ++i) {
            double mu = std::max(1e-3, static_cast<double>(i) / (kSize - 1));
            double so = std::sqrt(1.0 - mu * mu);
            double lambda_o = 0.5 * (std::sqrt(1.0 + a2 * (1.0 - mu * mu) / (mu * mu)) - 1.0);
            double sum = 0, weighted = 0;
            for (int a = 0; a < kT; ++a) {
                double t = (a + 0.5) / kT;
                double u = 1.0 - std::pow(1.0 - t, 4.0), du_dt = 4.0 * std::pow(1.0 - t, 3.0);
                double tan2 = a2 * u / (1.0 - u);
                double ch = 1.0 / std::sqrt(1.0 + tan2), sh = std::sqrt(std::max(0.0, 1.0 - ch * ch));
                for (int b = 0; b < kPhi; ++b) {
                    double phi = 2.0 * kPiD * (b + 0.5) / kPhi;
                    double wo_h = so * sh * std::cos(phi) + mu * ch;
                    double wi_z = 2.0 * wo_h * ch - mu;
                    if (wo_h <= 0 || wi_z <= 0) continue;
                    double lambda_i = 0.5 * (std::sqrt(1.0 + a2 * (1.0 - wi_z * wi_z) / (wi_z * wi_z)) - 1.0);
                    double term = du_dt * wo_h / ((1.0 + lambda_o + lambda_i) * mu * ch);
                    sum += term;
                    weighted += term * weight(wo_h);
                }
            }
            albedo_[i] = static_cast<float>(mean_of_weight ? (sum > 0 ? weighted / sum : weight(mu))
                                                           : weighted / (kT * kPhi));
        }
        finish_average();
    }
    // A table of values(mu) at the nodes (the glass albedo, microfacet_glass.h).
    template <typename Values>
    static GgxAlbedoTable of_values(Values&& values) {
        GgxAlbedoTable table;
        for (int i = 0; i < kSize; ++i) table.albedo_[i] = static_cast<float>(values(std::max(1e-3, static_cast<double>(i) / (kSize - 1))));
        table.finish_average();
        return table;
    }
    float average() const { return average_; }
    float operator()(float mu) const {
        float x = std::clamp(mu, 0.0f, 1.0f) * (kSize - 1);
        int i = std::min(static_cast<int>(x), kSize - 2);
        float t = x - i;
        return albedo_[i] * (1.0f - t) + albedo_[i + 1] * t;
    }

private:
    // The mean over mu, 2 int_0^1 T(mu) mu dmu, trapezoids over the table's nodes.
    void finish_average() {
        double average = 0;
        for (int i = 0; i + 1 < kSize; ++i) {
            double m0 = static_cast<double>(i) / (kSize - 1), m1 = static_cast<double>(i + 1) / (kSize - 1);
            average += (albedo_[i] * m0 + albedo_[i + 1] * m1) * (m1 - m0);  // 2 * trapezoid / 2
        }
        average_ = static_cast<float>(average);
    }
    std::array<float, kSize> albedo_{};
    float average_ = 1;
};

// A table, or the blend of two (a lobe whose roughness varies over the
// surface lies between two of its tabulated roughnesses).
struct TableBlend {
    const GgxAlbedoTable* low = nullptr;
    const GgxAlbedoTable* high = nullptr;  // used when w > 0
    float w = 0;
    float operator()(float mu) const { return w > 0 ? (*low)(mu) * (1.0f - w) + (*high)(mu) * w : (*low)(mu); }
    float average() const { return w > 0 ? low->average() * (1.0f - w) + high->average() * w : low->average(); }
};

// The multiple-scattering scale 1 + F_ms (1 - E) / E at the viewing cosine.
template <typename Table>
inline Vec3 ggx_energy_scale(const Table& table, float mu_o, Vec3 fresnel) {
    float e = std::max(table(mu_o), 1e-4f);
    float e_avg = table.average();
    Vec3 f_ms;
    for (int k = 0; k < 3; ++k) {
        float f = fresnel[k];
        (k == 0 ? f_ms.x : k == 1 ? f_ms.y : f_ms.z) = f * e_avg / (1.0f - f * (1.0f - e_avg));
    }
    return Vec3{1, 1, 1} + f_ms * ((1.0f - e) / e);
}

}  // namespace appm
