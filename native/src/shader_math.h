// Scalar and colour helpers of shader-node programs, as Cycles defines them (util/math_base.h,
// util/math_float3.h): the safe functions return 0 where the plain ones would be undefined.
// Shared by the program's ops (shader_program.cpp) and the procedural textures
// (procedural_textures.cpp).
#pragma once

#include <algorithm>
#include <cmath>

#include "vec3.h"

namespace appm {

inline float safe_divide(float a, float b) { return b != 0.0f ? a / b : 0.0f; }
inline float safe_pow(float a, float b) {
    if (a < 0.0f && b != static_cast<float>(static_cast<int>(b))) return 0.0f;
    if (b == 0.0f) return 1.0f;
    if (a == 0.0f) return 0.0f;
    return std::pow(a, b);
}
inline float safe_log(float a, float b) { return (a <= 0.0f || b <= 0.0f) ? 0.0f : safe_divide(std::log(a), std::log(b)); }
inline float safe_fmod(float a, float b) { return b != 0.0f ? std::fmod(a, b) : 0.0f; }
inline float fract(float x) { return x - std::floor(x); }
inline float wrap(float value, float max, float min) {
    const float range = max - min;
    return range != 0.0f ? value - range * std::floor((value - min) / range) : min;
}
inline float pingpong(float a, float b) { return b != 0.0f ? std::fabs(fract((a - b) / (b * 2.0f)) * b * 2.0f - b) : 0.0f; }
inline float smooth_min(float a, float b, float k) {
    if (k == 0.0f) return std::fmin(a, b);
    const float h = std::fmax(k - std::fabs(a - b), 0.0f) / k;
    return std::fmin(a, b) - h * h * h * k * (1.0f / 6.0f);
}
inline float sign(float a) { return a > 0.0f ? 1.0f : (a < 0.0f ? -1.0f : 0.0f); }
inline float saturate(float a) { return std::clamp(a, 0.0f, 1.0f); }
inline float smoothstep(float edge0, float edge1, float x) {
    if (x < edge0) return 0.0f;
    if (x >= edge1) return 1.0f;
    const float t = (x - edge0) / (edge1 - edge0);
    return (3.0f - 2.0f * t) * (t * t);
}
inline float smootherstep(float edge0, float edge1, float x) {
    x = std::clamp(safe_divide(x - edge0, edge1 - edge0), 0.0f, 1.0f);
    return x * x * x * (x * (x * 6.0f - 15.0f) + 10.0f);
}

template <typename F>
inline Vec3 per_component(Vec3 a, Vec3 b, F f) { return {f(a.x, b.x), f(a.y, b.y), f(a.z, b.z)}; }
template <typename F>
inline Vec3 per_component(Vec3 a, F f) { return {f(a.x), f(a.y), f(a.z)}; }
inline Vec3 broadcast(float v) { return {v, v, v}; }
inline Vec3 lerp(Vec3 a, Vec3 b, float t) { return a * (1.0f - t) + b * t; }
inline Vec3 safe_normalize(Vec3 a) {
    const float l = length(a);
    return l > 0.0f ? a / l : Vec3{0, 0, 0};
}

}  // namespace appm
