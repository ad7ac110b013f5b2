// The BSDF of a material at one surface point: the sum of its lobes
// (material.h), evaluated and sampled in the shading frame. Every pass uses
// it: the camera pass continues through sharp lobes and stops at rough ones,
// direct light evaluates it towards the light, the gather evaluates it per
// photon (pbrt's SPPM), and photons scatter by its sampling.
//
// Sampling picks one lobe in proportion to its weight times an estimate of
// its albedo from the direction sampling starts at, then samples that lobe;
// the weight is the whole (masked) BSDF over the lobes' combined density
// (one-sample MIS, the balance heuristic over lobes, as Cycles does). A
// `mask` of lobes restricts both to a part of the sum: the camera pass
// splits the BSDF into the lobes it gathers with and the ones it continues
// through, each estimated in its own branch.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>

#include "material.h"
#include "progressive_statistics.h"
#include "scene.h"

namespace appm {

// Which way light flows along the path being built. Radiance: from the
// camera, `from` is the view; the BSDF's view-dependent terms (energy
// compensation, layering) are read at `from`, and refraction compresses
// radiance by eta^2. Importance (photons, which carry flux): `from` is where
// the photon came from, the view is the sampled direction, no eta^2.
enum class Transport { Radiance, Importance };

// A lobe's colour at a point: its own, or its material's colour texture's
// (its square root for the Principled transmission), at most 1 except for
// glass.
inline Vec3 lobe_color(const Lobe& l, const SurfacePoint& sp) {
    if (l.textured == LobeTexture::None || l.kind == LobeKind::Specular) return l.color;
    Vec3 c{std::max(sp.color.x, 0.0f), std::max(sp.color.y, 0.0f), std::max(sp.color.z, 0.0f)};
    if (l.textured == LobeTexture::ColorSquareRoot) c = {std::sqrt(c.x), std::sqrt(c.y), std::sqrt(c.z)};
    if (l.kind != LobeKind::Glass) c = {std::min(c.x, 1.0f), std::min(c.y, 1.0f), std::min(c.z, 1.0f)};
    return c;
}

// A lobe's weight at a point: its own, times a textured Mix factor's share.
inline Vec3 lobe_weight(const Lobe& l, const SurfacePoint& sp) {
    switch (l.mix) {
        case MixPart::Factor: return l.weight * sp.mix;
        case MixPart::OneMinusFactor: return l.weight * (1.0f - sp.mix);
        default: return l.weight;
    }
}

struct BsdfEvaluation {
    Vec3 f;         // the masked BSDF (no cosine)
    float pdf = 0;  // the density with which sample() with the same mask picks `to` (solid angle)
};

struct BsdfSample {
    Vec3 direction;       // world space; away from the surface
    Vec3 weight;          // f |cos| / pdf over the masked lobes; black when the sample failed
    float pdf = 0;        // as BsdfEvaluation::pdf; 0 for a delta lobe
    bool delta = false;   // a mirror or smooth-glass direction
    bool transmitted = false;  // crossed the surface (glass)
    bool diffuse = false;      // by a diffuse lobe
    bool unbent = false;       // straight through glass of IOR 1 (a Transparent BSDF)
};

// The kind of the ray that continues a path after a BSDF sample (Blender's
// ray types): straight through a Transparent BSDF it stays the ray it was, as
// in Cycles; otherwise diffuse, transmission (refracted) or glossy.
inline RayKind ray_kind_after(const BsdfSample& s, RayKind before) {
    if (s.unbent) return before;
    if (s.transmitted) return kTransmissionRay;
    return s.diffuse ? kDiffuseRay : kGlossyRay;
}

// How the denoiser's guides read a point (denoising_features.h), as Cycles
// 4.2-5.0 split its closures: diffuse lobes and reflection lobes rougher than
// this GGX alpha count as the surface's albedo; sharper ones are looked through.
constexpr float kDenoisingDiffuseAlpha = 0.075f;
struct DenoisingSplit {
    Vec3 diffuse_albedo, specular_albedo;  // the sums of the lobes' albedo estimates from the view
    float diffuse_share = 0;               // the diffuse lobes' share of the sampling weight
    uint32_t specular_lobes = 0;           // the sharp lobes that reflect
};

class SurfaceBsdf {
public:
    // `from` is unit and away from the surface, on the side of sp's facing normal.
    SurfaceBsdf(const Material& m, const SurfacePoint& sp, Vec3 from, Transport transport);

    // The probability that sample() over all lobes picks a lobe of `mask`.
    float probability(uint32_t mask) const;
    // The sum of the albedo estimates (weight included) of the lobes of `mask`, from the view.
    Vec3 albedo(uint32_t mask) const;
    // Whether `mask` has a lobe that direction sampling can find and light sampling can too (not delta).
    bool has_smooth_lobe(uint32_t mask) const;
    // The lobes a camera path gathers with here: Diffuse, and reflection
    // lobes at least gather_alpha rough at this point (their roughness may
    // come from a texture); glass and sharper lobes continue the path.
    uint32_t gather_lobes(float gather_alpha) const;
    // Whether `mask` has a rough glass lobe (light passes it from the far side, and not as a delta).
    bool refracts_smoothly(uint32_t mask) const;
    // Whether every lobe of `mask` is Lambert (a constant BSDF; not Oren-Nayar).
    bool lambert_only(uint32_t mask) const;
    // Whether every lobe of `mask` is diffuse (Lambert or Oren-Nayar): a light sample alone does well.
    bool diffuse_only(uint32_t mask) const;

    // The lobes split as the denoiser's guides read them.
    DenoisingSplit denoising_split() const;

    BsdfEvaluation evaluate(Vec3 to, uint32_t mask) const;
    // u picks the lobe, s samples it (a smooth-glass lobe uses s.u for its Fresnel choice).
    BsdfSample sample(uint32_t mask, float u, Sample2 s) const;

private:
    // The lobe's value (weight included) between `from` and `to` (local),
    // and the density with which sampling it from `from` picks `to`.
    Vec3 lobe_value(int i, Vec3 from, Vec3 to, float& pdf) const;
    Vec3 glass_value(const Lobe& lobe, Vec3 from, Vec3 to, float& pdf) const;
    // Energy compensation or layering at the view; `inside`: seen from
    // inside a glass (its own albedo table).
    Vec3 view_factor(int i, float mu_view, bool inside) const;
    BsdfSample sample_delta(int i, float chosen_share, Sample2 s) const;
    // A lobe's colour and tint here: its own, or its material's colour texture's.
    Vec3 color_of(const Lobe& lobe) const;
    Vec3 weight_of(const Lobe& lobe) const { return lobe_weight(lobe, point_); }
    Vec3 tint_of(const Lobe& lobe) const;
    float reflection_choice(const Lobe& lobe, float fresnel) const;

    const Material* material_;
    SurfacePoint point_;  // a copy: a visible point rebuilds its BSDF from its own fields
    Frame frame_;
    Vec3 from_world_, from_;  // `from` in world space and in the shading frame
    Transport transport_;
    bool outside_;  // `from` is on the geometric normal's side (glass: entering)
    float probability_[kMaxLobes] = {};  // of picking each lobe, summing to 1 (all 0 if nothing reflects)
    Vec3 lobe_albedo_[kMaxLobes];        // each lobe's weight times its albedo estimate from `from`
    Vec3 view_factor_[kMaxLobes];        // Radiance: view_factor at `from`
    // Each lobe's colour here (its own or its texture's) and what a
    // reflection lobe derives from it: the F82 constant, the Fresnel mean.
    Vec3 color_[kMaxLobes], f82_b_[kMaxLobes], fresnel_average_[kMaxLobes];
    // Each lobe's roughness here and its tables for it (between two of its
    // tabulated roughnesses when a texture gives the roughness).
    float alpha_[kMaxLobes] = {};
    bool delta_[kMaxLobes] = {};
    TableBlend albedo_[kMaxLobes], blend_[kMaxLobes], glass_albedo_[kMaxLobes][2];
    float layering_factor(const Lobe& base, float mu_view) const;
    Vec3 layer_albedo(int specular, float mu) const;
};

// The albedo of a material that is one Lambert lobe (Material::is_plain_diffuse),
// textured or not: the passes' fast path for the most common surface.
inline Vec3 plain_diffuse_albedo(const Material& m, const SurfacePoint& sp) {
    return lobe_weight(m.lobes[0], sp) * lobe_color(m.lobes[0], sp);
}

// A visible point's surface, to rebuild its BSDF in later steps of the pass.
// Its geometric normal is taken as its facing normal: they differ only in
// sign, which only glass reads, and glass never gathers.
inline SurfacePoint visible_surface_point(const VisiblePoint& vp) {
    SurfacePoint sp;
    sp.position = vp.position;
    sp.geometric_normal = vp.normal;
    sp.facing_normal = vp.normal;
    sp.shading_normal = vp.shading_normal;
    sp.material = vp.material;
    sp.triangle = 0;
    sp.color = vp.color;
    sp.mix = vp.mix;
    sp.roughness = vp.roughness;
    // A normal-mapped visible point keeps no smooth normal of its own: its geometric one stands in.
    sp.mapped_normal = vp.mapped_normal;
    sp.smooth_normal = vp.normal;
    return sp;
}

}  // namespace appm
