// A validated scene: triangles with materials, emitters, the world, and the
// Embree structure over the triangles. Built once, read by every pass.
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "bsdf.h"
#include "surface_visibility.h"
#include "embree_scene.h"
#include "material.h"
#include "scene_records.h"
#include "shader_program.h"
#include "light_tree.h"
#include "lights.h"
#include "texture.h"
#include "vec3.h"

namespace appm {

// The one-lobe materials of a material record's kind, without lobe records
// (the engine tests' and the simple scenes' vocabulary): lobes describe any material.
enum class MaterialKind : int { Diffuse = 0, Mirror = 1, Glass = 2, Glossy = 3, Metal = 4 };

// The caller's geometry arrays and records (scene_records.h), borrowed for the
// duration of the Scene constructor.
struct SceneInput {
    const float* positions = nullptr;  // (vertex_count, 3)
    size_t vertex_count = 0;
    const uint32_t* triangles = nullptr;  // (triangle_count, 3)
    const uint32_t* triangle_material = nullptr;  // (triangle_count,)
    size_t triangle_count = 0;
    // The object each triangle belongs to, a row of `objects`; null: every triangle is object 0's.
    const uint32_t* triangle_object = nullptr;  // (triangle_count,) or null
    const ObjectRecord* objects = nullptr;
    size_t object_count = 0;
    const float* corner_normals = nullptr;  // (triangle_count, 3, 3) or null
    const float* corner_uvs = nullptr;      // (triangle_count, 3, 2) active render UV map, or null (all (0, 0))
    // (triangle_count, 3, 4) the render UV map's tangent (world space) and bitangent sign per corner, for
    // tangent-space normal maps, or null.
    const float* corner_tangents = nullptr;
    const float* corner_colors = nullptr;  // (t, 3, 4): a color attribute's RGBA per corner, or null
    const MaterialRecord* materials = nullptr;
    size_t material_count = 0;
    // The lobes of every material, when given (even none: then no material
    // reflects); without them each material makes one lobe of its own kind.
    bool has_lobes = false;
    const LobeRecord* lobes = nullptr;
    size_t lobe_count = 0;
    const LightRecord* lights = nullptr;
    size_t light_count = 0;
    const TextureRecord* textures = nullptr;
    size_t texture_count = 0;
    const ImageRecord* images = nullptr;
    size_t image_count = 0;
    // The shader-node programs' nodes (shader_program.h), which textures name.
    const NodeRecord* nodes = nullptr;
    size_t node_count = 0;
    // The images' pixels one after another, each (height, width, 3) with row 0 at the bottom.
    const float* image_pixels = nullptr;  // (image_pixel_count, 3)
    size_t image_pixel_count = 0;
    WorldRecord world;
};

// The material of `count` lobe records (all of material 0), validated and
// built as a scene builds its materials: the BSDF tests' entry point.
Material material_of_lobes(const LobeRecord* lobes, size_t count);

// Where a ray met a surface, with both normals facing the side it came from.
struct SurfacePoint {
    Vec3 position;
    Vec3 geometric_normal;  // unit, by the winding: outside of a closed glass mesh
    Vec3 facing_normal;   // geometric normal, on the arriving side
    Vec3 shading_normal;  // interpolated normal, on the same side
    const Material* material = nullptr;
    uint32_t triangle = 0;
    float barycentric[2] = {0, 0};  // of the triangle's vertices 1 and 2
    float uv[2] = {0, 0};  // the active render UV map, interpolated
    // The material's colour texture at this point (read by its textured
    // lobes: Lobe::textured), and its emission there (read this, not
    // material->emission).
    Vec3 color, emission;
    float mix = 0;  // the material's mix texture here (Lobe::mix), luminance clamped to [0, 1]
    float roughness = 0;  // the material's roughness texture here (Lobe::roughness_textured), likewise
    bool mapped_normal = false;  // the shading normal is the material's normal program's (a Normal Map)
    Vec3 smooth_normal;          // then: the mesh's own shading normal (bump_shadowing_term's `smooth`)
};

// The normal glass refracts about: the smooth shading normal turned to the
// mesh's outside (so that inside and outside still follow the winding), or the
// geometric normal where the shading normal would put the ray on the other side.
inline Vec3 glass_normal(const SurfacePoint& sp, Vec3 direction) {
    Vec3 outward = dot(sp.shading_normal, sp.geometric_normal) > 0 ? sp.shading_normal : -sp.shading_normal;
    bool agrees = (dot(direction, outward) < 0) == (dot(direction, sp.geometric_normal) < 0);
    return agrees ? outward : sp.geometric_normal;
}

// Whether a sampled glass direction leaves on the geometric side it should:
// reflections stay on the arriving side, refractions cross the surface.
inline bool glass_direction_valid(const SurfacePoint& sp, Vec3 direction, bool reflected) {
    float side = dot(direction, sp.facing_normal);
    return reflected ? side > 0 : side < 0;
}

// Cryptomatte's layers, in the order of the ids a scene keeps.
enum CryptomatteLayer : int { kCryptomatteObject = 0, kCryptomatteMaterial = 1, kCryptomatteAsset = 2 };
constexpr int kCryptomatteLayers = 3;

// The textures a material reads (-1: none).
struct MaterialTextures {
    int32_t color = -1, emission = -1, mix = -1, roughness = -1, normal = -1;
    bool normal_first = false;  // MaterialRecord::normal_first
};

class Scene {
public:
    // Throws std::invalid_argument (ValueError in Python) naming the array and
    // the first bad index. Zero-area triangles are dropped and counted.
    explicit Scene(const SceneInput& input);

    // The closest surface a ray of `kind` meets (surfaces hidden from the
    // kind and the holes of cutouts let it through).
    RayHit intersect(Vec3 origin, Vec3 direction, float t_far, RayKind kind) const {
        return embree_->intersect(origin, direction, 0.0f, t_far, kind);
    }
    // Whether geometry blocks origin + t * direction for t in (0, t_far], for a shadow ray by default.
    bool occluded(Vec3 origin, Vec3 direction, float t_far, RayKind kind = kShadowRay) const {
        return embree_->occluded(origin, direction, 0.0f, t_far, kind);
    }
    // The probability that a ray stops at the hit (1 but for alpha cutouts): what a photon
    // deposited there is divided by, so that the cutout's density of light is the light's.
    float opacity(const RayHit& hit) const {
        return visibility_ ? visibility_->opacity(hit.triangle, hit.u, hit.v) : 1.0f;
    }
    // Whether rays of `kind` hit the triangle (Object > Visibility).
    bool seen_by(uint32_t kept, RayKind kind) const {
        return ((visibility_ ? visibility_->kinds(kept) : kAnyRay) & kind) != 0;
    }
    // Some surface casts no shadow (hidden from shadow rays): photons' first flight must go through it.
    bool has_shadowless_surfaces() const { return has_shadowless_surfaces_; }
    // A ray of `kind` that made this hit sees nothing there: a camera ray meeting a holdout (black, alpha 0).
    bool held_out(const RayHit& hit, RayKind kind) const {
        return kind == kCameraRay && hit.hit() && !holdout_.empty() && holdout_[triangle_material_[hit.triangle]];
    }
    // camera_ray: the ray is the camera's own (straight through Transparent BSDFs too), which the programs'
    // Light Path > Is Camera Ray reads; every other ray (bounces, light samples, photons) is not.
    SurfacePoint surface_point(const RayHit& hit, Vec3 direction, bool camera_ray = false) const;
    // The emission where a ray hit (black for a miss or a triangle that does not emit).
    Vec3 emission_at(const RayHit& hit, Vec3 direction) const {
        if (!hit.hit() || triangle_emitter(hit.triangle) < 0) return {0, 0, 0};
        return surface_point(hit, direction).emission;
    }

    // Offset that moves a ray origin off its surface without skipping thin
    // geometry: relative to the magnitude of the coordinates (float spacing).
    float ray_offset(Vec3 p) const { return 1e-5f * std::max(max_abs_component(p), offset_floor_); }

    const std::vector<Emitter>& emitters() const { return emitters_; }
    // The emitters [0, light_emitter_count()) are the lights, the only ones a
    // ray can meet off the geometry (for_each_visible_light); emissive
    // triangles and the world follow.
    size_t light_emitter_count() const { return light_emitter_count_; }
    // Photons leave emitters by power; light samples choose them by their importance at the receiver.
    const EmitterDistribution& emitter_distribution() const { return *distribution_; }
    const LightTree& light_tree() const { return *light_tree_; }
    // The background's radiance towards `direction` (unit, away from the scene).
    Vec3 world_radiance(Vec3 direction) const {
        return environment_ ? environment_->radiance(direction) : world_radiance_;
    }
    // Camera rays that miss see the world (Blender's Ray Visibility > Camera).
    bool world_camera_visible() const { return world_camera_visible_; }
    // The world has an Environment Texture (its light varies with direction).
    bool world_has_map() const { return environment_ != nullptr; }
    const EnvironmentMap* environment() const { return environment_.get(); }
    const SceneBounds& bounds() const { return bounds_; }
    size_t triangle_count() const { return triangles_.size(); }
    size_t dropped_triangles() const { return dropped_; }
    uint32_t original_triangle(uint32_t kept) const { return original_index_[kept]; }
    bool has_light() const { return !distribution_->empty(); }
    // The emitter of an emissive kept triangle, or -1; the world's emitter, or -1.
    int triangle_emitter(uint32_t kept) const { return triangle_emitter_.empty() ? -1 : triangle_emitter_[kept]; }
    int world_emitter() const { return world_emitter_; }
    // The pass indices of a kept triangle's object and material (Blender's Object and
    // Material Index passes); 0 where the scene gives none.
    int object_pass_index(uint32_t kept) const {
        return triangle_object_.empty() ? 0 : objects_[triangle_object_[kept]].pass_index;
    }
    int material_pass_index(uint32_t kept) const { return material_pass_index_[triangle_material_[kept]]; }
    // The Cryptomatte ids of a kept triangle's object, material and asset (CryptomatteLayer order).
    float cryptomatte_id(uint32_t kept, CryptomatteLayer layer) const {
        if (layer == kCryptomatteMaterial) return material_cryptomatte_[triangle_material_[kept]];
        if (triangle_object_.empty()) return 0.0f;
        const ObjectRecord& o = objects_[triangle_object_[kept]];
        return layer == kCryptomatteObject ? o.cryptomatte_object : o.cryptomatte_asset;
    }
    // Memory of the images the textures read (float RGB), each image once.
    size_t texture_bytes() const;
    // A texture's value at a surface point seen along `direction` (an image at the point's UV,
    // or its shader-node program there).
    Vec3 texture_value(int texture, const SurfacePoint& sp, Vec3 direction, bool camera_ray = false) const;
    // The steps a program's Bump nodes take from the point (ShadingContext::bump_step, bump_uv_step).
    void bump_steps(ShadingContext& at, const SurfacePoint& sp) const;

private:
    // The point's geometry, normals, material and UV (no texture read).
    SurfacePoint surface_geometry(const RayHit& hit, Vec3 direction) const;
    // The mean of a texture over a kept triangle: 8 x 8 stratified points. What an emissive
    // textured triangle sends as photons and light samples; the camera sees it point by point.
    Vec3 mean_over_triangle(uint32_t kept, int texture) const;
    // A normal program's value made the point's shading normal: unit, and no mirror direction of the
    // view below the surface (Cycles' ensure_valid_specular_reflection); the mesh's own where it is
    // zero or not finite.
    Vec3 valid_shading_normal(Vec3 n, const SurfacePoint& sp, Vec3 direction) const;

    std::vector<Vec3> positions_;
    std::vector<std::array<uint32_t, 3>> triangles_;  // kept (non-degenerate) triangles
    std::vector<uint32_t> original_index_;             // kept -> input triangle index
    std::vector<uint32_t> triangle_material_;
    std::vector<uint32_t> triangle_object_;            // per kept triangle, or empty: all object 0
    std::vector<ObjectRecord> objects_;                // per object: pass index, Cryptomatte ids
    std::vector<ObjectFrame> object_frames_;           // per object: its frame, as programs read it
    std::vector<int32_t> material_pass_index_;         // per material
    std::vector<float> material_cryptomatte_;          // per material
    std::vector<Vec3> geometric_normals_;              // unit, per kept triangle
    // Shading normals of the smooth triangles only: smooth_index_[t] indexes
    // corner_normals_, or is kFlat where all corners equal the face normal
    // (most triangles of most scenes), which skips the interpolation per hit.
    static constexpr uint32_t kFlat = 0xffffffffu;
    std::vector<uint32_t> smooth_index_;               // per kept triangle, or empty
    std::vector<std::array<Vec3, 3>> corner_normals_;
    std::vector<Material> materials_;
    std::vector<std::array<float, 6>> corner_uvs_;  // per kept triangle (u, v of each corner), or empty
    std::vector<std::array<float, 12>> corner_colors_;  // per kept triangle (RGBA per corner), or empty
    std::vector<std::array<float, 12>> corner_tangents_;  // per kept triangle (tangent, sign per corner), or empty
    std::vector<TextureImage> images_;
    std::vector<Texture> textures_;  // refer to images_
    std::vector<ShaderProgram> programs_;  // per texture: its program, or empty (an image texture)
    std::vector<MaterialTextures> material_textures_;  // per material, or empty without textures
    std::vector<Emitter> emitters_;  // lights (input order), emissive triangles, world
    size_t light_emitter_count_ = 0;
    std::vector<int32_t> triangle_emitter_;  // per kept triangle, or empty when none emits
    int world_emitter_ = -1;
    std::unique_ptr<EmitterDistribution> distribution_;
    std::unique_ptr<LightTree> light_tree_;
    Vec3 world_radiance_;  // uniform, without a map
    bool world_camera_visible_ = true;
    std::shared_ptr<const EnvironmentMap> environment_;  // reads textures_
    SceneBounds bounds_;
    float offset_floor_ = 1.0f;
    size_t dropped_ = 0;
    std::vector<uint8_t> holdout_;  // per material, or empty when none is
    bool has_shadowless_surfaces_ = false;
    std::unique_ptr<SurfaceVisibility> visibility_;  // null: every ray stops at every surface; read by embree_
    std::unique_ptr<EmbreeScene> embree_;
};

}  // namespace appm
