// The scene's records as the caller gives them, one struct per kind of
// datablock, each with its field table (record_layout.h). This file is the
// one place a field is declared: Python's dtypes, defaults, documentation and
// the scene's validation all follow from it. Adding a field: its member and
// its table line here, its use in the engine, its value in the add-on's export.
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>

#include "record_layout.h"

namespace appm {

// A material. Its lobes come from the lobe table when the scene has one;
// otherwise kind, color, ior, roughness and specular_tint make one lobe (the
// vocabulary of the engine tests and simple scenes).
struct MaterialRecord {
    int32_t kind = 0;
    float color[3] = {0.8f, 0.8f, 0.8f};
    float ior = 1.45f;
    float roughness = 0;
    float specular_tint[3] = {1, 1, 1};
    float emission[3] = {0, 0, 0};
    int32_t color_texture = -1;
    int32_t emission_texture = -1;
    int32_t mix_texture = -1;
    int32_t roughness_texture = -1;
    float opacity = 1;
    int32_t opacity_texture = -1;
    int32_t visibility = 31;  // every RayKind
    int32_t holdout = 0;
    int32_t pass_index = 0;
    float cryptomatte = 0;
    int32_t normal_texture = -1;
    int32_t normal_first = 0;
};
template <>
struct RecordLayout<MaterialRecord> {
    static constexpr const char* name = "material";
    static constexpr const char* table = "materials";
    static constexpr std::array<RecordField, 18> fields = {
        APPM_FIELD(MaterialRecord, kind, one_of(0, 4), "one-lobe kind (DIFFUSE, MIRROR, GLASS, GLOSSY, METAL), without lobes"),
        APPM_FIELD(MaterialRecord, color, non_negative(), "one-lobe colour (glass: also its tint), without lobes"),
        APPM_FIELD(MaterialRecord, ior, positive(), "one-lobe index of refraction, without lobes"),
        APPM_FIELD(MaterialRecord, roughness, non_negative(), "one-lobe Blender roughness, without lobes"),
        APPM_FIELD(MaterialRecord, specular_tint, non_negative(), "one-lobe METAL's F82 tint, without lobes"),
        APPM_FIELD(MaterialRecord, emission, non_negative(), "emitted radiance, both sides"),
        APPM_FIELD(MaterialRecord, color_texture, index_or_none(RecordTable::Texture),
                   "texture of the textured lobes' colours, or -1"),
        APPM_FIELD(MaterialRecord, emission_texture, index_or_none(RecordTable::Texture),
                   "texture of the emission, or -1"),
        APPM_FIELD(MaterialRecord, mix_texture, index_or_none(RecordTable::Texture),
                   "texture of a Mix Shader's factor (its luminance), or -1"),
        APPM_FIELD(MaterialRecord, roughness_texture, index_or_none(RecordTable::Texture),
                   "texture of the roughness (its luminance), or -1"),
        APPM_FIELD(MaterialRecord, opacity, fraction(),
                   "probability that a ray stops at the surface (alpha cutouts; 1: opaque), times the opacity "
                   "texture's luminance when there is one"),
        APPM_FIELD(MaterialRecord, opacity_texture, index_or_none(RecordTable::Texture),
                   "texture of the opacity (its luminance), or -1"),
        APPM_FIELD(MaterialRecord, visibility, one_of(0, 31),
                   "the rays that hit its surfaces, RAY_CAMERA | RAY_DIFFUSE | RAY_GLOSSY | RAY_TRANSMISSION | "
                   "RAY_SHADOW (Object > Visibility; one material row per object visibility)"),
        APPM_FIELD(MaterialRecord, holdout, flag(),
                   "1: camera rays that hit it see nothing, alpha 0 (Blender's holdout)"),
        APPM_FIELD(MaterialRecord, pass_index, any(), "Material > Settings > Pass Index: the Material Index pass"),
        APPM_FIELD(MaterialRecord, cryptomatte, any(), "its Cryptomatte id: the hash of its name as a float"),
        APPM_FIELD(MaterialRecord, normal_texture, index_or_none(RecordTable::Texture),
                   "a program giving the shading normal per point (a Normal Map node on the BSDFs' Normal), or -1"),
        APPM_FIELD(MaterialRecord, normal_first, flag(),
                   "1: normal_texture is the bump of the Material Output's Displacement, which every other program "
                   "reads as the shading normal (Cycles' Set Normal); 0: it is the BSDFs' own, read by none"),
    };
};
static_assert(covers_record<MaterialRecord>(RecordLayout<MaterialRecord>::fields));

// The slots of the Object, Instancer and View Layer attributes a scene's programs may read: each distinct
// (type, name) is one.
constexpr int kObjectAttributes = 8;

// One object instance the triangles belong to (SceneInput::triangle_object).

struct ObjectRecord {
    int32_t pass_index = 0;
    float cryptomatte_object = 0;
    float cryptomatte_asset = 0;
    float matrix[3][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}};  // object to world, row-major
    float texture_space[2][3] = {{0, 0, 0}, {1, 1, 1}};  // the mesh's texture space: location, size
    float color[4] = {1, 1, 1, 1};  // Object > Viewport Display > Color (Object Info's Color and Alpha)
    float random = 0;               // Object Info's Random
    // The Attribute nodes of the Object, Instancer and View Layer types: this object's value of each of the
    // scene's attribute slots (kObjectAttributes), RGBA; 0 where it has none.
    float attributes[kObjectAttributes][4] = {};
};
template <>
struct RecordLayout<ObjectRecord> {
    static constexpr const char* name = "object";
    static constexpr const char* table = "objects";
    static constexpr std::array<RecordField, 8> fields = {
        APPM_FIELD(ObjectRecord, pass_index, any(), "Object > Relations > Pass Index: the Object Index pass"),
        APPM_FIELD(ObjectRecord, cryptomatte_object, any(), "its Cryptomatte id: the hash of its name as a float"),
        APPM_FIELD(ObjectRecord, cryptomatte_asset, any(),
                   "the Cryptomatte id of its asset (the object's topmost parent): the hash of that name"),
        APPM_FIELD(ObjectRecord, matrix, any(),
                   "object to world (3 x 4, row-major): shader programs' Object coordinates and normals"),
        APPM_FIELD(ObjectRecord, texture_space, any(),
                   "the mesh's texture space (location, size): Generated = (object - location) / (2 size) + 0.5"),
        APPM_FIELD(ObjectRecord, color, any(), "the object's colour and alpha (Object Info's Color, Alpha)"),
        APPM_FIELD(ObjectRecord, random, any(),
                   "Object Info's Random: the instance's random id / 0xFFFFFFFF, in float32 as Cycles computes it"),
        APPM_FIELD(ObjectRecord, attributes, any(),
                   "per attribute slot (OBJECT_ATTRIBUTES of them), the RGBA of its Object, Instancer or View Layer "
                   "attribute"),
    };
};
static_assert(covers_record<ObjectRecord>(RecordLayout<ObjectRecord>::fields));

// One lobe of a material (material.h's Lobe as given).
struct LobeRecord {
    int32_t material = -1;  // none: each lobe must name its material
    int32_t kind = 0;
    float weight[3] = {1, 1, 1};
    float color[3] = {0.8f, 0.8f, 0.8f};
    float tint[3] = {1, 1, 1};
    float roughness = 0;
    float ior = 1.45f;
    int32_t layer = -1;
    int32_t textured = 0;
    int32_t mix = 0;
    int32_t roughness_textured = 0;
};
template <>
struct RecordLayout<LobeRecord> {
    static constexpr const char* name = "lobe";
    static constexpr const char* table = "lobes";
    static constexpr std::array<RecordField, 11> fields = {
        APPM_FIELD(LobeRecord, material, index_of(RecordTable::Material), "the material the lobe belongs to"),
        APPM_FIELD(LobeRecord, kind, one_of(0, 4), "LOBE_DIFFUSE, LOBE_GLOSSY, LOBE_METAL, LOBE_SPECULAR, LOBE_GLASS"),
        APPM_FIELD(LobeRecord, weight, non_negative(), "the lobe's weight in its material"),
        APPM_FIELD(LobeRecord, color, non_negative(), "albedo, F0 or reflection colour"),
        APPM_FIELD(LobeRecord, tint, non_negative(), "METAL's F82 tint, GLASS's transmission tint"),
        APPM_FIELD(LobeRecord, roughness, non_negative(), "Blender roughness (alpha = roughness^2)"),
        APPM_FIELD(LobeRecord, ior, positive(), "index of refraction"),
        APPM_FIELD(LobeRecord, layer, any(),
                   "on a Diffuse lobe: the row of the Specular lobe of its material above it, or -1"),
        APPM_FIELD(LobeRecord, textured, one_of(0, 3),
                   "colours from the material's colour texture: LOBE_TEXTURED codes"),
        APPM_FIELD(LobeRecord, mix, one_of(0, 2), "part of a Mix Shader by its mix texture: LOBE_MIX codes"),
        APPM_FIELD(LobeRecord, roughness_textured, flag(), "1: roughness from the material's roughness texture"),
    };
};
static_assert(covers_record<LobeRecord>(RecordLayout<LobeRecord>::fields));

// One Blender light, as given.
struct LightRecord {
    int32_t kind = 0;
    float matrix[4][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}};  // world matrix, row-major
    float strength[3] = {0, 0, 0};  // colour * energy * 2^exposure: W, or W/m^2 for a sun
    int32_t normalize = 1;
    float radius = 0;
    int32_t soft_falloff = 0;
    float spot_size = 0.785398163f;  // 45 degrees
    float spot_blend = 0.15f;
    int32_t area_shape = 0;
    float area_size[2] = {1, 1};
    float sun_angle = 0;
    int32_t cast_shadow = 1;
};
template <>
struct RecordLayout<LightRecord> {
    static constexpr const char* name = "light";
    static constexpr const char* table = "lights";
    static constexpr std::array<RecordField, 12> fields = {
        APPM_FIELD(LightRecord, kind, one_of(0, 3), "POINT, SPOT, AREA or SUN"),
        APPM_FIELD(LightRecord, matrix, any(), "world matrix, row-major; the light faces its local -Z"),
        APPM_FIELD(LightRecord, strength, non_negative(), "colour * energy * 2^exposure: W, or W/m^2 for a sun"),
        APPM_FIELD(LightRecord, normalize, flag(), "area and point: Blender's normalize (power kept as the size changes)"),
        APPM_FIELD(LightRecord, radius, non_negative(), "point and spot: shadow_soft_size, m"),
        APPM_FIELD(LightRecord, soft_falloff, flag(), "point and spot with a radius: Blender's use_soft_falloff"),
        APPM_FIELD(LightRecord, spot_size, non_negative(), "spot: full cone angle, radians"),
        APPM_FIELD(LightRecord, spot_blend, non_negative(), "spot: Blender's spot_blend"),
        APPM_FIELD(LightRecord, area_shape, one_of(0, 3), "area: SQUARE, RECTANGLE, DISK or ELLIPSE"),
        APPM_FIELD(LightRecord, area_size, non_negative(), "area: size and size_y, m (square and disk read the first)"),
        APPM_FIELD(LightRecord, sun_angle, non_negative(), "sun: angular diameter of its disk, radians"),
        APPM_FIELD(LightRecord, cast_shadow, flag(), "Blender's use_shadow (Cast Shadow); 0: nothing blocks its light"),
    };
};
static_assert(covers_record<LightRecord>(RecordLayout<LightRecord>::fields));

// An image texture node's settings; several may read one image.
struct TextureRecord {
    int32_t image = 0;  // -1: the texture is a shader-node program

    int32_t interpolation = 1;  // Linear
    int32_t extension = 0;      // Repeat
    float uv_transform[2][3] = {{1, 0, 0}, {0, 1, 0}};
    float scale[3] = {1, 1, 1};
    int32_t first_node = -1;  // a shader-node program: its nodes' rows, first to last (its value)
    int32_t last_node = -1;
};
template <>
struct RecordLayout<TextureRecord> {
    static constexpr const char* name = "texture";
    static constexpr const char* table = "textures";
    static constexpr std::array<RecordField, 7> fields = {
        APPM_FIELD(TextureRecord, image, index_or_none(RecordTable::Image),
                   "the image it reads; -1: its value is the program first_node..last_node"),
        APPM_FIELD(TextureRecord, interpolation, one_of(0, 2), "CLOSEST, LINEAR or CUBIC"),
        APPM_FIELD(TextureRecord, extension, one_of(0, 2), "REPEAT, EXTEND or CLIP"),
        APPM_FIELD(TextureRecord, uv_transform, any(), "(u', v') = M (u, v, 1): the Mapping node"),
        APPM_FIELD(TextureRecord, scale, non_negative(), "multiplies the value (an emission's strength)"),
        APPM_FIELD(TextureRecord, first_node, index_or_none(RecordTable::Node),
                   "the first node row of its shader-node program, or -1 (an image)"),
        APPM_FIELD(TextureRecord, last_node, index_or_none(RecordTable::Node),
                   "the program's last node row, whose value is the texture's"),
    };
};
static_assert(covers_record<TextureRecord>(RecordLayout<TextureRecord>::fields));

// One node of a shader-node program (shader_program.h): the op, its mode and, per input, the value
// of an earlier node of the same program or a constant.
constexpr int kNodeInputs = 10;
struct NodeRecord {
    int32_t op = 0;
    int32_t mode = 0;
    int32_t reference = -1;  // Image: a texture row; ColorRamp, Curves: an image row (its table)
    int32_t inputs[kNodeInputs] = {-1, -1, -1, -1, -1, -1, -1, -1, -1, -1};
    float constants[kNodeInputs][3] = {};
    float parameters[4] = {};
};
template <>
struct RecordLayout<NodeRecord> {
    static constexpr const char* name = "node";
    static constexpr const char* table = "nodes";
    static constexpr std::array<RecordField, 6> fields = {
        APPM_FIELD(NodeRecord, op, one_of(0, 33), "the operation (NODE_OPS)"),
        APPM_FIELD(NodeRecord, mode, non_negative_int(), "the op's mode (NODE_MODES: a Math node's operation, ...)"),
        APPM_FIELD(NodeRecord, reference, any(), "Image: its texture row; ColorRamp, Curves: its table's image row; else -1"),
        APPM_FIELD(NodeRecord, inputs, any(),
                   "per input: the row of an earlier node of the same program whose value it reads, or -1"),
        APPM_FIELD(NodeRecord, constants, any(), "per input: its value when not read from a node"),
        APPM_FIELD(NodeRecord, parameters, any(), "the op's options (clamp, interpolate, ...)"),
    };
};
static_assert(covers_record<NodeRecord>(RecordLayout<NodeRecord>::fields));

// An image: its pixels follow the previous image's in image_pixels.
struct ImageRecord {
    int32_t width = 1;
    int32_t height = 1;
    int32_t srgb = 0;
};
template <>
struct RecordLayout<ImageRecord> {
    static constexpr const char* name = "image";
    static constexpr const char* table = "images";
    static constexpr std::array<RecordField, 3> fields = {
        APPM_FIELD(ImageRecord, width, one_of(1, 1 << 30), "pixels"),
        APPM_FIELD(ImageRecord, height, one_of(1, 1 << 30), "pixels; row 0 at the bottom"),
        APPM_FIELD(ImageRecord, srgb, flag(), "1: values are sRGB-encoded, decoded after interpolation"),
    };
};
static_assert(covers_record<ImageRecord>(RecordLayout<ImageRecord>::fields));

// The world: one record. Its radiance is `color`, or with a texture that
// texture's value (its scale the Background Strength) along the direction:
// Cycles' Environment Texture (environment_map.h).
struct WorldRecord {
    float color[3] = {0, 0, 0};
    int32_t texture = -1;
    int32_t projection = 0;  // Equirectangular
    float vector_transform[3][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}};
    int32_t camera_visible = 1;
};
template <>
struct RecordLayout<WorldRecord> {
    static constexpr const char* name = "world";
    static constexpr const char* table = "world";
    static constexpr std::array<RecordField, 5> fields = {
        APPM_FIELD(WorldRecord, color, non_negative(), "uniform radiance of the background (without a texture)"),
        APPM_FIELD(WorldRecord, texture, index_or_none(RecordTable::Texture),
                   "an Environment Texture: the radiance along each direction, or -1"),
        APPM_FIELD(WorldRecord, projection, one_of(0, 1), "the texture's EQUIRECTANGULAR or MIRROR_BALL"),
        APPM_FIELD(WorldRecord, vector_transform, any(),
                   "the texture's Vector = M (direction, 1): Mapping nodes on the direction"),
        APPM_FIELD(WorldRecord, camera_visible, flag(),
                   "Ray Visibility > Camera; 0: camera rays that miss see black (alpha stays 1, as in Cycles)"),
    };
};
static_assert(covers_record<WorldRecord>(RecordLayout<WorldRecord>::fields));

// The camera: one record (Blender's camera data and the render size).
enum class Projection : int32_t { Perspective = 0, Orthographic = 1 };
enum class SensorFit : int32_t { Auto = 0, Horizontal = 1, Vertical = 2 };
struct CameraRecord {
    float matrix_world[4][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}};  // row-major
    int32_t resolution[2] = {1, 1};
    int32_t projection = 0;  // Projection
    float lens = 50;
    float sensor_width = 36;
    float sensor_height = 24;
    int32_t sensor_fit = 0;  // SensorFit
    float ortho_scale = 6;
    float shift_x = 0;
    float shift_y = 0;
    float clip_start = 0.1f;
    float clip_end = 1000;
    float pixel_aspect[2] = {1, 1};
    int32_t crop[4] = {0, 0, -1, -1};  // x_min, y_min, x_max, y_max; -1: the frame's edge
    float aperture_radius = 0;
    float focus_distance = 10;
};
template <>
struct RecordLayout<CameraRecord> {
    static constexpr const char* name = "camera";
    static constexpr const char* table = "camera";
    static constexpr std::array<RecordField, 16> fields = {
        APPM_FIELD(CameraRecord, matrix_world, any(), "world matrix, row-major; the camera looks along local -Z, up +Y"),
        APPM_FIELD(CameraRecord, resolution, one_of(1, 1 << 20), "width and height in pixels (after the percentage)"),
        APPM_FIELD(CameraRecord, projection, one_of(0, 1), "PERSPECTIVE or ORTHOGRAPHIC"),
        APPM_FIELD(CameraRecord, lens, positive(), "focal length, mm"),
        APPM_FIELD(CameraRecord, sensor_width, positive(), "mm"),
        APPM_FIELD(CameraRecord, sensor_height, positive(), "mm"),
        APPM_FIELD(CameraRecord, sensor_fit, one_of(0, 2), "AUTO, HORIZONTAL or VERTICAL"),
        APPM_FIELD(CameraRecord, ortho_scale, positive(), "extent of the fitted dimension, world units"),
        APPM_FIELD(CameraRecord, shift_x, any(), "a fraction of the fitted dimension"),
        APPM_FIELD(CameraRecord, shift_y, any(), "a fraction of the fitted dimension"),
        APPM_FIELD(CameraRecord, clip_start, non_negative(), "planar depth, below clip_end"),
        APPM_FIELD(CameraRecord, clip_end, positive(), "planar depth"),
        APPM_FIELD(CameraRecord, pixel_aspect, positive(), "pixel_aspect_x, pixel_aspect_y"),
        APPM_FIELD(CameraRecord, crop, any(),
                   "the rendered region (x_min, y_min, x_max, y_max) in pixels, row 0 at the top, max exclusive; "
                   "-1: the frame's edge"),
        APPM_FIELD(CameraRecord, aperture_radius, non_negative(), "thin-lens depth of field when > 0, world units"),
        APPM_FIELD(CameraRecord, focus_distance, any(), "along the view axis, world units (positive with an aperture)"),
    };
};
static_assert(covers_record<CameraRecord>(RecordLayout<CameraRecord>::fields));

// Calls f(R{}) with a default record of every kind: the bindings export each layout.
template <typename F>
void for_each_record_kind(F&& f) {
    f(MaterialRecord{});
    f(LobeRecord{});
    f(LightRecord{});
    f(TextureRecord{});
    f(ImageRecord{});
    f(WorldRecord{});
    f(CameraRecord{});
    f(ObjectRecord{});
    f(NodeRecord{});
}

}  // namespace appm
