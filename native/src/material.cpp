#include "material.h"

#include <algorithm>
#include <cmath>

#include <tbb/parallel_for.h>

#include "bsdf.h"

namespace appm {

namespace {

Vec3 clamp01(Vec3 c) {
    return {std::clamp(c.x, 0.0f, 1.0f), std::clamp(c.y, 0.0f, 1.0f), std::clamp(c.z, 0.0f, 1.0f)};
}

// 2 int_0^1 g(mu) mu dmu by the midpoint rule (g smooth, error far below the noise).
template <typename G>
float cosine_mean(G&& g) {
    constexpr int kSteps = 512;
    double sum = 0;
    for (int i = 0; i < kSteps; ++i) {
        double mu = (i + 0.5) / kSteps;
        sum += g(static_cast<float>(mu)) * mu;
    }
    return static_cast<float>(2.0 * sum / kSteps);
}

}  // namespace

std::shared_ptr<const RoughnessTables> roughness_tables(const Lobe& l) {
    auto tables = std::make_shared<RoughnessTables>();
    tbb::parallel_for(0, kRoughnessSteps, [&](int k) {
        float r = static_cast<float>(k) / (kRoughnessSteps - 1);
        const float alpha = std::max(alpha_of_roughness(r), kTexturedMinimumAlpha);
        if (l.kind == LobeKind::Glass) {
            for (int side = 0; side < 2; ++side) {
                const float eta = side == 0 ? l.ior : 1.0f / l.ior;
                tables->glass[k][side] =
                    GgxAlbedoTable::of_values([&](double mu) { return ggx_glass_albedo(alpha, eta, mu); });
            }
            return;
        }
        tables->albedo[k] = GgxAlbedoTable(alpha);
        if (l.kind == LobeKind::Specular) {
            const float ior = l.ior, f0_real = l.f0_real;
            tables->blend[k] = GgxAlbedoTable(
                alpha, [&](double cos_d) { return principled_blend(static_cast<float>(cos_d), ior, f0_real); }, true);
        }
    });
    return tables;
}

float principled_blend(float cos_d, float ior, float f0_real) {
    if (f0_real >= 1.0f) return 1.0f;
    float f = fresnel_dielectric(cos_d, ior);
    return std::clamp((f - f0_real) / (1.0f - f0_real), 0.0f, 1.0f);
}

Vec3 specular_layer_albedo(const Lobe& s, bool delta, const TableBlend& albedo, const TableBlend& blend_table,
                           float mu) {
    mu = std::clamp(mu, 0.0f, 1.0f);
    if (delta) return reflection_fresnel(s, mu);
    float blend = blend_table(mu);
    Vec3 fresnel = s.color + (Vec3{1, 1, 1} - s.color) * blend;
    // The compensated lobe's share E + F_ms (1 - E), per channel.
    float e = std::max(albedo(mu), 1e-4f), e_avg = albedo.average();
    Vec3 darkening;
    for (int k = 0; k < 3; ++k) {
        float f = s.fresnel_average[k];
        float f_ms = f * e_avg / (1.0f - f * (1.0f - e_avg));
        (k == 0 ? darkening.x : k == 1 ? darkening.y : darkening.z) = e + f_ms * (1.0f - e);
    }
    return fresnel * darkening;
}

// The F82-tint constant (Hoffman 2019, as Cycles 4.x's metallic): Schlick's
// curve with F0, pulled down near grazing so that at mu = 1/7 it is `tint`
// times Schlick's value.
Vec3 f82_tint_b(Vec3 f0, Vec3 tint) {
    const float mu = 1.0f / 7.0f, x = 1.0f - mu;
    const float x5 = x * x * x * x * x;
    Vec3 schlick = f0 + (Vec3{1, 1, 1} - f0) * x5;
    return schlick * (Vec3{1, 1, 1} - tint) * (1.0f / (mu * x5 * x));
}

// 2 int F mu dmu of Schlick minus b mu (1 - mu)^6, in closed form (Cycles'
// own expression): F0 20/21 + 1/21 - b / 126.
Vec3 metal_fresnel_average(Vec3 f0, Vec3 b) {
    return f0 * (20.0f / 21.0f) + Vec3{1, 1, 1} * (1.0f / 21.0f) - b * (1.0f / 126.0f);
}

Vec3 reflection_fresnel(const Lobe& l, Vec3 color, Vec3 f82_b, float cos_d) {
    switch (l.kind) {
        case LobeKind::Metal: {
            float x = std::clamp(1.0f - cos_d, 0.0f, 1.0f);
            float x5 = x * x * x * x * x;
            Vec3 f = color + (Vec3{1, 1, 1} - color) * x5 - f82_b * (cos_d * x5 * x);
            return {std::max(f.x, 0.0f), std::max(f.y, 0.0f), std::max(f.z, 0.0f)};
        }
        case LobeKind::Specular: {
            float s = principled_blend(cos_d, l.ior, l.f0_real);
            return color + (Vec3{1, 1, 1} - color) * s;
        }
        default: return color;  // Glossy: a constant colour
    }
}

Vec3 reflection_fresnel(const Lobe& l, float cos_d) { return reflection_fresnel(l, l.color, l.f82_b, cos_d); }

void finish_lobe(Lobe& l) {
    l.weight = {std::max(l.weight.x, 0.0f), std::max(l.weight.y, 0.0f), std::max(l.weight.z, 0.0f)};
    l.color = l.kind == LobeKind::Glass ? Vec3{std::max(l.color.x, 0.0f), std::max(l.color.y, 0.0f),
                                               std::max(l.color.z, 0.0f)}
                                         : clamp01(l.color);
    if (l.kind == LobeKind::Diffuse) {
        l.alpha = 0;
        l.sigma = l.sigma >= kOrenNayarMinimumSigma ? std::min(l.sigma, 1.0f) : 0.0f;  // NaN: Lambert
        if (l.sigma > 0) l.oren_nayar = OrenNayar(l.sigma);
        return;
    }
    l.alpha = std::clamp(l.alpha, 0.0f, 1.0f);
    if (l.delta()) l.alpha = 0;
    if (l.kind == LobeKind::Glass) {
        l.layer = -1;
        if (std::fabs(l.ior - 1.0f) < 1e-4f) {
            // Glass of index 1 bends nothing and reflects nothing, at any roughness: a straight pass.
            l.alpha = 0;
            l.roughness_textured = false;
            return;
        }
        if (l.roughness_textured) l.roughness_tables = roughness_tables(l);
        if (l.delta() || l.roughness_textured) return;  // smooth glass: no tables
        for (int side = 0; side < 2; ++side) {
            const float alpha = l.alpha, eta = side == 0 ? l.ior : 1.0f / l.ior;
            l.glass_albedo[side] = GgxAlbedoTable::of_values([&](double mu) { return ggx_glass_albedo(alpha, eta, mu); });
        }
        return;
    }
    l.layer = -1;
    if (l.kind == LobeKind::Metal) l.f82_b = f82_tint_b(l.color, clamp01(l.tint));
    if (l.kind == LobeKind::Specular) {
        float r = (l.ior - 1.0f) / (l.ior + 1.0f);
        l.f0_real = r * r;
    }
    // The hemispherical mean of the Fresnel colour, per channel, exact for
    // the lobe's own curve (Cycles fits the dielectric one; the two agree
    // far below the noise).
    for (int k = 0; k < 3; ++k) {
        float mean = cosine_mean([&](float mu) { return reflection_fresnel(l, mu)[k]; });
        (k == 0 ? l.fresnel_average.x : k == 1 ? l.fresnel_average.y : l.fresnel_average.z) = mean;
    }
    if (l.roughness_textured) l.roughness_tables = roughness_tables(l);
    if (l.delta() || l.roughness_textured) return;
    l.albedo = GgxAlbedoTable(l.alpha);
    if (l.kind == LobeKind::Specular) {
        const float ior = l.ior, f0_real = l.f0_real;
        l.blend = GgxAlbedoTable(
            l.alpha, [&](double cos_d) { return principled_blend(static_cast<float>(cos_d), ior, f0_real); }, true);
    }
}

Lobe make_reflection_lobe(float roughness, Vec3 color, const Vec3* f82_tint) {
    Lobe l;
    l.kind = f82_tint ? LobeKind::Metal : LobeKind::Glossy;
    l.color = color;
    if (f82_tint) l.tint = *f82_tint;
    l.alpha = alpha_of_roughness(roughness);
    finish_lobe(l);
    return l;
}

}  // namespace appm
