#include "shader_program.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "bsdf.h"
#include "procedural_textures.h"
#include "shader_math.h"

namespace appm {

static_assert(static_cast<int>(NodeOp::Count) == 34, "NodeRecord's op rule names the ops' range");

// Blender's identifiers (ShaderNodeMath.operation, ShaderNodeVectorMath.operation,
// ShaderNodeMix.blend_type, ShaderNodeMapRange.interpolation_type), in the modes' order.
const std::vector<const char*> kMathModes = {
    "ADD", "SUBTRACT", "MULTIPLY", "DIVIDE", "MULTIPLY_ADD", "POWER", "LOGARITHM", "SQRT", "INVERSE_SQRT",
    "ABSOLUTE", "EXPONENT", "MINIMUM", "MAXIMUM", "LESS_THAN", "GREATER_THAN", "SIGN", "COMPARE", "SMOOTH_MIN",
    "SMOOTH_MAX", "ROUND", "FLOOR", "CEIL", "TRUNC", "FRACT", "MODULO", "FLOORED_MODULO", "WRAP", "SNAP",
    "PINGPONG", "SINE", "COSINE", "TANGENT", "ARCSINE", "ARCCOSINE", "ARCTANGENT", "ARCTAN2", "SINH", "COSH",
    "TANH", "RADIANS", "DEGREES"};
const std::vector<const char*> kVectorMathModes = {
    "ADD", "SUBTRACT", "MULTIPLY", "DIVIDE", "MULTIPLY_ADD", "CROSS_PRODUCT", "PROJECT", "REFLECT", "REFRACT",
    "FACEFORWARD", "DOT_PRODUCT", "DISTANCE", "LENGTH", "SCALE", "NORMALIZE", "ABSOLUTE", "POWER", "SIGN",
    "MINIMUM", "MAXIMUM", "FLOOR", "CEIL", "FRACTION", "MODULO", "WRAP", "SNAP", "SINE", "COSINE", "TANGENT"};
const std::vector<const char*> kMixModes = {
    "MIX", "DARKEN", "MULTIPLY", "BURN", "LIGHTEN", "SCREEN", "DODGE", "ADD", "OVERLAY", "SOFT_LIGHT",
    "LINEAR_LIGHT", "DIFFERENCE", "EXCLUSION", "SUBTRACT", "DIVIDE", "HUE", "SATURATION", "COLOR", "VALUE"};
const std::vector<const char*> kMapRangeModes = {"LINEAR", "STEPPED", "SMOOTHSTEP", "SMOOTHERSTEP"};
const std::vector<const char*> kCoordinateModes = {"UV", "GENERATED", "OBJECT", "OBJECT_NORMAL",
                                                   "POSITION", "NORMAL", "INCOMING", "REFLECTION",
                                                   "OBJECT_LOCATION", "OBJECT_COLOR", "OBJECT_ALPHA", "OBJECT_INDEX",
                                                   "OBJECT_RANDOM", "COLOR_ATTRIBUTE", "COLOR_ATTRIBUTE_ALPHA",
                                                   "OBJECT_ATTRIBUTE", "OBJECT_ATTRIBUTE_ALPHA", "IS_CAMERA_RAY"};
const std::vector<const char*> kVectorRotateModes = {"AXIS_ANGLE", "X_AXIS", "Y_AXIS", "Z_AXIS", "EULER_XYZ"};
const std::vector<const char*> kMappingModes = {"POINT", "TEXTURE", "VECTOR", "NORMAL"};
const std::vector<const char*> kNormalMapModes = {"TANGENT", "OBJECT", "WORLD", "BLENDER_OBJECT", "BLENDER_WORLD"};
const std::vector<const char*> kNoiseModes = {"FBM", "MULTIFRACTAL", "HYBRID_MULTIFRACTAL", "RIDGED_MULTIFRACTAL",
                                              "HETERO_TERRAIN"};
const std::vector<const char*> kVoronoiOutputs = {"Distance", "Color", "Position", "Radius"};
const std::vector<const char*> kDisplacementSpaces = {"OBJECT", "WORLD"};
const std::vector<const char*> kVectorTransformTypes = {"POINT", "VECTOR", "NORMAL"};

namespace {

float math(int mode, float a, float b, float c) {
    switch (mode) {
        case 0: return a + b;
        case 1: return a - b;
        case 2: return a * b;
        case 3: return safe_divide(a, b);
        case 4: return a * b + c;
        case 5: return safe_pow(a, b);
        case 6: return safe_log(a, b);
        case 7: return std::sqrt(std::max(a, 0.0f));
        case 8: return a > 0.0f ? 1.0f / std::sqrt(a) : 0.0f;
        case 9: return std::fabs(a);
        case 10: return std::exp(a);
        case 11: return std::fmin(a, b);
        case 12: return std::fmax(a, b);
        case 13: return a < b ? 1.0f : 0.0f;
        case 14: return a > b ? 1.0f : 0.0f;
        case 15: return sign(a);
        case 16: return (a == b || std::fabs(a - b) <= std::fmax(c, FLT_EPSILON)) ? 1.0f : 0.0f;
        case 17: return smooth_min(a, b, c);
        case 18: return -smooth_min(-a, -b, c);
        case 19: return std::floor(a + 0.5f);
        case 20: return std::floor(a);
        case 21: return std::ceil(a);
        case 22: return a >= 0.0f ? std::floor(a) : std::ceil(a);
        case 23: return fract(a);
        case 24: return safe_fmod(a, b);
        case 25: return b != 0.0f ? a - std::floor(a / b) * b : 0.0f;
        case 26: return wrap(a, b, c);
        case 27: return std::floor(safe_divide(a, b)) * b;
        case 28: return pingpong(a, b);
        case 29: return std::sin(a);
        case 30: return std::cos(a);
        case 31: return std::tan(a);
        case 32: return std::asin(std::clamp(a, -1.0f, 1.0f));
        case 33: return std::acos(std::clamp(a, -1.0f, 1.0f));
        case 34: return std::atan(a);
        case 35: return (a == 0.0f && b == 0.0f) ? 0.0f : std::atan2(a, b);
        case 36: return std::sinh(a);
        case 37: return std::cosh(a);
        case 38: return std::tanh(a);
        case 39: return a * (kPi / 180.0f);
        case 40: return a * (180.0f / kPi);
        default: return 0.0f;
    }
}

// Vector Math: the Vector output, or (value_output) the Value output broadcast.
Vec3 vector_math(int mode, Vec3 a, Vec3 b, Vec3 c, float scale, bool value_output) {
    float value = 0.0f;
    Vec3 vector{0, 0, 0};
    switch (mode) {
        case 0: vector = a + b; break;
        case 1: vector = a - b; break;
        case 2: vector = a * b; break;
        case 3: vector = per_component(a, b, safe_divide); break;
        case 4: vector = a * b + c; break;
        case 5: vector = cross(a, b); break;
        case 6: {
            const float bb = dot(b, b);
            vector = bb > 0.0f ? b * (dot(a, b) / bb) : Vec3{0, 0, 0};
            break;
        }
        case 7: {
            const Vec3 n = safe_normalize(b);
            vector = a - n * (2.0f * dot(n, a));
            break;
        }
        case 8: {
            const Vec3 n = safe_normalize(b);
            const float d = dot(n, a), k = 1.0f - scale * scale * (1.0f - d * d);
            vector = k < 0.0f ? Vec3{0, 0, 0} : a * scale - n * (scale * d + std::sqrt(k));
            break;
        }
        case 9: vector = dot(c, b) < 0.0f ? a : -a; break;
        case 10: value = dot(a, b); break;
        case 11: value = length(a - b); break;
        case 12: value = length(a); break;
        case 13: vector = a * scale; break;
        case 14: vector = safe_normalize(a); break;
        case 15: vector = per_component(a, [](float x) { return std::fabs(x); }); break;
        case 16: vector = per_component(a, b, safe_pow); break;
        case 17: vector = per_component(a, sign); break;
        case 18: vector = per_component(a, b, [](float x, float y) { return std::fmin(x, y); }); break;
        case 19: vector = per_component(a, b, [](float x, float y) { return std::fmax(x, y); }); break;
        case 20: vector = per_component(a, [](float x) { return std::floor(x); }); break;
        case 21: vector = per_component(a, [](float x) { return std::ceil(x); }); break;
        case 22: vector = per_component(a, fract); break;
        case 23: vector = per_component(a, b, safe_fmod); break;
        case 24: vector = {wrap(a.x, b.x, c.x), wrap(a.y, b.y, c.y), wrap(a.z, b.z, c.z)}; break;
        case 25:
            vector = per_component(a, b, [](float x, float y) { return std::floor(safe_divide(x, y)) * y; });
            break;
        case 26: vector = per_component(a, [](float x) { return std::sin(x); }); break;
        case 27: vector = per_component(a, [](float x) { return std::cos(x); }); break;
        case 28: vector = per_component(a, [](float x) { return std::tan(x); }); break;
        default: break;
    }
    return value_output ? broadcast(value) : vector;
}

// Cycles' blend modes (svm color_util.h), t the factor.
Vec3 mix(int mode, float t, Vec3 a, Vec3 b) {
    const float tm = 1.0f - t;
    const Vec3 one{1, 1, 1};
    switch (mode) {
        case 0: return a * tm + b * t;
        case 1: return lerp(a, per_component(a, b, [](float x, float y) { return std::fmin(x, y); }), t);
        case 2: return a * (broadcast(tm) + b * t);
        case 3:
            return per_component(a, b, [&](float x, float y) {
                const float d = tm + t * y;
                return d <= 0.0f ? 0.0f : std::clamp(1.0f - (1.0f - x) / d, 0.0f, 1.0f);
            });
        case 4: return lerp(a, per_component(a, b, [](float x, float y) { return std::fmax(x, y); }), t);
        case 5: return one - (broadcast(tm) + (one - b) * t) * (one - a);
        case 6:
            return per_component(a, b, [&](float x, float y) {
                if (x == 0.0f) return x;
                const float d = 1.0f - t * y;
                return d <= 0.0f ? 1.0f : std::fmin(x / d, 1.0f);
            });
        case 7: return a + b * t;
        case 8:
            return per_component(a, b, [&](float x, float y) {
                return x < 0.5f ? x * (tm + 2.0f * t * y) : 1.0f - (tm + 2.0f * t * (1.0f - y)) * (1.0f - x);
            });
        case 9: {
            const Vec3 screen = one - (one - b) * (one - a);
            return a * tm + ((one - a) * b * a + a * screen) * t;
        }
        case 10: return a + (b * 2.0f - one) * t;
        case 11: return lerp(a, per_component(a, b, [](float x, float y) { return std::fabs(x - y); }), t);
        case 12:
            return per_component(lerp(a, a + b - a * b * 2.0f, t), [](float x) { return std::fmax(x, 0.0f); });
        case 13: return a - b * t;
        case 14:
            return per_component(a, b, [&](float x, float y) { return y != 0.0f ? tm * x + t * x / y : x; });
        case 15: {  // Hue
            const Vec3 hsv2 = rgb_to_hsv(b);
            if (hsv2.y == 0.0f) return a;
            Vec3 hsv = rgb_to_hsv(a);
            hsv.x = hsv2.x;
            return lerp(a, hsv_to_rgb(hsv), t);
        }
        case 16: {  // Saturation
            Vec3 hsv = rgb_to_hsv(a);
            if (hsv.y == 0.0f) return a;
            hsv.y = tm * hsv.y + t * rgb_to_hsv(b).y;
            return hsv_to_rgb(hsv);
        }
        case 17: {  // Color
            const Vec3 hsv2 = rgb_to_hsv(b);
            if (hsv2.y == 0.0f) return a;
            Vec3 hsv = rgb_to_hsv(a);
            hsv.x = hsv2.x;
            hsv.y = hsv2.y;
            return lerp(a, hsv_to_rgb(hsv), t);
        }
        case 18: {  // Value
            Vec3 hsv = rgb_to_hsv(a);
            hsv.z = tm * hsv.z + t * rgb_to_hsv(b).z;
            return hsv_to_rgb(hsv);
        }
        default: return a;
    }
}

// The ramp's table (row 0: colour, row 1: alpha) at f, as Cycles' rgb_ramp_lookup without extrapolation.
Vec3 ramp_lookup(const TextureImage& table, float f, bool interpolate, bool alpha, bool extrapolate = false) {
    const int size = table.width;
    const float* row = table.rgb.data() + (alpha ? 3 * size : 0);
    auto entry = [row](int i) { return Vec3{row[3 * i], row[3 * i + 1], row[3 * i + 2]}; };
    if (extrapolate && (f < 0.0f || f > 1.0f)) {  // along the end's slope (Cycles' rgb_ramp_lookup)
        const bool below = f < 0.0f;
        const Vec3 end = entry(below ? 0 : size - 1), step = end - entry(below ? 1 : size - 2);
        return end + step * ((below ? -f : f - 1.0f) * static_cast<float>(size - 1));
    }
    f = std::clamp(std::isnan(f) ? 0.0f : f, 0.0f, 1.0f) * static_cast<float>(size - 1);
    const int i = std::clamp(static_cast<int>(f), 0, size - 1);
    const float t = f - static_cast<float>(i);
    Vec3 result = entry(i);
    if (interpolate && t > 0.0f) {
        const Vec3 next{row[3 * i + 3], row[3 * i + 4], row[3 * i + 5]};
        result = result * (1.0f - t) + next * t;
    }
    return result;
}

// Cycles' svm_checker on p = vector * scale.
float checker(Vec3 p) {
    auto cell = [](float x) { return std::abs(static_cast<int>(std::floor((x + 0.000001f) * 0.999999f))); };
    const int xi = cell(p.x), yi = cell(p.y), zi = cell(p.z);
    return ((xi % 2 == yi % 2) == (zi % 2 != 0)) ? 1.0f : 0.0f;
}

// Blender's XYZ Euler rotation (Rz Ry Rx) applied to v; `transposed`: its inverse.
Vec3 rotate_euler(Vec3 v, Vec3 euler, bool transposed) {
    const float cx = std::cos(euler.x), sx = std::sin(euler.x), cy = std::cos(euler.y), sy = std::sin(euler.y),
                cz = std::cos(euler.z), sz = std::sin(euler.z);
    const Vec3 r0{cy * cz, sy * sx * cz - cx * sz, sy * cx * cz + sx * sz};
    const Vec3 r1{cy * sz, sy * sx * sz + cx * cz, sy * cx * sz - sx * cz};
    const Vec3 r2{-sy, cy * sx, cy * cx};
    if (!transposed) return {dot(r0, v), dot(r1, v), dot(r2, v)};
    return r0 * v.x + r1 * v.y + r2 * v.z;
}

// Cycles' svm_node_vector_rotate: about `center`, by an XYZ Euler rotation or an angle about an axis
// (a given one, unit length, or X, Y, Z); `invert` the other way.
Vec3 vector_rotate(int mode, Vec3 v, Vec3 center, Vec3 axis, float angle, Vec3 rotation, bool invert) {
    if (mode == 4) return rotate_euler(v - center, rotation, invert) + center;
    if (mode == 1) axis = {1, 0, 0};
    if (mode == 2) axis = {0, 1, 0};
    if (mode == 3) axis = {0, 0, 1};
    const float axis_length = length(axis);
    if (axis_length == 0.0f) return v;
    const Vec3 a = axis / axis_length, p = v - center;
    const float turn = invert ? -angle : angle, c = std::cos(turn), s = std::sin(turn);
    return p * c + cross(a, p) * s + a * (dot(a, p) * (1.0f - c)) + center;  // Rodrigues' rotation
}

Vec3 coordinate(NodeCoordinate which, const ShadingContext& at, int step, int slot) {
    // A Bump's step moves the point and its UV; normals and the view stay (as in Cycles' bump evaluation).
    Vec3 position = at.position;
    float uv[2] = {at.uv[0], at.uv[1]};
    if (step > 0) {
        position += at.bump_step[step - 1];
        uv[0] += at.bump_uv_step[step - 1][0];
        uv[1] += at.bump_uv_step[step - 1][1];
    }
    switch (which) {
        case NodeCoordinate::UV: return {uv[0], uv[1], 0.0f};
        case NodeCoordinate::Generated: {
            if (!at.object) return position;
            const Vec3 o = at.object->point_to_object(position);
            const Vec3 loc = at.object->texture_location, size = at.object->texture_size;
            return {safe_divide(o.x - loc.x, 2.0f * size.x) + 0.5f, safe_divide(o.y - loc.y, 2.0f * size.y) + 0.5f,
                    safe_divide(o.z - loc.z, 2.0f * size.z) + 0.5f};
        }
        case NodeCoordinate::Object: return at.object ? at.object->point_to_object(position) : position;
        case NodeCoordinate::ObjectNormal:  // Cycles' object_inverse_normal_transform, then unit length
            return at.object ? safe_normalize(at.object->normal_to_object(at.normal)) : at.normal;
        case NodeCoordinate::Position: return position;
        case NodeCoordinate::Normal: return at.normal;
        case NodeCoordinate::Incoming: return at.incoming;
        case NodeCoordinate::Reflection:  // Cycles' svm_texco_reflection: -reflect(wi, N)
            return at.normal * (2.0f * dot(at.normal, at.incoming)) - at.incoming;
        // Object Info (Cycles' svm_node_object_info); nothing for the world.
        case NodeCoordinate::ObjectLocation: return at.object ? at.object->translation : Vec3{0, 0, 0};
        case NodeCoordinate::ObjectColor: return at.object ? at.object->color : Vec3{0, 0, 0};
        case NodeCoordinate::ObjectAlpha: return broadcast(at.object ? at.object->alpha : 0.0f);
        case NodeCoordinate::ObjectIndex: return broadcast(at.object ? at.object->pass_index : 0.0f);
        case NodeCoordinate::ObjectRandom: return broadcast(at.object ? at.object->random : 0.0f);
        case NodeCoordinate::ColorAttribute: return at.attribute_color;
        case NodeCoordinate::ColorAttributeAlpha: return broadcast(at.attribute_alpha);
        case NodeCoordinate::IsCameraRay: return broadcast(at.camera_ray ? 1.0f : 0.0f);
        case NodeCoordinate::ObjectAttribute:
        case NodeCoordinate::ObjectAttributeAlpha: {  // nothing for the world
            if (!at.object) return {0, 0, 0};
            const float* rgba = at.object->attributes[slot];
            return which == NodeCoordinate::ObjectAttribute ? Vec3{rgba[0], rgba[1], rgba[2]} : broadcast(rgba[3]);
        }
        default: return {0, 0, 0};
    }
}

// Cycles' svm_node_set_bump with the point's steps as its differentials: the Normal input tilted against
// the Height's surface gradient times Distance, in the frame the steps make about that normal (with the
// shading normal as the Normal: normal - Distance * gradient), then blended with it by Strength.
Vec3 bump(float strength, float distance, float here, float along_first, float along_second, Vec3 normal,
          bool invert, const ShadingContext& at) {
    const float step = at.bump_step_length;
    if (step <= 0.0f) return normal;
    // Seen from the back, Cycles tilts the flipped normal the other way (its differentials keep the
    // front's orientation): the normal from the back is the front's, flipped (measured against it).
    const float scale = (invert != at.backfacing) ? -distance : distance;
    const Vec3 first = at.bump_step[0] / step, second = at.bump_step[1] / step;
    const Vec3 rx = cross(second, normal), ry = cross(normal, first);
    const float det = dot(first, rx);
    const Vec3 gradient = rx * ((along_first - here) / step) + ry * ((along_second - here) / step);
    const Vec3 tilted = safe_normalize(normal * std::fabs(det) - gradient * (det < 0.0f ? -scale : scale));
    if (length(tilted) == 0.0f || !std::isfinite(tilted.x + tilted.y + tilted.z)) return normal;
    const float s = std::fmax(strength, 0.0f);
    return safe_normalize(tilted * s + normal * (1.0f - s));
}

// Cycles' svm_node_displacement: the offset of a Displacement node, along `normal` by height times scale; in
// object space (mode 0) the normal is taken into the object's frame at unit length and the offset back out,
// so that it grows with the object's scale.
Vec3 displacement(int mode, float height, float scale, Vec3 normal, const ShadingContext& at) {
    if (mode == 1 || !at.object) return normal * (height * scale);
    const Vec3 n = safe_normalize(at.object->normal_to_object(normal)) * (height * scale);
    const ObjectFrame& o = *at.object;
    return o.column[0] * n.x + o.column[1] * n.y + o.column[2] * n.z;
}

// Cycles' svm_node_wireframe in world units: 1 where the point (a Bump's step from it) lies within half the
// size of one of its triangle's edges (the distance to the edge's line, as Cycles measures it), else 0.
float wireframe(float size, int step, const ShadingContext& at) {
    if (!at.triangle[0]) return 0.0f;
    const Vec3 p = step > 0 ? at.position + at.bump_step[step - 1] : at.position;
    const float half = 0.5f * size;
    for (int i = 0; i < 3; ++i) {
        const Vec3 corner = *at.triangle[i], previous = *at.triangle[i ? i - 1 : 2];
        const Vec3 edge = corner - previous, across = cross(edge, p - corner);
        if (dot(across, across) < dot(edge, edge) * half * half) return 1.0f;
    }
    return 0.0f;
}

// Cycles' svm_node_vector_transform between the world and the object (direction 0: world to object, 1:
// object to world, 2: the same space) of a point, vector or normal (type 0, 1, 2); unchanged for the world,
// which has no object.
Vec3 vector_transform(int type, int direction, Vec3 v, const ShadingContext& at) {
    if (direction == 2 || !at.object) return v;
    const ObjectFrame& o = *at.object;
    if (direction == 1) {
        if (type == 2) return o.normal_to_world(v);
        const Vec3 d = o.column[0] * v.x + o.column[1] * v.y + o.column[2] * v.z;
        return type == 0 ? d + o.translation : d;
    }
    if (type == 0) return o.point_to_object(v);
    if (type == 2) return safe_normalize(o.normal_to_object(v));
    if (o.det == 0.0f) return {0, 0, 0};
    return Vec3{dot(o.adjugate[0], v), dot(o.adjugate[1], v), dot(o.adjugate[2], v)} / o.det;  // A^-1 v
}

// Cycles' svm_node_normal_map: the normal a Normal Map node gives, in world space, facing the viewer.
Vec3 normal_map(int mode, float strength, Vec3 color, const ShadingContext& at) {
    Vec3 c = (color - Vec3{0.5f, 0.5f, 0.5f}) * 2.0f;
    Vec3 n;
    bool linear_strength = true;
    if (mode == 0) {  // tangent space
        if (!at.has_tangent) return at.normal;
        // Strength within tangent space, as Cycles applies it there.
        c.x *= strength;
        c.y *= strength;
        c.z = 1.0f + (c.z - 1.0f) * saturate(strength);
        linear_strength = false;
        // In the object's frame, as Cycles reads its attributes, so that a non-uniform scale flattens
        // the map as it does there: the tangent back by the inverse of the object's linear part, the
        // normal by its transpose, each at the length it has interpolated; the result to the world as
        // a normal. (The world-space sign was flipped for a mirror: back to the object's.)
        Vec3 tangent = at.tangent, normal = at.base_normal;
        float sign = at.tangent_sign;
        if (at.object) {
            tangent = safe_normalize(at.object->direction_to_object(tangent)) * length(at.tangent);
            normal = safe_normalize(at.object->normal_to_object(normal)) * length(at.base_normal);
            if (at.object->det < 0.0f) sign = -sign;
        }
        const Vec3 bitangent = cross(normal, tangent) * sign;
        n = safe_normalize(tangent * c.x + bitangent * c.y + normal * c.z);
        if (at.object) n = at.object->normal_to_world(n);
        if (at.backfacing) n = -n;
    } else {
        if (mode >= 3) {  // Blender's object and world conventions
            c.y = -c.y;
            c.z = -c.z;
        }
        n = (mode == 1 || mode == 3) && at.object ? at.object->normal_to_world(c) : safe_normalize(c);
        if (at.backfacing) n = -n;
    }
    if (linear_strength && strength != 1.0f) n = safe_normalize(at.normal + (n - at.normal) * std::fmax(strength, 0.0f));
    if (length(n) == 0.0f || !std::isfinite(n.x + n.y + n.z)) n = at.normal;
    return n;
}

std::string row_name(int row) { return "index " + std::to_string(row); }

}  // namespace

ObjectFrame ObjectFrame::of(const ObjectRecord& record) {
    ObjectFrame f;
    const float(&m)[3][4] = record.matrix;
    for (int k = 0; k < 3; ++k) f.column[k] = {m[0][k], m[1][k], m[2][k]};
    f.adjugate[0] = cross(f.column[1], f.column[2]);
    f.adjugate[1] = cross(f.column[2], f.column[0]);
    f.adjugate[2] = cross(f.column[0], f.column[1]);
    f.det = dot(f.column[0], f.adjugate[0]);
    f.translation = {m[0][3], m[1][3], m[2][3]};
    f.texture_location = {record.texture_space[0][0], record.texture_space[0][1], record.texture_space[0][2]};
    f.texture_size = {record.texture_space[1][0], record.texture_space[1][1], record.texture_space[1][2]};
    f.color = {record.color[0], record.color[1], record.color[2]};
    f.alpha = record.color[3];
    f.random = record.random;
    std::copy(&record.attributes[0][0], &record.attributes[0][0] + 4 * kObjectAttributes, &f.attributes[0][0]);
    f.pass_index = static_cast<float>(record.pass_index);
    return f;
}

Vec3 ObjectFrame::point_to_object(Vec3 p) const {
    if (det == 0.0f) return {0, 0, 0};
    const Vec3 d = p - translation;
    return Vec3{dot(adjugate[0], d), dot(adjugate[1], d), dot(adjugate[2], d)} / det;
}

Vec3 ObjectFrame::direction_to_object(Vec3 d) const {
    return Vec3{dot(adjugate[0], d), dot(adjugate[1], d), dot(adjugate[2], d)} * (det < 0.0f ? -1.0f : 1.0f);
}

Vec3 ObjectFrame::normal_to_object(Vec3 n) const { return {dot(column[0], n), dot(column[1], n), dot(column[2], n)}; }

Vec3 ObjectFrame::normal_to_world(Vec3 n) const {
    // A^-T n = adj(A)^T n / det; the sign of det keeps a mirrored object's normals outside.
    return safe_normalize((adjugate[0] * n.x + adjugate[1] * n.y + adjugate[2] * n.z) * (det < 0.0f ? -1.0f : 1.0f));
}

Vec3 rgb_to_hsv(Vec3 rgb) {
    const float cmax = std::fmax(rgb.x, std::fmax(rgb.y, rgb.z));
    const float cmin = std::fmin(rgb.x, std::fmin(rgb.y, rgb.z));
    const float delta = cmax - cmin;
    const float s = cmax != 0.0f ? delta / cmax : 0.0f;
    float h = 0.0f;
    if (s != 0.0f) {
        const Vec3 c = (Vec3{cmax, cmax, cmax} - rgb) / delta;
        if (rgb.x == cmax) h = c.z - c.y;
        else if (rgb.y == cmax) h = 2.0f + c.x - c.z;
        else h = 4.0f + c.y - c.x;
        h /= 6.0f;
        if (h < 0.0f) h += 1.0f;
    }
    return {h, s, cmax};
}

Vec3 hsv_to_rgb(Vec3 hsv) {
    float h = hsv.x;
    const float s = hsv.y, v = hsv.z;
    if (s == 0.0f) return {v, v, v};
    if (h == 1.0f) h = 0.0f;
    h *= 6.0f;
    const float i = std::floor(h), f = h - i;
    const float p = v * (1.0f - s), q = v * (1.0f - s * f), t = v * (1.0f - s * (1.0f - f));
    if (i == 0.0f) return {v, t, p};
    if (i == 1.0f) return {q, v, p};
    if (i == 2.0f) return {p, v, t};
    if (i == 3.0f) return {p, q, v};
    if (i == 4.0f) return {t, p, v};
    return {v, p, q};
}

void validate_programs(const NodeRecord* nodes, size_t node_count, const TextureRecord* textures,
                       size_t texture_count, const ImageRecord* images, size_t image_count) {
    std::vector<int> program_of(node_count, -1);
    for (size_t t = 0; t < texture_count; ++t) {
        const TextureRecord& row = textures[t];
        const bool program = row.first_node >= 0 || row.last_node >= 0;
        if (row.image < 0 && !program)
            throw std::invalid_argument("textures.image: " + row_name(static_cast<int>(t)) +
                                        " is -1, so first_node and last_node must name its program");
        if (!program) continue;
        if (row.image >= 0 || row.first_node < 0 || row.last_node < row.first_node ||
            row.last_node - row.first_node >= kMaxProgramNodes)
            throw std::invalid_argument("textures.first_node: " + row_name(static_cast<int>(t)) +
                                        " must have image -1 and 0 <= first_node <= last_node < first_node + " +
                                        std::to_string(kMaxProgramNodes));
        for (int n = row.first_node; n <= row.last_node; ++n) {
            if (program_of[n] >= 0 && program_of[n] != row.first_node)
                throw std::invalid_argument("textures.first_node: " + row_name(static_cast<int>(t)) +
                                            "'s program overlaps another's at node " + std::to_string(n));
            program_of[n] = row.first_node;
        }
    }
    for (size_t n = 0; n < node_count; ++n) {
        const NodeRecord& node = nodes[n];
        const std::string where = row_name(static_cast<int>(n));
        for (int k = 0; k < kNodeInputs; ++k) {
            const int input = node.inputs[k];
            if (input == -1) continue;
            if (input < 0 || static_cast<size_t>(input) >= n || program_of[input] != program_of[n] ||
                program_of[n] < 0)
                throw std::invalid_argument("nodes.inputs: " + where + " reads node " + std::to_string(input) +
                                            ", which is not an earlier node of its program");
        }
        const auto op = static_cast<NodeOp>(node.op);
        if (op == NodeOp::Image && (node.reference < 0 || static_cast<size_t>(node.reference) >= texture_count ||
                                    textures[node.reference].image < 0))
            throw std::invalid_argument("nodes.reference: " + where + " is an Image node, so it must name an image "
                                        "texture row (there are " + std::to_string(texture_count) + ")");
        if (op == NodeOp::Curves &&
            (node.reference < 0 || static_cast<size_t>(node.reference) >= image_count ||
             images[node.reference].height != 1 || images[node.reference].width < 2))
            throw std::invalid_argument("nodes.reference: " + where + " is a Curves node, so it must name an "
                                        "image row of its table (at least 2 wide, 1 high)");
        if (op == NodeOp::ColorRamp &&
            (node.reference < 0 || static_cast<size_t>(node.reference) >= image_count ||
             images[node.reference].height != 2 || images[node.reference].width < 2))
            throw std::invalid_argument("nodes.reference: " + where + " is a ColorRamp node, so it must name an "
                                        "image row of its table (at least 2 wide, 2 high)");
        const size_t modes[] = {kCoordinateModes.size(), 1, 2, kMathModes.size(), kVectorMathModes.size(),
                                kMixModes.size(), 1, 2, 1, 1, 1, 1, 3, 1, 2, kMapRangeModes.size(), 1, 2, 2,
                                kMappingModes.size(), kNormalMapModes.size(), kNoiseColor + kNoiseModes.size(),
                                kGradientTypes.size(), 2, kVoronoiLegacyHash + kVoronoiOutputs.size(), 1, 2, 1, 2,
                                kVectorRotateModes.size(), 2, kDisplacementSpaces.size(),
                                kVectorTransformTypes.size(), 1};
        static_assert(std::size(modes) == static_cast<size_t>(NodeOp::Count));
        if (static_cast<size_t>(node.mode) >= modes[node.op])
            throw std::invalid_argument("nodes.mode: " + where + " is " + std::to_string(node.mode) +
                                        ", expected 0 to " + std::to_string(modes[node.op] - 1));
        // The settings the procedural textures take as parameters: (parameter, count of its choices, first).
        auto choice = [&](int k, size_t count, int first, const char* what) {
            const float p = node.parameters[k];
            if (!(p >= first && p < first + static_cast<float>(count) && p == std::floor(p)))
                throw std::invalid_argument("nodes.parameters: " + where + "'s " + what + " is " + std::to_string(p) +
                                            ", expected a whole number from " + std::to_string(first) + " to " +
                                            std::to_string(first + static_cast<int>(count) - 1));
        };
        if (op == NodeOp::WhiteNoise) choice(0, 4, 1, "dimensions");
        if (op == NodeOp::Noise) choice(3, 4, 1, "dimensions");
        if (op == NodeOp::Voronoi) {
            choice(0, kVoronoiFeatures.size(), 0, "feature");
            choice(1, kVoronoiMetrics.size(), 0, "metric");
            choice(2, 2, 2, "dimensions");
        }
        if (op == NodeOp::Wave) {
            choice(0, kWaveTypes.size(), 0, "type");
            choice(1, kWaveBandsDirections.size(), 0, "direction");
            choice(2, kWaveProfiles.size(), 0, "profile");
        }
        if (op == NodeOp::Magic) choice(0, 11, 0, "depth");
        if (op == NodeOp::Coordinate) choice(0, kBumpSteps, 0, "bump step");
        if (op == NodeOp::Coordinate) choice(1, kObjectAttributes, 0, "attribute slot");
        if (op == NodeOp::VectorTransform) choice(0, 3, 0, "direction");
        if (op == NodeOp::Wireframe) choice(0, kBumpSteps, 0, "bump step");
        if (op == NodeOp::Brick) {
            choice(1, 100, 0, "offset frequency");  // Blender's ranges: 1-99
            choice(3, 100, 0, "squash frequency");
        }
    }
}

ShaderProgram::ShaderProgram(const NodeRecord* rows, int first, int last, const std::vector<Texture>& textures,
                             const std::vector<TextureImage>& images) {
    for (int n = first; n <= last; ++n) {
        const NodeRecord& row = rows[n];
        ProgramNode node;
        node.op = static_cast<NodeOp>(row.op);
        node.mode = row.mode;
        for (int k = 0; k < kNodeInputs; ++k) {
            node.inputs[k] = row.inputs[k] < 0 ? -1 : row.inputs[k] - first;
            node.constants[k] = {row.constants[k][0], row.constants[k][1], row.constants[k][2]};
        }
        node.parameters = {row.parameters[0], row.parameters[1], row.parameters[2], row.parameters[3]};
        if (node.op == NodeOp::Image) node.texture = &textures[row.reference];
        if (node.op == NodeOp::ColorRamp || node.op == NodeOp::Curves) node.ramp = &images[row.reference];
        if (node.op == NodeOp::NormalMap) {
            reads_tangent_ = true;
            reads_object_ = true;  // object-space maps and normals
        }
        if (node.op == NodeOp::Bump) reads_bump_ = true;
        if (node.op == NodeOp::Displacement && row.mode == 0) reads_object_ = true;
        if (node.op == NodeOp::VectorTransform && row.parameters[0] != 2.0f) reads_object_ = true;
        if (node.op == NodeOp::Wireframe) reads_triangle_ = true;
        if (node.op == NodeOp::Coordinate) {
            const auto which = static_cast<NodeCoordinate>(row.mode);
            reads_object_ = reads_object_ || which == NodeCoordinate::Generated || which == NodeCoordinate::Object ||
                            which == NodeCoordinate::ObjectNormal ||
                            (which >= NodeCoordinate::ObjectLocation && which <= NodeCoordinate::ObjectRandom) ||
                            which == NodeCoordinate::ObjectAttribute || which == NodeCoordinate::ObjectAttributeAlpha;
            reads_color_attribute_ = reads_color_attribute_ || which == NodeCoordinate::ColorAttribute ||
                                     which == NodeCoordinate::ColorAttributeAlpha;
        }
        nodes_.push_back(node);
    }
}

Vec3 ShaderProgram::evaluate(const ShadingContext& at) const {
    // Left uninitialised (a Vec3 array would be zeroed on every call): each node writes its own slot
    // before a later node reads it.
    float values[kMaxProgramNodes][3];
    auto value = [&values](int i) { return Vec3{values[i][0], values[i][1], values[i][2]}; };
    const size_t count = nodes_.size();
    for (size_t n = 0; n < count; ++n) {
        const ProgramNode& node = nodes_[n];
        auto in = [&](int k) { return node.inputs[k] < 0 ? node.constants[k] : value(node.inputs[k]); };
        auto scalar = [&](int k) { return in(k).x; };
        Vec3 out{0, 0, 0};
        switch (node.op) {
            case NodeOp::Coordinate:
                out = coordinate(static_cast<NodeCoordinate>(node.mode), at, static_cast<int>(node.parameters[0]),
                                 static_cast<int>(node.parameters[1]));
                break;
            case NodeOp::Image: {
                const Vec3 uv = in(0);
                out = node.texture->sample(uv.x, uv.y);
                break;
            }
            case NodeOp::Checker: {
                const float f = checker(in(0) * scalar(3));
                out = node.mode == 1 ? broadcast(f) : (f == 1.0f ? in(1) : in(2));
                break;
            }
            case NodeOp::Math: {
                float r = math(node.mode, scalar(0), scalar(1), scalar(2));
                if (node.parameters[0] != 0.0f) r = saturate(r);
                out = broadcast(r);
                break;
            }
            case NodeOp::VectorMath:
                out = vector_math(node.mode, in(0), in(1), in(2), scalar(3), node.parameters[0] != 0.0f);
                break;
            case NodeOp::Mix: {
                float t = scalar(0);
                if (node.parameters[0] != 0.0f) t = saturate(t);
                out = mix(node.mode, t, in(1), in(2));
                if (node.parameters[1] != 0.0f) out = per_component(out, saturate);
                break;
            }
            case NodeOp::MixVector: {
                Vec3 t = in(0);
                if (node.parameters[0] != 0.0f) t = per_component(t, saturate);
                const Vec3 a = in(1), b = in(2);
                out = {a.x * (1.0f - t.x) + b.x * t.x, a.y * (1.0f - t.y) + b.y * t.y, a.z * (1.0f - t.z) + b.z * t.z};
                break;
            }
            case NodeOp::ColorRamp:
                out = ramp_lookup(*node.ramp, scalar(0), node.parameters[0] != 0.0f, node.mode == 1);
                break;
            case NodeOp::Invert: {
                const float f = scalar(0);
                out = per_component(in(1), [f](float c) { return f * (1.0f - c) + (1.0f - f) * c; });
                break;
            }
            case NodeOp::Gamma: {
                const float g = scalar(1);
                out = g == 0.0f ? Vec3{1, 1, 1} : per_component(in(0), [g](float c) { return c > 0.0f ? std::pow(c, g) : c; });
                break;
            }
            case NodeOp::BrightContrast: {
                const float a = 1.0f + scalar(2), b = scalar(1) - scalar(2) * 0.5f;
                out = per_component(in(0), [a, b](float c) { return std::fmax(a * c + b, 0.0f); });
                break;
            }
            case NodeOp::HueSaturation: {
                const Vec3 color = in(4);
                const float f = scalar(3);
                Vec3 hsv = rgb_to_hsv(color);
                hsv.x = fract(hsv.x + scalar(0) + 0.5f);
                hsv.y = saturate(hsv.y * scalar(1));
                hsv.z *= scalar(2);
                out = per_component(hsv_to_rgb(hsv) * f + color * (1.0f - f), [](float c) { return std::fmax(c, 0.0f); });
                break;
            }
            case NodeOp::Separate: {
                const Vec3 v = node.parameters[0] != 0.0f ? rgb_to_hsv(in(0)) : in(0);
                out = broadcast(node.mode == 0 ? v.x : (node.mode == 1 ? v.y : v.z));
                break;
            }
            case NodeOp::Combine: {
                const Vec3 v{scalar(0), scalar(1), scalar(2)};
                out = node.parameters[0] != 0.0f ? hsv_to_rgb(v) : v;
                break;
            }
            case NodeOp::Clamp: {
                float lo = scalar(1), hi = scalar(2);
                if (node.mode == 1 && lo > hi) std::swap(lo, hi);
                out = broadcast(std::fmin(std::fmax(scalar(0), lo), hi));
                break;
            }
            case NodeOp::MapRange: {
                const float value = scalar(0), from_min = scalar(1), from_max = scalar(2), to_min = scalar(3),
                            to_max = scalar(4), steps = scalar(5);
                float r = 0.0f;
                if (from_max != from_min) {
                    float factor = (value - from_min) / (from_max - from_min);
                    if (node.mode == 1) factor = steps > 0.0f ? std::floor(factor * (steps + 1.0f)) / steps : 0.0f;
                    if (node.mode == 2)
                        factor = from_min > from_max ? 1.0f - smoothstep(from_max, from_min, value)
                                                     : smoothstep(from_min, from_max, value);
                    if (node.mode == 3)
                        factor = from_min > from_max ? 1.0f - smootherstep(from_max, from_min, value)
                                                     : smootherstep(from_min, from_max, value);
                    r = to_min + factor * (to_max - to_min);
                }
                // Clamp (Cycles adds a Clamp node after any Map Range with it on): to the target range.
                if (node.parameters[0] != 0.0f) r = std::clamp(r, std::fmin(to_min, to_max), std::fmax(to_min, to_max));
                out = broadcast(r);
                break;
            }
            case NodeOp::Fresnel: {
                const Vec3 n = node.inputs[1] < 0 ? at.normal : value(node.inputs[1]);
                float eta = std::fmax(scalar(0), 1e-5f);
                eta = at.backfacing ? 1.0f / eta : eta;
                out = broadcast(fresnel_dielectric(std::fabs(dot(at.incoming, n)), eta));
                break;
            }
            case NodeOp::LayerWeight: {
                const Vec3 n = node.inputs[1] < 0 ? at.normal : value(node.inputs[1]);
                float blend = scalar(0), f;
                if (node.mode == 0) {
                    float eta = std::fmax(1.0f - blend, 1e-5f);
                    eta = at.backfacing ? eta : 1.0f / eta;
                    f = fresnel_dielectric(std::fabs(dot(at.incoming, n)), eta);
                } else {
                    f = std::fabs(dot(at.incoming, n));
                    if (blend != 0.5f) {
                        blend = std::clamp(blend, 0.0f, 1.0f - 1e-5f);
                        blend = blend < 0.5f ? 2.0f * blend : 0.5f / (1.0f - blend);
                        f = std::pow(f, blend);
                    }
                    f = 1.0f - f;
                }
                out = broadcast(f);
                break;
            }
            case NodeOp::Mapping: {
                // Cycles' svm_mapping: Point R (v S) + L, Texture R^T (v - L) / S, Vector R (v S),
                // Normal the unit R (v / S).
                const Vec3 v = in(0), location = in(1), rotation = in(2), scale = in(3);
                if (node.mode == 0) out = rotate_euler(v * scale, rotation, false) + location;
                if (node.mode == 1) out = per_component(rotate_euler(v - location, rotation, true), scale, safe_divide);
                if (node.mode == 2) out = rotate_euler(v * scale, rotation, false);
                if (node.mode == 3) out = safe_normalize(rotate_euler(per_component(v, scale, safe_divide), rotation, false));
                break;
            }
            case NodeOp::NormalMap:
                out = normal_map(node.mode, scalar(0), in(1), at);
                break;
            case NodeOp::Noise: {
                const NoiseSettings settings{node.mode % kNoiseColor, static_cast<int>(node.parameters[3]),
                                             node.parameters[2] != 0.0f};
                out = noise_texture(in(0), scalar(6), scalar(1), scalar(2), scalar(3), scalar(4), scalar(5), scalar(7),
                                    scalar(8), settings, node.mode >= kNoiseColor);
                break;
            }
            case NodeOp::Gradient: out = broadcast(gradient_texture(in(0), node.mode)); break;
            case NodeOp::WhiteNoise:
                out = white_noise_texture(in(0), scalar(1), static_cast<int>(node.parameters[0]), node.mode == 1);
                break;
            case NodeOp::Voronoi: {
                const VoronoiInputs inputs{scalar(1), scalar(2), scalar(3), scalar(4), scalar(5), scalar(6), scalar(7)};
                const VoronoiSettings settings{static_cast<int>(node.parameters[0]), static_cast<int>(node.parameters[1]),
                                               static_cast<int>(node.parameters[2]), node.parameters[3] != 0.0f,
                                               node.mode >= kVoronoiLegacyHash};
                const VoronoiOutputs v = voronoi_texture(in(0), inputs, settings);
                switch (node.mode % kVoronoiLegacyHash) {
                    case 0: out = broadcast(v.distance); break;
                    case 1: out = v.color; break;
                    case 2: out = v.position; break;
                    default: out = broadcast(v.radius);
                }
                break;
            }
            case NodeOp::Wave: {
                const WaveSettings settings{static_cast<int>(node.parameters[0]), static_cast<int>(node.parameters[1]),
                                            static_cast<int>(node.parameters[2])};
                out = broadcast(wave_texture(in(0), scalar(1), scalar(2), scalar(3), scalar(4), scalar(5), scalar(6),
                                             settings));
                break;
            }
            case NodeOp::Curves: {
                // Cycles' svm_node_curves (RGB and Vector Curves: each channel its own) and svm_node_curve
                // (Float Curve): the value placed in the curves' x range, looked up, mixed in by the factor.
                const float fac = scalar(0), low = node.parameters[0], range = node.parameters[1] - low;
                const bool extrapolate = node.parameters[2] != 0.0f;
                const Vec3 v = in(1);
                // The table is stored less its lowest entry (images are non-negative), parameter 3.
                auto curve = [&](float x) {
                    return ramp_lookup(*node.ramp, (x - low) / range, true, false, extrapolate) +
                           broadcast(node.parameters[3]);
                };
                const Vec3 mapped = node.mode == 1 ? broadcast(curve(v.x).x) : Vec3{curve(v.x).x, curve(v.y).y, curve(v.z).z};
                out = v * (1.0f - fac) + mapped * fac;
                break;
            }
            case NodeOp::Brick: {
                const BrickSettings settings{node.parameters[0], static_cast<int>(node.parameters[1]),
                                             node.parameters[2], static_cast<int>(node.parameters[3])};
                const BrickValue b = brick_texture(in(0) * scalar(4), scalar(5), scalar(6), scalar(7), scalar(8),
                                                   scalar(9), settings);
                // Cycles' svm_node_tex_brick: the two colours by the tint, then the mortar over them.
                const Vec3 brick = b.mortar != 1.0f ? in(1) * (1.0f - b.tint) + in(2) * b.tint : in(1);
                out = node.mode == 1 ? broadcast(b.mortar) : brick * (1.0f - b.mortar) + in(3) * b.mortar;
                break;
            }
            case NodeOp::VectorRotate:
                out = vector_rotate(node.mode, in(0), in(1), in(2), scalar(3), in(4), node.parameters[0] != 0.0f);
                break;
            case NodeOp::Bump: {
                const Vec3 normal = node.inputs[5] < 0 ? at.normal : safe_normalize(value(node.inputs[5]));
                out = bump(scalar(0), scalar(1), scalar(2), scalar(3), scalar(4), normal, node.parameters[0] != 0.0f, at);
                break;
            }
            case NodeOp::Displacement:
                out = displacement(node.mode, scalar(0) - scalar(1), scalar(2),
                                   node.inputs[3] < 0 ? at.normal : in(3), at);
                break;
            case NodeOp::Wireframe:
                out = broadcast(wireframe(scalar(0), static_cast<int>(node.parameters[0]), at));
                break;
            case NodeOp::VectorTransform:
                out = vector_transform(node.mode, static_cast<int>(node.parameters[0]), in(0), at);
                break;
            case NodeOp::Magic: {
                const Vec3 color = magic_texture(in(0), scalar(1), static_cast<int>(node.parameters[0]), scalar(2));
                out = node.mode == 1 ? broadcast(average(color)) : color;
                break;
            }
            case NodeOp::Convert: out = broadcast(node.mode == 0 ? luminance(in(0)) : average(in(0))); break;
            case NodeOp::Count: break;
        }
        values[n][0] = out.x;
        values[n][1] = out.y;
        values[n][2] = out.z;
    }
    return count ? value(static_cast<int>(count) - 1) : Vec3{0, 0, 0};
}

}  // namespace appm
