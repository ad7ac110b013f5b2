// Shader-node programs: a material socket's node tree compiled at export
// into a short list of operations (NodeRecord rows), evaluated at each
// shading point as Cycles' SVM evaluates it. A program is the value of a
// texture row (TextureRecord::first_node..last_node); each node reads the
// values of earlier nodes of its program or constants, and the last node's
// value is the program's. Values are RGB / XYZ triples; a float is stored in
// all three components, so that a float on a colour or vector socket needs no
// conversion (a colour or vector on a float socket does: CONVERT).
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "scene_records.h"
#include "texture.h"
#include "vec3.h"

namespace appm {

// The operations; the order is the records' `op` (NODE_OPS in Python).
enum class NodeOp : int {
    Coordinate = 0,    // mode: NodeCoordinate
    Image,             // reference: a texture row (an Image Texture node); input 0: the UV (x, y)
    Checker,           // inputs: vector, color1, color2, scale; mode 0: Color, 1: Fac
    Math,              // mode: Blender's operation (kMathModes); inputs a, b, c; parameter 0: clamp to [0, 1]
    VectorMath,        // mode: kVectorMathModes; inputs a, b, c, scale; parameter 0: 1 reads the Value output
    Mix,               // mode: kMixModes (blend); inputs factor, a, b; parameters: clamp factor, clamp result
    MixVector,         // per-component factor: inputs factor (xyz), a, b; parameter 0: clamp factor
    ColorRamp,         // reference: an image row (256 wide, 2 high: colour, alpha); input 0: factor;
                       // mode 0: Color, 1: Alpha; parameter 0: interpolate (not Constant)
    Invert,            // inputs: factor, color
    Gamma,             // inputs: color, gamma
    BrightContrast,    // inputs: color, bright, contrast
    HueSaturation,     // inputs: hue, saturation, value, factor, color
    Separate,          // mode: component 0-2; parameter 0: 0 RGB/XYZ, 1 HSV; input 0
    Combine,           // inputs: the three components; parameter 0: 0 RGB/XYZ, 1 HSV
    Clamp,             // mode 0: Min Max, 1: Range; inputs value, min, max
    MapRange,          // mode: kMapRangeModes; inputs value, from min, from max, to min, to max, steps;
                       // parameter 0: clamp
    Fresnel,           // inputs: IOR, normal (unlinked: the shading normal)
    LayerWeight,       // inputs: blend, normal; mode 0: Fresnel, 1: Facing
    Convert,           // mode 0: a colour's luminance, 1: a vector's average (Blender's implicit conversions)
    Mapping,           // mode: kMappingModes; inputs vector, location, rotation (XYZ Euler), scale
    NormalMap,         // mode: kNormalMapModes; inputs strength, color
    Noise,             // mode: kNoiseModes (the type), plus kNoiseColor for the Color output; inputs vector, scale,
                       // detail, roughness, lacunarity, distortion, w, offset, gain; parameters 2: normalize,
                       // 3: dimensions (1-4)
    Gradient,          // mode: kGradientTypes; input 0: vector
    WhiteNoise,        // mode 0: Value, 1: Color; inputs vector, w; parameter 0: dimensions (1-4)
    Voronoi,           // mode: kVoronoiOutputs, plus kVoronoiLegacyHash for Blender 4.5's hashes; inputs vector, scale,
                       // detail, roughness, lacunarity, smoothness, exponent, randomness; parameters feature
                       // (kVoronoiFeatures), metric (kVoronoiMetrics), dimensions (2, 3), normalize
    Wave,              // inputs vector, scale, distortion, detail, detail scale, detail roughness, phase offset;
                       // parameters type (kWaveTypes), direction (by type), profile (kWaveProfiles)
    Magic,             // mode 0: Color, 1: Fac; inputs vector, scale, distortion; parameter 0: depth (0-10)
    Bump,              // inputs strength, distance, height here, height a step along the first tangent, along the
                       // second (the Height's nodes compiled three times, their coordinates at kBumpSteps), normal
                       // (unlinked: the shading normal); parameter 0: invert
    Curves,            // reference: an image row (its table, 1 high); mode 0: RGB or Vector Curves, 1: Float Curve;
                       // inputs factor, value; parameters: the curves' x range (min, max), extrapolate, and the
                       // offset the table is stored less (its lowest value, or 0)
    VectorRotate,      // mode: kVectorRotateModes; inputs vector, center, axis, angle, rotation; parameter 0: invert
    Brick,             // mode 0: Color, 1: Fac; inputs vector, color 1, color 2, mortar, scale, mortar size, mortar
                       // smooth, bias, brick width, row height; parameters offset, its frequency, squash, its frequency
    Displacement,      // mode: kDisplacementSpaces; inputs height, midlevel, scale, normal (unlinked: the shading
                       // normal): the vector Cycles' Displacement node gives, normal (height - midlevel) scale
    VectorTransform,   // mode: kVectorTransformTypes; input 0; parameter 0: 0 world to object, 1 object to world,
                       // 2 unchanged (the same space)
    Wireframe,         // input 0: the size (world units); parameter 0: the bump step (kBumpSteps): 1 on the triangle's
                       // edges, within half the size, else 0
    Count
};

// A Coordinate node's parameter 0: where it reads the point. 0: the shading point; 1 and 2: a small step
// from it along the two tangents of the shading normal, for a Bump node's differences (Cycles evaluates a
// Bump's Height at the point and one step along each differential, SHADER_BUMP_DX and _DY).
constexpr int kBumpSteps = 3;

enum class NodeCoordinate : int {
    UV = 0,          // the render UV map, (u, v, 0)
    Generated,       // the object's texture space: (object - location) / (2 size) + 0.5
    Object,          // the object's own coordinates
    ObjectNormal,    // Texture Coordinate > Normal: the shading normal in object space
    Position,        // Geometry > Position: world space
    Normal,          // Geometry > Normal: the shading normal, world space
    Incoming,        // Geometry > Incoming: towards the viewer
    Reflection,      // Texture Coordinate > Reflection: the view mirrored about the shading normal, world space
    ObjectLocation,  // Object Info: the object's origin in the world, its colour, alpha, pass index, random
    ObjectColor,
    ObjectAlpha,
    ObjectIndex,
    ObjectRandom,
    ColorAttribute,       // Color Attribute: the mesh's color attribute (one per mesh), its colour and alpha
    ColorAttributeAlpha,
    ObjectAttribute,       // an Attribute node of the Object, Instancer or View Layer type: its colour, its alpha; parameter 1:
    ObjectAttributeAlpha,  // the slot (ObjectRecord::attributes)
    IsCameraRay,           // Light Path > Is Camera Ray: 1 on the camera's own ray, else 0
    Count
};

// Blender's identifiers of each op's modes, in the modes' order (Python maps names through these).
extern const std::vector<const char*> kMathModes, kVectorMathModes, kMixModes, kMapRangeModes, kCoordinateModes,
    kMappingModes, kNormalMapModes, kNoiseModes, kVectorRotateModes, kDisplacementSpaces, kVectorTransformTypes;
constexpr int kNoiseColor = 8;  // added to a Noise node's mode: its Color output (else Fac)
extern const std::vector<const char*> kVoronoiOutputs;  // "Distance", "Color", "Position", "Radius"
constexpr int kVoronoiLegacyHash = 4;  // added to a Voronoi node's mode: Blender 4.5 and earlier's cell hashes

// An object's placement as programs read it, derived once from its record: world and object frames
// for points, tangents and normals (Cycles' object transforms), and its texture space.
struct ObjectFrame {
    Vec3 column[3];    // the columns of the linear part A
    Vec3 adjugate[3];  // the rows of adj(A) = det(A) A^-1
    Vec3 translation;
    float det = 1;
    Vec3 texture_location, texture_size;
    Vec3 color{1, 1, 1};  // Object Info's
    float alpha = 1, random = 0, pass_index = 0;
    float attributes[kObjectAttributes][4] = {};  // ObjectRecord::attributes

    static ObjectFrame of(const ObjectRecord& record);
    // A^-1 (p - translation); the origin where A is singular.
    Vec3 point_to_object(Vec3 p) const;
    // A^-1 d up to its length (a mirror's sign kept).
    Vec3 direction_to_object(Vec3 d) const;
    // A^T n: a world normal in the object's frame, up to its length.
    Vec3 normal_to_object(Vec3 n) const;
    // The unit A^-T n: an object normal in the world, on the same side.
    Vec3 normal_to_world(Vec3 n) const;
};

// Where a program is evaluated: a shading point seen from `incoming`.
struct ShadingContext {
    float uv[2] = {0, 0};
    Vec3 position;             // world
    Vec3 normal;               // the shading normal, on the side the ray came from
    Vec3 incoming;             // unit, from the point towards the viewer (Cycles' wi)
    bool backfacing = false;   // the ray met the back of the geometric normal
    bool camera_ray = false;   // the ray is the camera's own (Light Path > Is Camera Ray)
    const ObjectFrame* object = nullptr;  // its object, or null: the world's frame
    // For tangent-space normal maps: the mesh's interpolated (unnormalized) normal on the winding's
    // side, the geometric normal where the face is flat; and the UV map's interpolated tangent with its
    // bitangent sign (has_tangent false: none, and the map leaves the normal as it is).
    Vec3 base_normal;
    Vec3 tangent;
    float tangent_sign = 1.0f;
    bool has_tangent = false;
    // For Bump nodes (a program that reads_bump): the steps, in the world, from the point along the shading
    // normal's two tangents, their length; and the UV's change along each (the triangle's UV gradient).
    Vec3 bump_step[2];
    float bump_step_length = 0.0f;
    float bump_uv_step[2][2] = {{0, 0}, {0, 0}};
    // For Color Attribute nodes (a program that reads_color_attribute): the mesh's attribute here (0 without).
    Vec3 attribute_color{0, 0, 0};
    float attribute_alpha = 0.0f;
    // For Wireframe nodes (a program that reads_triangle): the triangle's corners in the world (none: null).
    const Vec3* triangle[3] = {nullptr, nullptr, nullptr};
};

// One compiled node: its op and, per input, an earlier node's value or a constant.
struct ProgramNode {
    NodeOp op = NodeOp::Coordinate;
    int mode = 0;
    std::array<int, kNodeInputs> inputs{};  // index within the program, or -1: constants[k]
    std::array<Vec3, kNodeInputs> constants{};
    std::array<float, 4> parameters{};
    const Texture* texture = nullptr;  // Image
    const TextureImage* ramp = nullptr;  // ColorRamp: its table
};

class ShaderProgram {
public:
    ShaderProgram() = default;
    // Nodes [first, last] of `rows`; throws std::invalid_argument naming the bad row.
    ShaderProgram(const NodeRecord* rows, int first, int last, const std::vector<Texture>& textures,
                  const std::vector<TextureImage>& images);
    Vec3 evaluate(const ShadingContext& at) const;
    // Whether it reads the object's frame (object coordinates, generated, object normal).
    bool reads_object() const { return reads_object_; }
    // Whether it has a Normal Map node (reads the tangent frame).
    bool reads_tangent() const { return reads_tangent_; }
    // Whether it has a Bump node (reads the steps and the UV gradient).
    bool reads_bump() const { return reads_bump_; }
    // Whether it has a Color Attribute node (reads the mesh's color attribute).
    bool reads_color_attribute() const { return reads_color_attribute_; }
    // Whether it has a Wireframe node (reads the triangle's corners).
    bool reads_triangle() const { return reads_triangle_; }
    size_t size() const { return nodes_.size(); }

private:
    std::vector<ProgramNode> nodes_;
    bool reads_object_ = false;
    bool reads_tangent_ = false;
    bool reads_bump_ = false;
    bool reads_color_attribute_ = false;
    bool reads_triangle_ = false;
};

// The longest program (its values live on the stack while it runs).
constexpr int kMaxProgramNodes = 256;

// Validates the node rows against the texture rows that name them (each program's inputs
// read earlier nodes of the same program, references name existing rows).
void validate_programs(const NodeRecord* nodes, size_t node_count, const TextureRecord* textures,
                       size_t texture_count, const ImageRecord* images, size_t image_count);

// Cycles' RGB <-> HSV (hue in [0, 1)).
Vec3 rgb_to_hsv(Vec3 rgb);
Vec3 hsv_to_rgb(Vec3 hsv);

}  // namespace appm
