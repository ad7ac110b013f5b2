// Small vector math shared by every part of the engine.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>

namespace appm {

constexpr float kPi = 3.14159265358979323846f;
constexpr double kPiD = 3.14159265358979323846;

struct Vec3 {
    float x = 0, y = 0, z = 0;
    Vec3() = default;
    constexpr Vec3(float x_, float y_, float z_) : x(x_), y(y_), z(z_) {}
    float operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
};
static_assert(sizeof(Vec3) == 3 * sizeof(float), "Vec3 arrays are passed to Embree as packed floats");

inline Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Vec3 operator-(Vec3 a) { return {-a.x, -a.y, -a.z}; }
inline Vec3 operator*(Vec3 a, float s) { return {a.x * s, a.y * s, a.z * s}; }
inline Vec3 operator*(float s, Vec3 a) { return a * s; }
inline Vec3 operator/(Vec3 a, float s) { return a * (1.0f / s); }
// Component-wise product: colours times colours.
inline Vec3 operator*(Vec3 a, Vec3 b) { return {a.x * b.x, a.y * b.y, a.z * b.z}; }
inline Vec3& operator+=(Vec3& a, Vec3 b) { a = a + b; return a; }
inline Vec3& operator*=(Vec3& a, Vec3 b) { a = a * b; return a; }
inline Vec3& operator*=(Vec3& a, float s) { a = a * s; return a; }

inline float dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3 cross(Vec3 a, Vec3 b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline float length(Vec3 a) { return std::sqrt(dot(a, a)); }
inline Vec3 normalize(Vec3 a) {
    float l = length(a);
    return l > 0 ? a / l : Vec3{0, 0, 0};
}
// std::max, not std::fmax: fmax is a library call unless -ffast-math.
inline float max_component(Vec3 a) { return std::max(a.x, std::max(a.y, a.z)); }
inline float average(Vec3 a) { return (a.x + a.y + a.z) * (1.0f / 3.0f); }
inline float max_abs_component(Vec3 a) {
    return std::max(std::fabs(a.x), std::max(std::fabs(a.y), std::fabs(a.z)));
}
inline bool is_black(Vec3 a) { return a.x <= 0 && a.y <= 0 && a.z <= 0; }

// Rec. 709 luminance: the scalar that photon power distributions and the
// gradient statistic use for colours.
inline float luminance(Vec3 c) { return 0.2126f * c.x + 0.7152f * c.y + 0.0722f * c.z; }
inline double luminance(double r, double g, double b) { return 0.2126 * r + 0.7152 * g + 0.0722 * b; }

// An RGB value in double precision (a pixel's sums and its value in the image).
struct Vec3d {
    double x = 0, y = 0, z = 0;
    double luminance() const { return appm::luminance(x, y, z); }
};

// Mirror reflection of an incoming direction d about normal n.
inline Vec3 reflect(Vec3 d, Vec3 n) { return d - n * (2.0f * dot(d, n)); }

// An orthonormal basis (t, b, n) around unit vector n (Duff et al. 2017).
struct Frame {
    Vec3 t, b, n;
    explicit Frame(Vec3 n_) : n(n_) {
        float sign = std::copysign(1.0f, n.z);
        float a = -1.0f / (sign + n.z);
        float bb = n.x * n.y * a;
        t = {1.0f + sign * n.x * n.x * a, sign * bb, -sign * n.x};
        b = {bb, sign + n.y * n.y * a, -n.y};
    }
    Vec3 to_world(Vec3 v) const { return t * v.x + b * v.y + n * v.z; }
    Vec3 to_local(Vec3 v) const { return {dot(v, t), dot(v, b), dot(v, n)}; }
};

}  // namespace appm
