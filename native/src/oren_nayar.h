// The rough diffuse lobe of Cycles 4.3+ (Diffuse BSDF Roughness, Principled
// Diffuse Roughness): Fujii's improved Oren-Nayar model with the energy-
// preserving multiple-scattering term of OpenPBR, as Cycles weights it.
// With sigma the roughness, A = 1 / (pi + sigma (pi/2 - 2/3)), B = sigma A:
//   f / color = A + B t + F_ms(color) (1 - E(cos_i)) (1 - E(cos_o)),
//   t = s / max(cos_i, cos_o) where s = wi.wo - cos_i cos_o > 0, else s,
//   E(mu) = A pi + B G(mu), the white single-scattering albedo,
//   F_ms(c) = c^2 E_avg / (pi (1 - E_avg) (1 - c (1 - E_avg))),
//   E_avg = A pi + B (2 pi - 5.6) / 3.
// (Cycles' closure weight carries the colour once more beside the c^2 of
// F_ms: measured in a furnace, measure/results/cycles_albedo_oren_nayar.jsonl.)
// It is symmetric in the two directions, so radiance and photons share it;
// it is sampled like Lambert (cosine-weighted).
#pragma once
#include <algorithm>
#include <cmath>

#include "vec3.h"

namespace appm {

// Below this roughness Cycles keeps the Lambert lobe.
constexpr float kOrenNayarMinimumSigma = 1e-5f;

struct OrenNayar {
    float a = 0, b = 0, e_avg = 1;

    OrenNayar() = default;
    explicit OrenNayar(float sigma) {
        sigma = std::clamp(sigma, 0.0f, 1.0f);
        a = 1.0f / (kPi + sigma * (0.5f * kPi - 2.0f / 3.0f));
        b = sigma * a;
        e_avg = a * kPi + b * ((2.0f * kPi - 5.6f) / 3.0f);
    }

    // Fujii's G(mu) = s (theta - 2/3 - s mu) + 2/3 (s / mu) (1 - s^3), s = sin, written without the float
    // cancellation of 1 - s^3 near grazing: (1 - s^3) / mu = mu (1 / (1 + s) + s).
    static float g(float mu) {
        mu = std::clamp(mu, 0.0f, 1.0f);
        float s = std::sqrt(std::max(0.0f, 1.0f - mu * mu));
        float theta = std::acos(mu);
        return s * (theta - 2.0f / 3.0f - s * mu) + (2.0f / 3.0f) * s * mu * (1.0f / (1.0f + s) + s);
    }
    float albedo(float mu) const { return a * kPi + b * g(std::max(mu, 0.0f)); }

    // f / color between two local directions (z the normal), cos_i = to.z > 0.
    Vec3 value(Vec3 from, Vec3 to, Vec3 color) const {
        const float ci = std::max(to.z, 0.0f), co = std::max(from.z, 0.0f);
        float t = dot(from, to) - ci * co;
        if (t > 0) t /= std::max(ci, co) + 1e-30f;
        const float single = a + b * t;
        const float lost = (1.0f - albedo(ci)) * (1.0f - albedo(co));
        auto multiple = [&](float c) {
            c = std::clamp(c, 0.0f, 1.0f);
            return c * c * e_avg / (kPi * std::max(1.0f - e_avg, 1e-7f) * (1.0f - c * (1.0f - e_avg))) * lost;
        };
        return {single + multiple(color.x), single + multiple(color.y), single + multiple(color.z)};
    }
};

}  // namespace appm
