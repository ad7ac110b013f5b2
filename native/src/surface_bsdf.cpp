#include "surface_bsdf.h"

#include <algorithm>
#include <cmath>

#include "bsdf.h"

namespace appm {

namespace {

float average(Vec3 c) { return (c.x + c.y + c.z) * (1.0f / 3.0f); }

// One minus the largest channel of the layer's albedo: what the base keeps.
float layering_factor(const Material& m, const Lobe& base, float mu_view) {
    if (base.layer < 0) return 1.0f;
    Vec3 a = specular_layer_albedo(m.lobes[base.layer], mu_view);
    return std::clamp(1.0f - max_component(a), 0.0f, 1.0f);
}

}  // namespace

SurfaceBsdf::SurfaceBsdf(const Material& m, const SurfacePoint& sp, Vec3 from, Transport transport)
    : material_(&m), point_(sp), frame_(sp.shading_normal), from_world_(from), transport_(transport) {
    from_ = frame_.to_local(from);
    const float mu = std::clamp(from_.z, 0.0f, 1.0f);
    float total = 0;
    for (int i = 0; i < m.lobe_count; ++i) {
        const Lobe& l = m.lobes[i];
        // The lobe's share of what this point reflects, seen from `from`:
        // any positive estimate keeps sampling unbiased; a good one keeps it quiet.
        Vec3 albedo;
        switch (l.kind) {
            case LobeKind::Diffuse: albedo = l.color * layering_factor(m, l, mu); break;
            case LobeKind::Specular: albedo = specular_layer_albedo(l, mu); break;
            case LobeKind::Metal: albedo = l.fresnel_average; break;
            case LobeKind::Glossy: albedo = l.color; break;
            case LobeKind::Glass: {
                float f = fresnel_dielectric(dot(from, sp.geometric_normal) > 0 ? mu : -mu, l.ior);
                albedo = l.tint * f + l.color * (1.0f - f);
                break;
            }
        }
        probability_[i] = std::max(average(l.weight * albedo), 0.0f);
        total += probability_[i];
        if (transport == Transport::Radiance) view_factor_[i] = view_factor(i, from_.z);
    }
    for (int i = 0; i < m.lobe_count; ++i) probability_[i] = total > 0 ? probability_[i] / total : 0.0f;
}

float SurfaceBsdf::probability(uint32_t mask) const {
    float p = 0;
    for (int i = 0; i < material_->lobe_count; ++i)
        if (mask & (1u << i)) p += probability_[i];
    return p;
}

bool SurfaceBsdf::has_smooth_lobe(uint32_t mask) const {
    for (int i = 0; i < material_->lobe_count; ++i)
        if ((mask & (1u << i)) && probability_[i] > 0 && !material_->lobes[i].delta()) return true;
    return false;
}

Vec3 SurfaceBsdf::view_factor(int i, float mu_view) const {
    const Lobe& l = material_->lobes[i];
    if (l.kind == LobeKind::Diffuse) {
        float k = layering_factor(*material_, l, mu_view);
        return {k, k, k};
    }
    return ggx_energy_scale(l.albedo, mu_view, l.fresnel_average);
}

Vec3 SurfaceBsdf::lobe_value(int i, Vec3 v, Vec3 l, float& pdf_from_view, float& pdf_from_light) const {
    pdf_from_view = pdf_from_light = 0;
    const Lobe& lobe = material_->lobes[i];
    if (v.z <= 0 || l.z <= 0 || lobe.delta() || lobe.kind == LobeKind::Glass) return {0, 0, 0};
    Vec3 factor = transport_ == Transport::Radiance ? view_factor_[i] : view_factor(i, v.z);
    if (lobe.kind == LobeKind::Diffuse) {
        pdf_from_view = l.z * (1.0f / kPi);
        pdf_from_light = v.z * (1.0f / kPi);
        return lobe.weight * lobe.color * factor * (1.0f / kPi);
    }
    GgxEvaluation e = evaluate_ggx(v, l, lobe.alpha * lobe.alpha);
    if (e.f <= 0) return {0, 0, 0};
    pdf_from_view = e.pdf;
    pdf_from_light = e.pdf_reverse;
    Vec3 fresnel = reflection_fresnel(lobe, dot(v, normalize(v + l)));
    return lobe.weight * fresnel * factor * e.f;
}

BsdfEvaluation SurfaceBsdf::evaluate(Vec3 to, uint32_t mask) const {
    BsdfEvaluation out;
    Vec3 t = frame_.to_local(to);
    const bool radiance = transport_ == Transport::Radiance;
    Vec3 v = radiance ? from_ : t, l = radiance ? t : from_;
    float share = 0, density = 0;
    for (int i = 0; i < material_->lobe_count; ++i) {
        if (!(mask & (1u << i)) || probability_[i] <= 0) continue;
        share += probability_[i];
        float pdf_v, pdf_l;
        out.f += lobe_value(i, v, l, pdf_v, pdf_l);
        density += probability_[i] * (radiance ? pdf_v : pdf_l);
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
        Vec3 factor = lobe.kind == LobeKind::Diffuse ? Vec3{1, 1, 1} : reflection_fresnel(lobe, mu);
        out.weight = lobe.weight * factor * (1.0f / chosen_share);
        return out;
    }
    Vec3 incoming = -from_world_;
    GlassSample g = sample_glass(incoming, glass_normal(point_, incoming), lobe.ior, s.u);
    if (!glass_direction_valid(point_, g.direction, g.reflected)) return out;
    out.direction = g.direction;
    out.transmitted = !g.reflected;
    Vec3 tint = g.reflected ? lobe.tint : lobe.color;
    // Radiance is compressed by eta^2 entering a denser medium; flux is not.
    float compression = transport_ == Transport::Radiance ? 1.0f / (g.eta_ratio * g.eta_ratio) : 1.0f;
    out.weight = lobe.weight * tint * (compression / chosen_share);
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
    if (lobe.delta() || lobe.kind == LobeKind::Glass) return sample_delta(chosen, probability_[chosen] / share, s);
    Vec3 t;
    if (lobe.kind == LobeKind::Diffuse) {
        t = sample_cosine_hemisphere(s);
    } else {
        GgxSample g = sample_ggx(from_, lobe.alpha, s);
        if (g.weight <= 0) return out;
        t = g.wi;
    }
    out.direction = frame_.to_world(t);
    if (dot(out.direction, point_.facing_normal) <= 0) return out;
    BsdfEvaluation e = evaluate(out.direction, mask);
    if (!(e.pdf > 0)) return out;
    out.pdf = e.pdf;
    out.weight = e.f * (std::fabs(t.z) / e.pdf);
    return out;
}

}  // namespace appm
