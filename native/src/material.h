// A surface material as Cycles builds it from a node tree: a short list of
// weighted lobes (closures) plus two-sided emission. The exporter flattens
// Mix and Add shaders and the Principled BSDF's components into this list;
// surface_bsdf.h evaluates and samples the sum.
#pragma once
#include <array>
#include <cstdint>
#include <memory>

#include "microfacet.h"
#include "microfacet_glass.h"
#include "oren_nayar.h"
#include "vec3.h"

namespace appm {

enum class LobeKind : int {
    Diffuse = 0,   // Lambert (color is the albedo), or Oren-Nayar when sigma > 0
    Glossy = 1,    // GGX reflection, constant Fresnel `color` (Glossy BSDF)
    Metal = 2,     // GGX reflection, F82-tint Fresnel, F0 = color, tint (Principled metallic)
    Specular = 3,  // GGX reflection, Principled dielectric Fresnel, F0 = color, IOR ior; layered over a Diffuse
    Glass = 4,     // GGX reflection and refraction, dielectric Fresnel of ior, tints tint (reflection) and color
};
constexpr int kLobeKindCount = 5;

// A lobe whose roughness comes from a texture keeps its tables at these
// roughnesses (0, 1/16, ..., 1) and reads them between the two nearest.
constexpr int kRoughnessSteps = 17;
struct RoughnessTables {
    std::array<GgxAlbedoTable, kRoughnessSteps> albedo, blend;
    std::array<std::array<GgxAlbedoTable, 2>, kRoughnessSteps> glass;
};
// The smallest alpha of a lobe whose roughness varies: it stays a GGX lobe
// (never a delta) where its texture reads 0.
constexpr float kTexturedMinimumAlpha = 2e-3f;

enum class MixPart : int { None = 0, Factor = 1, OneMinusFactor = 2 };

// Which of a lobe's colours come from its material's colour texture at each
// point (SurfacePoint::color) instead of the lobe's own.
enum class LobeTexture : int {
    None = 0,
    Color = 1,            // Diffuse albedo, Glass transmission tint
    ColorSquareRoot = 2,  // the Principled transmission: sqrt of the base colour
    ColorAndTint = 3,     // the Glass BSDF: transmission and reflection tint
};
constexpr int kMaxLobes = 8;

struct Lobe {
    LobeKind kind = LobeKind::Diffuse;
    Vec3 weight{1, 1, 1};  // the closure weight (mix factors, Principled component weights)
    Vec3 color{0.8f, 0.8f, 0.8f};
    Vec3 tint{1, 1, 1};  // Metal: the F82 tint; Glass: the reflection tint
    float alpha = 0;     // GGX alpha = roughness^2; 0: a delta lobe (mirror or smooth glass)
    float ior = 1.45f;   // Specular, Glass
    float sigma = 0;     // Diffuse: the Oren-Nayar roughness (Blender's); 0: Lambert
    int layer = -1;      // Diffuse: the Specular lobe above it, whose albedo it loses (Cycles' layering)
    LobeTexture textured = LobeTexture::None;  // which colours come from the material's colour texture
    // A part of a Mix Shader whose factor t comes from its material's mix
    // texture (SurfacePoint::mix): the weight is times t (second shader) or
    // 1 - t (first), per point.
    MixPart mix = MixPart::None;
    // Its roughness from the material's roughness texture (SurfacePoint::
    // roughness) instead of alpha: tables at every kRoughnessSteps, shared.
    bool roughness_textured = false;
    std::shared_ptr<const RoughnessTables> roughness_tables;

    // Derived by finish_lobe():
    float f0_real = 0;      // Specular: F0 of ior, the start of the blend to 1
    Vec3 f82_b;             // Metal: Schlick minus this times mu (1 - mu)^6
    Vec3 fresnel_average;   // reflection lobes: 2 int F(mu) mu dmu, the energy compensation's colour
    GgxAlbedoTable albedo;  // reflection lobes: E(mu) of the white single-scattering lobe
    GgxAlbedoTable blend;   // Specular: the E-weighted average of the Fresnel blend factor at mu
    GgxAlbedoTable glass_albedo[2];  // rough Glass: E(mu) seen from outside [0] and from inside [1]
    OrenNayar oren_nayar;            // Diffuse with sigma > 0: its constants

    bool delta() const {
        return kind != LobeKind::Diffuse && !roughness_textured && alpha * alpha <= kSingularAlpha2;
    }
    bool lambert() const { return kind == LobeKind::Diffuse && sigma <= 0; }
    bool reflects_only() const { return kind == LobeKind::Glossy || kind == LobeKind::Metal || kind == LobeKind::Specular; }
};

struct Material {
    std::array<Lobe, kMaxLobes> lobes;
    int lobe_count = 0;
    Vec3 emission{0, 0, 0};  // radiance, emitted on both sides
    bool emits() const { return !is_black(emission); }
    uint32_t all_lobes() const { return (1u << lobe_count) - 1u; }
    // A single Lambert lobe: the passes keep their fast path for it.
    bool is_plain_diffuse() const { return lobe_count == 1 && lobes[0].lambert() && lobes[0].layer < 0; }
};

// The tables of a lobe whose roughness comes from a texture (its kind, IOR
// and F0 set), at each of kRoughnessSteps.
std::shared_ptr<const RoughnessTables> roughness_tables(const Lobe& lobe);

// Fills a lobe's derived fields (tables, Fresnel constants) and clamps its
// parameters; throws nothing (the scene validated the inputs).
void finish_lobe(Lobe& lobe);

// The Fresnel colour of a reflection lobe at cos_d, the cosine between the
// view and the microfacet normal.
Vec3 reflection_fresnel(const Lobe& lobe, float cos_d);
// The same with the lobe's colour (and a metal's F82 constant) given: a
// colour texture's value at a point.
Vec3 reflection_fresnel(const Lobe& lobe, Vec3 color, Vec3 f82_b, float cos_d);
// The F82-tint constant of a metal of F0 `f0` and tint, and the cosine-
// weighted mean of its Fresnel (the energy compensation's colour).
Vec3 f82_tint_b(Vec3 f0, Vec3 tint);
Vec3 metal_fresnel_average(Vec3 f0, Vec3 f82_b);

// The Principled specular's blend from F0 (f0_real, of `ior`) to 1 at cos_d:
// how far the real dielectric Fresnel has come from its own F0 (Cycles'
// generalized Schlick with a negative exponent).
float principled_blend(float cos_d, float ior, float f0_real);

// The share of light a Specular lobe reflects at view cosine mu, including
// its energy compensation (Cycles' albedo estimate, which the lobes below it
// lose: closure layering), from the layer's tables at this point (its
// roughness may vary over the surface). One minus its largest channel
// weights the base.
Vec3 specular_layer_albedo(const Lobe& specular, bool delta, const TableBlend& albedo, const TableBlend& blend,
                           float mu);

// A lobe of Cycles' Glossy BSDF, or Principled metallic (f82_tint non-null),
// of Blender roughness r.
Lobe make_reflection_lobe(float roughness, Vec3 color, const Vec3* f82_tint = nullptr);

}  // namespace appm
