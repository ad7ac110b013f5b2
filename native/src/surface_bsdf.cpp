#include "surface_bsdf.h"

#include <algorithm>
#include <cmath>

#include "bsdf.h"

namespace appm {

SurfaceBsdf::SurfaceBsdf(const Material& m, const SurfacePoint& sp, Vec3 from, Transport transport)
    : material_(&m),
      point_(sp),
      frame_(sp.shading_normal),
      from_world_(from),
      transport_(transport),
      outside_(dot(from, sp.geometric_normal) > 0) {
    from_ = frame_.to_local(from);
    const float mu = std::clamp(from_.z, 0.0f, 1.0f);
    for (int i = 0; i < m.lobe_count; ++i) {
        const Lobe& l = m.lobes[i];
        alpha_[i] = l.alpha;
        delta_[i] = l.delta();
        albedo_[i] = {&l.albedo};
        blend_[i] = {&l.blend};
        glass_albedo_[i][0] = {&l.glass_albedo[0]};
        glass_albedo_[i][1] = {&l.glass_albedo[1]};
        if (l.roughness_textured && l.roughness_tables) {
            float r = std::clamp(sp.roughness, 0.0f, 1.0f);
            alpha_[i] = std::max(alpha_of_roughness(r), kTexturedMinimumAlpha);
            float x = r * (kRoughnessSteps - 1);
            int k = std::min(static_cast<int>(x), kRoughnessSteps - 2);
            float w = x - k;
            const RoughnessTables& t = *l.roughness_tables;
            albedo_[i] = {&t.albedo[k], &t.albedo[k + 1], w};
            blend_[i] = {&t.blend[k], &t.blend[k + 1], w};
            for (int side = 0; side < 2; ++side) glass_albedo_[i][side] = {&t.glass[k][side], &t.glass[k + 1][side], w};
        }
        color_[i] = lobe_color(l, sp);
        f82_b_[i] = l.f82_b;
        fresnel_average_[i] = l.fresnel_average;
        if (l.textured == LobeTexture::None || l.kind == LobeKind::Specular) continue;
        const Vec3 c = color_[i];
        if (l.kind == LobeKind::Metal) {
            Vec3 t = l.tint;
            f82_b_[i] = f82_tint_b(c, {std::clamp(t.x, 0.0f, 1.0f), std::clamp(t.y, 0.0f, 1.0f), std::clamp(t.z, 0.0f, 1.0f)});
            fresnel_average_[i] = metal_fresnel_average(c, f82_b_[i]);
        } else if (l.kind == LobeKind::Glossy) {
            fresnel_average_[i] = c;
        }
    }
    float total = 0;
    for (int i = 0; i < m.lobe_count; ++i) {
        const Lobe& l = m.lobes[i];
        // The lobe's share of what this point reflects, seen from `from`:
        // any positive estimate keeps sampling unbiased; a good one keeps it quiet.
        Vec3 albedo;
        switch (l.kind) {
            case LobeKind::Diffuse: albedo = color_of(l) * layering_factor(l, mu); break;
            case LobeKind::Specular: albedo = layer_albedo(i, mu); break;
            case LobeKind::Metal: albedo = fresnel_average_[i]; break;
            case LobeKind::Glossy: albedo = color_[i]; break;
            case LobeKind::Glass: {
                float f = fresnel_dielectric(dot(from, sp.geometric_normal) > 0 ? mu : -mu, l.ior);
                albedo = tint_of(l) * f + color_of(l) * (1.0f - f);
                break;
            }
        }
        lobe_albedo_[i] = weight_of(l) * albedo;
        probability_[i] = std::max(average(lobe_albedo_[i]), 0.0f);
        total += probability_[i];
        if (transport == Transport::Radiance) view_factor_[i] = view_factor(i, from_.z, !outside_);
    }
    for (int i = 0; i < m.lobe_count; ++i) probability_[i] = total > 0 ? probability_[i] / total : 0.0f;
}

float SurfaceBsdf::probability(uint32_t mask) const {
    float p = 0;
    for (int i = 0; i < material_->lobe_count; ++i)
        if (mask & (1u << i)) p += probability_[i];
    return p;
}

Vec3 SurfaceBsdf::albedo(uint32_t mask) const {
    Vec3 sum{0, 0, 0};
    for (int i = 0; i < material_->lobe_count; ++i)
        if (mask & (1u << i)) sum += lobe_albedo_[i];
    return sum;
}

bool SurfaceBsdf::has_smooth_lobe(uint32_t mask) const {
    for (int i = 0; i < material_->lobe_count; ++i)
        if ((mask & (1u << i)) && probability_[i] > 0 && !delta_[i]) return true;
    return false;
}

bool SurfaceBsdf::refracts_smoothly(uint32_t mask) const {
    for (int i = 0; i < material_->lobe_count; ++i)
        if ((mask & (1u << i)) && probability_[i] > 0 && !delta_[i] && material_->lobes[i].kind == LobeKind::Glass)
            return true;
    return false;
}

bool SurfaceBsdf::lambert_only(uint32_t mask) const {
    for (int i = 0; i < material_->lobe_count; ++i)
        if ((mask & (1u << i)) && !material_->lobes[i].lambert()) return false;
    return true;
}

bool SurfaceBsdf::diffuse_only(uint32_t mask) const {
    for (int i = 0; i < material_->lobe_count; ++i)
        if ((mask & (1u << i)) && material_->lobes[i].kind != LobeKind::Diffuse) return false;
    return true;
}

uint32_t SurfaceBsdf::gather_lobes(float gather_alpha) const {
    uint32_t mask = 0;
    for (int i = 0; i < material_->lobe_count; ++i) {
        const Lobe& l = material_->lobes[i];
        bool gathers = l.kind == LobeKind::Diffuse || (l.reflects_only() && !delta_[i] && alpha_[i] >= gather_alpha);
        // (The Principled specular reflects at grazing angles whatever its F0.)
        bool reflects = !is_black(l.kind == LobeKind::Specular ? l.weight : l.weight * l.color);
        if (gathers && reflects) mask |= 1u << i;
    }
    return mask;
}

DenoisingSplit SurfaceBsdf::denoising_split() const {
    DenoisingSplit split;
    for (int i = 0; i < material_->lobe_count; ++i) {
        const Lobe& l = material_->lobes[i];
        const bool rough = l.kind == LobeKind::Diffuse || (!delta_[i] && alpha_[i] > kDenoisingDiffuseAlpha);
        if (rough) {
            split.diffuse_albedo += lobe_albedo_[i];
            split.diffuse_share += probability_[i];
        } else {
            split.specular_albedo += lobe_albedo_[i];
            if (probability_[i] > 0) split.specular_lobes |= 1u << i;
        }
    }
    return split;
}

Vec3 SurfaceBsdf::layer_albedo(int specular, float mu) const {
    return specular_layer_albedo(material_->lobes[specular], delta_[specular], albedo_[specular], blend_[specular], mu);
}

// One minus the largest channel of the layer's albedo: what the base keeps.
float SurfaceBsdf::layering_factor(const Lobe& base, float mu_view) const {
    if (base.layer < 0) return 1.0f;
    return std::clamp(1.0f - max_component(layer_albedo(base.layer, mu_view)), 0.0f, 1.0f);
}

// The glass lobe's choice between reflection and refraction at Fresnel f:
// in proportion to the tinted reflectance and transmittance (as Cycles).
float SurfaceBsdf::reflection_choice(const Lobe& lobe, float f) const {
    float r = f * average(tint_of(lobe)), t = (1.0f - f) * average(color_of(lobe));
    return r + t > 0 ? r / (r + t) : f;
}

Vec3 SurfaceBsdf::color_of(const Lobe& lobe) const { return color_[&lobe - material_->lobes.data()]; }

Vec3 SurfaceBsdf::tint_of(const Lobe& lobe) const {
    return lobe.textured == LobeTexture::ColorAndTint ? color_of(lobe) : lobe.tint;
}

Vec3 SurfaceBsdf::view_factor(int i, float mu_view, bool inside) const {
    const Lobe& l = material_->lobes[i];
    if (l.kind == LobeKind::Diffuse) {
        float k = layering_factor(l, mu_view);
        return {k, k, k};
    }
    if (delta_[i]) return {1, 1, 1};
    // Glass: white lobes lose no energy; a tinted one keeps Cycles' darkening by its transmission tint.
    if (l.kind == LobeKind::Glass) {
        Vec3 c = color_[i];  // (F_ms needs a colour in [0, 1]: a glass colour may be brighter)
        return ggx_energy_scale(glass_albedo_[i][inside ? 1 : 0], mu_view,
                                {std::min(c.x, 1.0f), std::min(c.y, 1.0f), std::min(c.z, 1.0f)});
    }
    return ggx_energy_scale(albedo_[i], mu_view, fresnel_average_[i]);
}

Vec3 SurfaceBsdf::glass_value(const Lobe& lobe, Vec3 from, Vec3 to, float& pdf) const {
    const int index = static_cast<int>(&lobe - material_->lobes.data());
    const float alpha2 = alpha_[index] * alpha_[index];
    const float eta = outside_ ? lobe.ior : 1.0f / lobe.ior;  // far side over from's side
    const bool radiance = transport_ == Transport::Radiance;
    // The view: `from` for radiance, `to` for importance (on the far side when refracted).
    const bool view_inside = radiance ? !outside_ : (to.z < 0 ? outside_ : !outside_);
    const float mu_view = std::fabs(radiance ? from.z : to.z);
    Vec3 factor = radiance ? view_factor_[index] : view_factor(index, mu_view, view_inside);
    const float lambda_from = ggx_lambda(from, alpha2);
    Vec3 to_above{to.x, to.y, std::fabs(to.z)};
    const float lambda_to = ggx_lambda(to_above, alpha2);
    const float g2 = 1.0f / (1.0f + lambda_from + lambda_to);
    if (to.z > 0) {
        Vec3 h = normalize(from + to);
        float c = dot(from, h);
        if (c <= 0) return {0, 0, 0};
        float f = fresnel_relative(c, eta);
        float d = ggx_distribution(h, alpha2);
        pdf = d / ((1.0f + lambda_from) * 4.0f * from.z) * reflection_choice(lobe, f);
        return weight_of(lobe) * tint_of(lobe) * factor * (f * d * g2 / (4.0f * from.z * to.z));
    }
    Vec3 h;
    if (!refraction_half_vector(from, to, eta, h)) return {0, 0, 0};
    float c_from = dot(from, h), c_to = dot(to, h);
    float f = fresnel_relative(c_from, eta);
    if (f >= 1.0f) return {0, 0, 0};
    float d = ggx_distribution(h, alpha2);
    float denominator = c_from + eta * c_to;  // the length of from + eta to, along h
    float jacobian = eta * eta * std::fabs(c_to) / (denominator * denominator);
    pdf = d * (1.0f / (1.0f + lambda_from)) * c_from / from.z * jacobian * (1.0f - reflection_choice(lobe, f));
    // Walter's BTDF from the view `from` in radiance, D G2 |from.h| |to.h| / (|from.z| |to.z| |from + eta to|^2),
    // which compresses radiance by eta^2 entering a denser medium; photons carry flux, which is not
    // compressed: eta^2 times that.
    float k = d * g2 * c_from * std::fabs(c_to) / (from.z * std::fabs(to.z) * denominator * denominator);
    if (!radiance) k *= eta * eta;
    return weight_of(lobe) * color_of(lobe) * factor * ((1.0f - f) * k);
}

Vec3 SurfaceBsdf::lobe_value(int i, Vec3 from, Vec3 to, float& pdf) const {
    pdf = 0;
    const Lobe& lobe = material_->lobes[i];
    // (A Lambert lobe reflects the same whatever the view, even one that a
    // smooth shading normal puts below its horizon: as the passes' fast path.)
    if (delta_[i] || (from.z <= 0 && lobe.kind != LobeKind::Diffuse)) return {0, 0, 0};
    if (lobe.kind == LobeKind::Glass) return glass_value(lobe, from, to, pdf);
    if (to.z <= 0) return {0, 0, 0};
    const bool radiance = transport_ == Transport::Radiance;
    Vec3 v = radiance ? from : to, l = radiance ? to : from;
    Vec3 factor = radiance ? view_factor_[i] : view_factor(i, v.z, false);
    if (lobe.kind == LobeKind::Diffuse) {
        pdf = to.z * (1.0f / kPi);
        const Vec3 color = color_of(lobe);
        if (lobe.sigma > 0) return weight_of(lobe) * color * factor * lobe.oren_nayar.value(from, to, color);
        return weight_of(lobe) * color * factor * (1.0f / kPi);
    }
    GgxEvaluation e = evaluate_ggx(v, l, alpha_[i] * alpha_[i]);
    if (e.f <= 0) return {0, 0, 0};
    pdf = radiance ? e.pdf : e.pdf_reverse;
    Vec3 fresnel = reflection_fresnel(lobe, color_[i], f82_b_[i], dot(v, normalize(v + l)));
    return weight_of(lobe) * fresnel * factor * e.f;
}

BsdfEvaluation SurfaceBsdf::evaluate(Vec3 to, uint32_t mask) const {
    BsdfEvaluation out;
    Vec3 t = frame_.to_local(to);
    float share = 0, density = 0;
    // A normal map's shading normal: Cycles' bump shadowing per lobe. (Its own loop: the unmapped one
    // is every other material's hottest path, measured 2-3% slower on Blender's default cube with the
    // terms folded in.)
    if (point_.mapped_normal) {
        const float diffuse_term = bump_shadowing_term(point_.smooth_normal, frame_.n, to, true);
        const float other_term = bump_shadowing_term(point_.smooth_normal, frame_.n, to, false);
        for (int i = 0; i < material_->lobe_count; ++i) {
            if (!(mask & (1u << i)) || probability_[i] <= 0) continue;
            share += probability_[i];
            float pdf;
            const float term = material_->lobes[i].kind == LobeKind::Diffuse ? diffuse_term : other_term;
            out.f += lobe_value(i, from_, t, pdf) * term;
            density += probability_[i] * pdf;
        }
    } else {
        for (int i = 0; i < material_->lobe_count; ++i) {
            if (!(mask & (1u << i)) || probability_[i] <= 0) continue;
            share += probability_[i];
            float pdf;
            out.f += lobe_value(i, from_, t, pdf);
            density += probability_[i] * pdf;
        }
    }
    out.pdf = share > 0 ? density / share : 0.0f;
    return out;
}

BsdfSample SurfaceBsdf::sample_delta(int i, float chosen_share, Sample2 s) const {
    const Lobe& lobe = material_->lobes[i];
    BsdfSample out;
    out.delta = true;
    if (lobe.kind != LobeKind::Glass) {
        out.direction = reflect(-from_world_, frame_.n);
        if (dot(out.direction, point_.facing_normal) <= 0) return out;  // the shading normal sent it below
        float mu = std::clamp(from_.z, 0.0f, 1.0f);
        Vec3 factor = reflection_fresnel(lobe, color_[i], f82_b_[i], mu);
        out.weight = weight_of(lobe) * factor * (1.0f / chosen_share);
        return out;
    }
    Vec3 incoming = -from_world_;
    GlassSample g = sample_glass(incoming, glass_normal(point_, incoming), lobe.ior, s.u);
    if (!glass_direction_valid(point_, g.direction, g.reflected)) return out;
    out.direction = g.direction;
    out.transmitted = !g.reflected;
    out.unbent = out.transmitted && lobe.ior == 1.0f;
    Vec3 tint = g.reflected ? tint_of(lobe) : color_of(lobe);
    // Radiance is compressed by eta^2 entering a denser medium; flux is not.
    float compression = transport_ == Transport::Radiance ? 1.0f / (g.eta_ratio * g.eta_ratio) : 1.0f;
    out.weight = weight_of(lobe) * tint * (compression / chosen_share);
    return out;
}

BsdfSample SurfaceBsdf::sample(uint32_t mask, float u, Sample2 s) const {
    BsdfSample out;
    float share = probability(mask);
    if (!(share > 0)) return out;
    // Pick lobe i of the mask with probability probability_[i] / share.
    int chosen = -1;
    float target = u * share, running = 0;
    for (int i = 0; i < material_->lobe_count; ++i) {
        if (!(mask & (1u << i)) || probability_[i] <= 0) continue;
        chosen = i;
        running += probability_[i];
        if (target < running) break;
    }
    const Lobe& lobe = material_->lobes[chosen];
    if (delta_[chosen]) return sample_delta(chosen, probability_[chosen] / share, s);
    Vec3 t;
    if (lobe.kind == LobeKind::Diffuse) {
        t = sample_cosine_hemisphere(s);
    } else if (lobe.kind == LobeKind::Glass) {
        if (from_.z <= 0) return out;
        // A visible normal, then reflection or refraction through it. Its
        // Fresnel choice needs its own number: u's fraction within the lobe.
        Vec3 h = sample_ggx_visible_normal(from_, alpha_[chosen], s);
        float c = dot(from_, h);
        if (c <= 0) return out;
        const float eta = outside_ ? lobe.ior : 1.0f / lobe.ior;
        float p_reflect = reflection_choice(lobe, fresnel_relative(c, eta));
        float within = std::clamp((target - (running - probability_[chosen])) / probability_[chosen], 0.0f, 1.0f);
        if (within < p_reflect) {
            t = reflect(-from_, h);
            if (t.z <= 0) return out;
        } else if (!refract_through(from_, h, eta, t) || t.z >= 0) {
            return out;
        }
    } else {
        GgxSample g = sample_ggx(from_, alpha_[chosen], s);
        if (g.weight <= 0) return out;
        t = g.wi;
    }
    out.direction = frame_.to_world(t);
    out.transmitted = t.z < 0;
    // The geometric side must agree with the shading frame's.
    if ((dot(out.direction, point_.facing_normal) > 0) == out.transmitted) return out;
    BsdfEvaluation e = evaluate(out.direction, mask);
    if (!(e.pdf > 0)) return out;
    out.pdf = e.pdf;
    out.weight = e.f * (std::fabs(t.z) / e.pdf);
    out.diffuse = lobe.kind == LobeKind::Diffuse;
    return out;
}

}  // namespace appm
