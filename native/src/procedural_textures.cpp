#include "procedural_textures.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "shader_math.h"

namespace appm {

namespace {

// -- Cycles' hashes (util/hash.h) --------------------------------------------------------------------

// Bob Jenkins' lookup3 mixes, as Cycles' hash_uint .. hash_uint4 seed and use them.
uint32_t rotate_left(uint32_t x, int k) { return (x << k) | (x >> (32 - k)); }
void jenkins_mix(uint32_t& a, uint32_t& b, uint32_t& c) {
    a -= c; a ^= rotate_left(c, 4); c += b;
    b -= a; b ^= rotate_left(a, 6); a += c;
    c -= b; c ^= rotate_left(b, 8); b += a;
    a -= c; a ^= rotate_left(c, 16); c += b;
    b -= a; b ^= rotate_left(a, 19); a += c;
    c -= b; c ^= rotate_left(b, 4); b += a;
}
void jenkins_final(uint32_t& a, uint32_t& b, uint32_t& c) {
    c ^= b; c -= rotate_left(b, 14);
    a ^= c; a -= rotate_left(c, 11);
    b ^= a; b -= rotate_left(a, 25);
    c ^= b; c -= rotate_left(b, 16);
    a ^= c; a -= rotate_left(c, 4);
    b ^= a; b -= rotate_left(a, 14);
    c ^= b; c -= rotate_left(b, 24);
}
uint32_t hash_uint(uint32_t kx) {
    uint32_t a, b, c;
    a = b = c = 0xdeadbeefu + (1u << 2) + 13u;
    a += kx;
    jenkins_final(a, b, c);
    return c;
}
uint32_t hash_uint2(uint32_t kx, uint32_t ky) {
    uint32_t a, b, c;
    a = b = c = 0xdeadbeefu + (2u << 2) + 13u;
    b += ky;
    a += kx;
    jenkins_final(a, b, c);
    return c;
}
uint32_t hash_uint3(uint32_t kx, uint32_t ky, uint32_t kz) {
    uint32_t a, b, c;
    a = b = c = 0xdeadbeefu + (3u << 2) + 13u;
    c += kz;
    b += ky;
    a += kx;
    jenkins_final(a, b, c);
    return c;
}
uint32_t hash_uint4(uint32_t kx, uint32_t ky, uint32_t kz, uint32_t kw) {
    uint32_t a, b, c;
    a = b = c = 0xdeadbeefu + (4u << 2) + 13u;
    a += kx;
    b += ky;
    c += kz;
    jenkins_mix(a, b, c);
    a += kw;
    jenkins_final(a, b, c);
    return c;
}
uint32_t float_bits(float f) {
    uint32_t u;
    std::memcpy(&u, &f, 4);
    return u;
}
// Cycles' hash_floatN_to_float: a float in [0, 1] from N floats' bits.
float unit_float(uint32_t n) { return static_cast<float>(n) * (1.0f / static_cast<float>(0xFFFFFFFFu)); }
float hash_float_to_float(float x) { return unit_float(hash_uint(float_bits(x))); }
float hash_float2_to_float(float x, float y) { return unit_float(hash_uint2(float_bits(x), float_bits(y))); }
float hash_float3_to_float(float x, float y, float z) {
    return unit_float(hash_uint3(float_bits(x), float_bits(y), float_bits(z)));
}
float hash_float4_to_float(float x, float y, float z, float w) {
    return unit_float(hash_uint4(float_bits(x), float_bits(y), float_bits(z), float_bits(w)));
}
// ... and to three floats, each channel another key (Cycles' hash_floatN_to_float3), or to two.
Vec3 hash_float_to_float3(float k) {
    return {hash_float_to_float(k), hash_float2_to_float(k, 1.0f), hash_float2_to_float(k, 2.0f)};
}
Vec3 hash_float2_to_float3(float x, float y) {
    return {hash_float2_to_float(x, y), hash_float3_to_float(x, y, 1.0f), hash_float3_to_float(x, y, 2.0f)};
}
Vec3 hash_float3_to_float3(Vec3 k) {
    return {hash_float3_to_float(k.x, k.y, k.z), hash_float4_to_float(k.x, k.y, k.z, 1.0f),
            hash_float4_to_float(k.x, k.y, k.z, 2.0f)};
}
Vec3 hash_float4_to_float3(float x, float y, float z, float w) {
    return {hash_float4_to_float(x, y, z, w), hash_float4_to_float(z, x, w, y), hash_float4_to_float(w, z, y, x)};
}
Vec3 hash_float2_to_float2(float x, float y) { return {hash_float2_to_float(x, y), hash_float3_to_float(x, y, 1.0f), 0.0f}; }

// PCG hashes of integer coordinates (Cycles' hash_pcgNd_i), as 5.0's Voronoi hashes its cells: int32
// arithmetic that wraps, an arithmetic shift, 31 bits kept.
int32_t wrapping_add(int32_t a, int32_t b) {
    return static_cast<int32_t>(static_cast<uint32_t>(a) + static_cast<uint32_t>(b));
}
int32_t wrapping_mul(int32_t a, int32_t b) {
    return static_cast<int32_t>(static_cast<uint32_t>(a) * static_cast<uint32_t>(b));
}
int32_t pcg_seed(int32_t v) { return wrapping_add(wrapping_mul(v, 1664525), 1013904223); }
int32_t shift_mix(int32_t v) { return v ^ (v >> 16); }
constexpr float kPcgScale = 1.0f / static_cast<float>(0x7FFFFFFFu);
Vec3 hash_int2_to_float2(int32_t x, int32_t y) {
    x = pcg_seed(x);
    y = pcg_seed(y);
    x = wrapping_add(x, wrapping_mul(y, 1664525));
    y = wrapping_add(y, wrapping_mul(x, 1664525));
    x = shift_mix(x);
    y = shift_mix(y);
    x = wrapping_add(x, wrapping_mul(y, 1664525));
    y = wrapping_add(y, wrapping_mul(x, 1664525));
    return Vec3{static_cast<float>(x & 0x7FFFFFFF), static_cast<float>(y & 0x7FFFFFFF), 0.0f} * kPcgScale;
}
Vec3 hash_int3_to_float3(int32_t x, int32_t y, int32_t z) {
    x = pcg_seed(x);
    y = pcg_seed(y);
    z = pcg_seed(z);
    for (int round = 0; round < 2; ++round) {
        x = wrapping_add(x, wrapping_mul(y, z));
        y = wrapping_add(y, wrapping_mul(z, x));
        z = wrapping_add(z, wrapping_mul(x, y));
        if (round == 0) {
            x = shift_mix(x);
            y = shift_mix(y);
            z = shift_mix(z);
        }
    }
    return Vec3{static_cast<float>(x & 0x7FFFFFFF), static_cast<float>(y & 0x7FFFFFFF),
                static_cast<float>(z & 0x7FFFFFFF)} * kPcgScale;
}

// -- Cycles' Perlin noise (kernel/svm/noise.h, after OSL) and its fractals (fractal_noise.h) ---------

// floor(x) as an int, x first kept where the int and its neighbours' offsets cannot overflow (NaN as 0):
// a coordinate's cell, or a brick's row, for any input.
float bounded_floor(float x) {
    constexpr float kLimit = 1 << 30;
    return std::isnan(x) ? 0.0f : std::floor(std::clamp(x, -kLimit, kLimit));
}

float fade(float t) { return t * t * t * (t * (t * 6.0f - 15.0f) + 10.0f); }
float negate_if(float v, int condition) { return condition ? -v : v; }
float floor_fraction(float x, int& i) {
    const float f = bounded_floor(x);
    i = static_cast<int>(f);
    return x - f;
}
float grad2(uint32_t hash, float x, float y) {
    const int h = static_cast<int>(hash & 7u);
    const float u = h < 4 ? x : y, v = 2.0f * (h < 4 ? y : x);
    return negate_if(u, h & 1) + negate_if(v, h & 2);
}
float grad3(uint32_t hash, float x, float y, float z) {
    const int h = static_cast<int>(hash & 15u);
    const float u = h < 8 ? x : y;
    const float vt = (h == 12 || h == 14) ? x : z;
    const float v = h < 4 ? y : vt;
    return negate_if(u, h & 1) + negate_if(v, h & 2);
}
// A Noise Texture's point in 1 to 4 dimensions (the unused components 0; in 1D the first is W).
struct NoisePoint {
    float c[4] = {0, 0, 0, 0};
    NoisePoint operator*(float k) const { return {{c[0] * k, c[1] * k, c[2] * k, c[3] * k}}; }
    NoisePoint operator+(const NoisePoint& o) const { return {{c[0] + o.c[0], c[1] + o.c[1], c[2] + o.c[2], c[3] + o.c[3]}}; }
};
float grad1(uint32_t hash, float x) {
    const int h = static_cast<int>(hash & 15u);
    return negate_if(static_cast<float>(1 + (h & 7)), h & 8) * x;
}
float grad4(uint32_t hash, float x, float y, float z, float w) {
    const int h = static_cast<int>(hash & 31u);
    const float u = h < 24 ? x : y, v = h < 16 ? y : z, s = h < 8 ? z : w;
    return negate_if(u, h & 1) + negate_if(v, h & 2) + negate_if(s, h & 4);
}
float mix1(float a, float b, float t) { return a + t * (b - a); }
float perlin_1d(float x) {
    int X;
    const float fx = floor_fraction(x, X);
    return mix1(grad1(hash_uint(static_cast<uint32_t>(X)), fx), grad1(hash_uint(static_cast<uint32_t>(X + 1)), fx - 1.0f),
                fade(fx));
}
float perlin_2d(float x, float y) {
    int X, Y;
    const float fx = floor_fraction(x, X), fy = floor_fraction(y, Y);
    const float u = fade(fx), v = fade(fy);
    auto h = [](int i, int j) { return hash_uint2(static_cast<uint32_t>(i), static_cast<uint32_t>(j)); };
    const float v0 = grad2(h(X, Y), fx, fy), v1 = grad2(h(X + 1, Y), fx - 1.0f, fy);
    const float v2 = grad2(h(X, Y + 1), fx, fy - 1.0f), v3 = grad2(h(X + 1, Y + 1), fx - 1.0f, fy - 1.0f);
    const float x1 = 1.0f - u;
    return (1.0f - v) * (v0 * x1 + v1 * u) + v * (v2 * x1 + v3 * u);
}
float perlin_3d(float x, float y, float z) {
    int X, Y, Z;
    const float fx = floor_fraction(x, X), fy = floor_fraction(y, Y), fz = floor_fraction(z, Z);
    const float u = fade(fx), v = fade(fy), w = fade(fz);
    auto g = [&](int dx, int dy, int dz) {
        return grad3(hash_uint3(static_cast<uint32_t>(X + dx), static_cast<uint32_t>(Y + dy),
                                static_cast<uint32_t>(Z + dz)),
                     fx - dx, fy - dy, fz - dz);
    };
    const float x1 = 1.0f - u, y1 = 1.0f - v, z1 = 1.0f - w;
    return z1 * (y1 * (g(0, 0, 0) * x1 + g(1, 0, 0) * u) + v * (g(0, 1, 0) * x1 + g(1, 1, 0) * u)) +
           w * (y1 * (g(0, 0, 1) * x1 + g(1, 0, 1) * u) + v * (g(0, 1, 1) * x1 + g(1, 1, 1) * u));
}
float perlin_4d(float x, float y, float z, float w) {
    int X, Y, Z, W;
    const float fx = floor_fraction(x, X), fy = floor_fraction(y, Y), fz = floor_fraction(z, Z),
                fw = floor_fraction(w, W);
    const float u = fade(fx), v = fade(fy), t = fade(fz), s = fade(fw);
    auto g = [&](int dx, int dy, int dz, int dw) {
        return grad4(hash_uint4(static_cast<uint32_t>(X + dx), static_cast<uint32_t>(Y + dy),
                                static_cast<uint32_t>(Z + dz), static_cast<uint32_t>(W + dw)),
                     fx - dx, fy - dy, fz - dz, fw - dw);
    };
    // Cycles' quad_mix: the 3D trilinear mix at w and at w + 1, mixed by the fade of fw.
    const float x1 = 1.0f - u, y1 = 1.0f - v, z1 = 1.0f - t;
    auto trilinear = [&](int dw) {
        return z1 * (y1 * (g(0, 0, 0, dw) * x1 + g(1, 0, 0, dw) * u) + v * (g(0, 1, 0, dw) * x1 + g(1, 1, 0, dw) * u)) +
               t * (y1 * (g(0, 0, 1, dw) * x1 + g(1, 0, 1, dw) * u) + v * (g(0, 1, 1, dw) * x1 + g(1, 1, 1, dw) * u));
    };
    return mix1(trilinear(0), trilinear(1), s);
}

// Signed noise in about [-1, 1]: the scale factors OSL measured, the coordinates wrapped every 100000.
float wrapped(float p) { return std::fmod(p, 100000.0f) + (std::fabs(p) >= 1000000.0f ? 0.5f : 0.0f); }
float signed_noise(const NoisePoint& p, int dimensions) {
    const float* c = p.c;
    switch (dimensions) {
        case 1: return 0.2500f * perlin_1d(wrapped(c[0]));
        case 2: return 0.6616f * perlin_2d(wrapped(c[0]), wrapped(c[1]));
        case 3: return 0.9820f * perlin_3d(wrapped(c[0]), wrapped(c[1]), wrapped(c[2]));
        default: return 0.8344f * perlin_4d(wrapped(c[0]), wrapped(c[1]), wrapped(c[2]), wrapped(c[3]));
    }
}

struct NoiseShape {
    int type, dimensions;
    float detail, roughness, lacunarity, offset, gain;
    bool normalize;
};

float fractal_noise(NoisePoint p, const NoiseShape& n) {
    const int octaves = static_cast<int>(n.detail);
    const float rmd = n.detail - std::floor(n.detail);
    auto noise = [&](const NoisePoint& q) { return signed_noise(q, n.dimensions); };
    switch (n.type) {
        case 0: {  // fBM
            float fscale = 1.0f, amp = 1.0f, maxamp = 0.0f, sum = 0.0f;
            for (int i = 0; i <= octaves; ++i) {
                sum += noise(p * fscale) * amp;
                maxamp += amp;
                amp *= n.roughness;
                fscale *= n.lacunarity;
            }
            if (rmd != 0.0f) {
                const float sum2 = sum + noise(p * fscale) * amp;
                return n.normalize ? (0.5f * sum / maxamp + 0.5f) * (1.0f - rmd) + (0.5f * sum2 / (maxamp + amp) + 0.5f) * rmd
                                   : sum * (1.0f - rmd) + sum2 * rmd;
            }
            return n.normalize ? 0.5f * sum / maxamp + 0.5f : sum;
        }
        case 1: {  // multifractal
            float value = 1.0f, pwr = 1.0f;
            for (int i = 0; i <= octaves; ++i) {
                value *= pwr * noise(p) + 1.0f;
                pwr *= n.roughness;
                p = p * n.lacunarity;
            }
            if (rmd != 0.0f) value *= rmd * pwr * noise(p) + 1.0f;
            return value;
        }
        case 2: {  // hybrid multifractal
            float pwr = 1.0f, value = 0.0f, weight = 1.0f;
            for (int i = 0; weight > 0.001f && i <= octaves; ++i) {
                weight = std::fmin(weight, 1.0f);
                const float signal = (noise(p) + n.offset) * pwr;
                pwr *= n.roughness;
                value += weight * signal;
                weight *= n.gain * signal;
                p = p * n.lacunarity;
            }
            if (rmd != 0.0f && weight > 0.001f) {
                weight = std::fmin(weight, 1.0f);
                value += rmd * weight * ((noise(p) + n.offset) * pwr);
            }
            return value;
        }
        case 3: {  // ridged multifractal
            float pwr = n.roughness;
            float signal = n.offset - std::fabs(noise(p));
            signal *= signal;
            float value = signal, weight = 1.0f;
            for (int i = 1; i <= octaves; ++i) {
                p = p * n.lacunarity;
                weight = saturate(signal * n.gain);
                signal = n.offset - std::fabs(noise(p));
                signal *= signal;
                signal *= weight;
                value += signal * pwr;
                pwr *= n.roughness;
            }
            return value;
        }
        default: {  // hetero terrain
            float pwr = n.roughness;
            float value = n.offset + noise(p);
            p = p * n.lacunarity;
            for (int i = 1; i <= octaves; ++i) {
                value += (noise(p) + n.offset) * pwr * value;
                pwr *= n.roughness;
                p = p * n.lacunarity;
            }
            if (rmd != 0.0f) value += rmd * ((noise(p) + n.offset) * pwr * value);
            return value;
        }
    }
}

// Cycles' seeds for distortion and the colour's channels: offsets in [100, 200] per axis used (in 1D the
// seed's own hash, in 2D to 4D the seed's and the axis').
NoisePoint random_offset(float seed, int dimensions) {
    NoisePoint offset;
    if (dimensions == 1) offset.c[0] = 100.0f + hash_float_to_float(seed) * 100.0f;
    for (int k = 0; k < dimensions && dimensions > 1; ++k)
        offset.c[k] = 100.0f + hash_float2_to_float(seed, static_cast<float>(k)) * 100.0f;
    return offset;
}

// -- Voronoi (voronoi.h): cells of one point each, searched in the cell's neighbourhood -----------

struct VoronoiCell {
    const VoronoiSettings& s;
    float exponent, randomness;
    // The point of the cell at integer coordinates c, relative to the cell (z 0 in 2D).
    Vec3 point(int x, int y, int z) const {
        Vec3 h;
        if (s.legacy_hash)
            h = s.dimensions == 2 ? hash_float2_to_float2(static_cast<float>(x), static_cast<float>(y))
                                  : hash_float3_to_float3({static_cast<float>(x), static_cast<float>(y),
                                                           static_cast<float>(z)});
        else
            h = s.dimensions == 2 ? hash_int2_to_float2(x, y) : hash_int3_to_float3(x, y, z);
        return h * randomness;
    }
    Vec3 color(int x, int y, int z) const {
        if (s.legacy_hash)
            return s.dimensions == 2 ? hash_float2_to_float3(static_cast<float>(x), static_cast<float>(y))
                                     : hash_float3_to_float3({static_cast<float>(x), static_cast<float>(y),
                                                              static_cast<float>(z)});
        return hash_int3_to_float3(x, y, s.dimensions == 2 ? 0 : z);
    }
    // The metric's distance, and a cheaper one that orders points the same (no root).
    float distance(Vec3 a, Vec3 b) const { return metric(a, b, true); }
    float bound(Vec3 a, Vec3 b) const { return metric(a, b, false); }
    float metric(Vec3 a, Vec3 b, bool exact) const {
        const float d[3] = {std::fabs(a.x - b.x), std::fabs(a.y - b.y), std::fabs(a.z - b.z)};
        const int n = s.dimensions;
        float r = 0.0f;
        switch (s.metric) {
            case 0:
                for (int i = 0; i < n; ++i) r += d[i] * d[i];
                return exact ? std::sqrt(r) : r;
            case 1:
                for (int i = 0; i < n; ++i) r += d[i];
                return r;
            case 2:
                for (int i = 0; i < n; ++i) r = std::fmax(r, d[i]);
                return r;
            default:
                for (int i = 0; i < n; ++i) r += std::pow(d[i], exponent);
                return exact ? std::pow(r, 1.0f / exponent) : r;
        }
    }
    int reach_z(int reach) const { return s.dimensions == 2 ? 0 : reach; }
};

struct Octave {
    float distance = 0.0f;
    Vec3 color{0, 0, 0};
    Vec3 position{0, 0, 0};
};

struct CellCoordinates {
    Vec3 cell_f, local;
    int x, y, z;
    CellCoordinates(Vec3 p, int dimensions) {
        cell_f = {bounded_floor(p.x), bounded_floor(p.y), dimensions == 2 ? 0.0f : bounded_floor(p.z)};
        local = p - cell_f;
        x = static_cast<int>(cell_f.x);
        y = static_cast<int>(cell_f.y);
        z = static_cast<int>(cell_f.z);
    }
};

Vec3 offset_of(int i, int j, int k) { return {static_cast<float>(i), static_cast<float>(j), static_cast<float>(k)}; }

Octave voronoi_f1(const VoronoiCell& v, Vec3 p) {
    const CellCoordinates c(p, v.s.dimensions);
    float best = FLT_MAX;
    int ti = 0, tj = 0, tk = 0;
    Vec3 target{0, 0, 0};
    const int rz = v.reach_z(1);
    for (int k = -rz; k <= rz; ++k)
        for (int j = -1; j <= 1; ++j)
            for (int i = -1; i <= 1; ++i) {
                const Vec3 point = offset_of(i, j, k) + v.point(c.x + i, c.y + j, c.z + k);
                const float d = v.bound(point, c.local);
                if (d < best) {
                    best = d;
                    ti = i, tj = j, tk = k;
                    target = point;
                }
            }
    return {v.distance(target, c.local), v.color(c.x + ti, c.y + tj, c.z + tk), target + c.cell_f};
}

Octave voronoi_smooth_f1(const VoronoiCell& v, Vec3 p, float smoothness) {
    const CellCoordinates c(p, v.s.dimensions);
    float smooth_distance = 0.0f, h = -1.0f;
    Vec3 smooth_color{0, 0, 0}, smooth_position{0, 0, 0};
    const int rz = v.reach_z(2);
    for (int k = -rz; k <= rz; ++k)
        for (int j = -2; j <= 2; ++j)
            for (int i = -2; i <= 2; ++i) {
                const Vec3 point = offset_of(i, j, k) + v.point(c.x + i, c.y + j, c.z + k);
                const float d = v.distance(point, c.local);
                h = h == -1.0f ? 1.0f
                               : smoothstep(0.0f, 1.0f, 0.5f + 0.5f * (smooth_distance - d) / smoothness);
                float correction = smoothness * h * (1.0f - h);
                smooth_distance = smooth_distance + h * (d - smooth_distance) - correction;
                correction /= 1.0f + 3.0f * smoothness;
                const Vec3 color = v.color(c.x + i, c.y + j, c.z + k);
                smooth_color = smooth_color + (color - smooth_color) * h - broadcast(correction);
                smooth_position = smooth_position + (point - smooth_position) * h - broadcast(correction);
            }
    if (v.s.dimensions == 2) smooth_position.z = 0.0f;
    return {smooth_distance, smooth_color, c.cell_f + smooth_position};
}

Octave voronoi_f2(const VoronoiCell& v, Vec3 p) {
    const CellCoordinates c(p, v.s.dimensions);
    float d1 = FLT_MAX, d2 = FLT_MAX;
    int o1[3] = {0, 0, 0}, o2[3] = {0, 0, 0};
    Vec3 p1{0, 0, 0}, p2{0, 0, 0};
    const int rz = v.reach_z(1);
    for (int k = -rz; k <= rz; ++k)
        for (int j = -1; j <= 1; ++j)
            for (int i = -1; i <= 1; ++i) {
                const Vec3 point = offset_of(i, j, k) + v.point(c.x + i, c.y + j, c.z + k);
                const float d = v.distance(point, c.local);
                if (d < d1) {
                    d2 = d1, d1 = d;
                    std::copy(o1, o1 + 3, o2);
                    o1[0] = i, o1[1] = j, o1[2] = k;
                    p2 = p1, p1 = point;
                } else if (d < d2) {
                    d2 = d;
                    o2[0] = i, o2[1] = j, o2[2] = k;
                    p2 = point;
                }
            }
    return {d2, v.color(c.x + o2[0], c.y + o2[1], c.z + o2[2]), p2 + c.cell_f};
}

float voronoi_distance_to_edge(const VoronoiCell& v, Vec3 p) {
    const CellCoordinates c(p, v.s.dimensions);
    Vec3 to_closest{0, 0, 0};
    float best = FLT_MAX;
    const int rz = v.reach_z(1);
    for (int k = -rz; k <= rz; ++k)
        for (int j = -1; j <= 1; ++j)
            for (int i = -1; i <= 1; ++i) {
                const Vec3 to_point = offset_of(i, j, k) + v.point(c.x + i, c.y + j, c.z + k) - c.local;
                const float d = dot(to_point, to_point);
                if (d < best) best = d, to_closest = to_point;
            }
    best = FLT_MAX;
    for (int k = -rz; k <= rz; ++k)
        for (int j = -1; j <= 1; ++j)
            for (int i = -1; i <= 1; ++i) {
                const Vec3 to_point = offset_of(i, j, k) + v.point(c.x + i, c.y + j, c.z + k) - c.local;
                const Vec3 perpendicular = to_point - to_closest;
                if (dot(perpendicular, perpendicular) > 0.0001f)
                    best = std::fmin(best, dot((to_closest + to_point) / 2.0f, safe_normalize(perpendicular)));
            }
    return best;
}

float voronoi_n_sphere_radius(const VoronoiCell& v, Vec3 p) {
    const CellCoordinates c(p, v.s.dimensions);
    Vec3 closest{0, 0, 0};
    int ci = 0, cj = 0, ck = 0;
    float best = FLT_MAX;
    const int rz = v.reach_z(1);
    for (int k = -rz; k <= rz; ++k)
        for (int j = -1; j <= 1; ++j)
            for (int i = -1; i <= 1; ++i) {
                const Vec3 point = offset_of(i, j, k) + v.point(c.x + i, c.y + j, c.z + k);
                const Vec3 d = point - c.local;
                if (dot(d, d) < best) best = dot(d, d), closest = point, ci = i, cj = j, ck = k;
            }
    best = FLT_MAX;
    Vec3 nearest{0, 0, 0};
    for (int k = -rz; k <= rz; ++k)
        for (int j = -1; j <= 1; ++j)
            for (int i = -1; i <= 1; ++i) {
                if (i == 0 && j == 0 && k == 0) continue;
                const int oi = i + ci, oj = j + cj, ok = k + ck;
                const Vec3 point = offset_of(oi, oj, ok) + v.point(c.x + oi, c.y + oj, c.z + ok);
                const Vec3 d = closest - point;
                if (dot(d, d) < best) best = dot(d, d), nearest = point;
            }
    return length(nearest - closest) / 2.0f;
}

// Octaves as fBM noise sums them, some sums being lerps (fractal_voronoi_x_fx).
Octave fractal_voronoi(const VoronoiCell& v, Vec3 p, const VoronoiInputs& in, float max_distance) {
    float amplitude = 1.0f, max_amplitude = 0.0f, scale = 1.0f;
    Octave out;
    const bool single = in.detail == 0.0f || in.roughness == 0.0f;
    for (int i = 0; i <= std::ceil(in.detail); ++i) {
        const Vec3 q = p * scale;
        const Octave octave = v.s.feature == 1                            ? voronoi_f2(v, q)
                              : v.s.feature == 2 && in.smoothness != 0.0f ? voronoi_smooth_f1(v, q, in.smoothness)
                                                                          : voronoi_f1(v, q);
        if (single) {
            max_amplitude = 1.0f;
            out = octave;
            break;
        }
        if (static_cast<float>(i) <= in.detail) {
            max_amplitude += amplitude;
            out.distance += octave.distance * amplitude;
            out.color = out.color + octave.color * amplitude;
            out.position = out.position + (octave.position / scale - out.position) * amplitude;
            scale *= in.lacunarity;
            amplitude *= in.roughness;
        } else {
            const float remainder = in.detail - std::floor(in.detail);
            if (remainder != 0.0f) {
                max_amplitude = max_amplitude + remainder * amplitude;
                out.distance = out.distance + remainder * octave.distance * amplitude;
                out.color = out.color + octave.color * (amplitude * remainder);
                const Vec3 lerped = out.position + (octave.position / scale - out.position) * amplitude;
                out.position = out.position + (lerped - out.position) * remainder;
            }
        }
    }
    if (v.s.normalize) {
        out.distance /= max_amplitude * max_distance;
        out.color = out.color / max_amplitude;
    }
    out.position = per_component(out.position, broadcast(in.scale), safe_divide);
    return out;
}

float fractal_voronoi_distance_to_edge(const VoronoiCell& v, Vec3 p, const VoronoiInputs& in, float max_distance) {
    float amplitude = 1.0f, max_amplitude = max_distance, scale = 1.0f, distance = 8.0f;
    const bool single = in.detail == 0.0f || in.roughness == 0.0f;
    auto lerp1 = [](float a, float b, float t) { return a + t * (b - a); };
    for (int i = 0; i <= std::ceil(in.detail); ++i) {
        const float octave = voronoi_distance_to_edge(v, p * scale);
        if (single) {
            distance = octave;
            break;
        }
        if (static_cast<float>(i) <= in.detail) {
            max_amplitude = lerp1(max_amplitude, max_distance / scale, amplitude);
            distance = lerp1(distance, std::fmin(distance, octave / scale), amplitude);
            scale *= in.lacunarity;
            amplitude *= in.roughness;
        } else {
            const float remainder = in.detail - std::floor(in.detail);
            if (remainder != 0.0f) {
                const float lerp_amplitude = lerp1(max_amplitude, max_distance / scale, amplitude);
                max_amplitude = lerp1(max_amplitude, lerp_amplitude, remainder);
                const float lerp_distance = lerp1(distance, std::fmin(distance, octave / scale), amplitude);
                distance = lerp1(distance, std::fmin(distance, lerp_distance), remainder);
            }
        }
    }
    return v.s.normalize ? distance / max_amplitude : distance;
}

}  // namespace

const std::vector<const char*> kGradientTypes = {"LINEAR", "QUADRATIC", "EASING", "DIAGONAL", "SPHERICAL",
                                                 "QUADRATIC_SPHERE", "RADIAL"};
const std::vector<const char*> kVoronoiFeatures = {"F1", "F2", "SMOOTH_F1", "DISTANCE_TO_EDGE", "N_SPHERE_RADIUS"};
const std::vector<const char*> kVoronoiMetrics = {"EUCLIDEAN", "MANHATTAN", "CHEBYCHEV", "MINKOWSKI"};
const std::vector<const char*> kWaveTypes = {"BANDS", "RINGS"};
const std::vector<const char*> kWaveBandsDirections = {"X", "Y", "Z", "DIAGONAL"};
const std::vector<const char*> kWaveRingsDirections = {"X", "Y", "Z", "SPHERICAL"};
const std::vector<const char*> kWaveProfiles = {"SIN", "SAW", "TRI"};

Vec3 noise_texture(Vec3 vector, float w, float scale, float detail, float roughness, float lacunarity,
                   float distortion, float offset, float gain, const NoiseSettings& settings, bool color) {
    const int dims = settings.dimensions;
    const NoiseShape shape{settings.type, dims, std::clamp(detail, 0.0f, 15.0f), std::fmax(roughness, 0.0f),
                           lacunarity, offset, gain, settings.normalize};
    NoisePoint p;
    if (dims == 1) {
        p.c[0] = w;
    } else {
        p.c[0] = vector.x, p.c[1] = vector.y;
        if (dims >= 3) p.c[2] = vector.z;
        if (dims == 4) p.c[3] = w;
    }
    p = p * scale;
    if (distortion != 0.0f) {  // every component shifted by the noise at the point before any moved
        NoisePoint shift;
        for (int k = 0; k < dims; ++k)
            shift.c[k] = signed_noise(p + random_offset(static_cast<float>(k), dims), dims) * distortion;
        p = p + shift;
    }
    const float value = fractal_noise(p, shape);
    if (!color) return broadcast(value);
    const float seed = static_cast<float>(dims);  // the green and blue channels' seeds: dims and dims + 1
    return {value, fractal_noise(p + random_offset(seed, dims), shape),
            fractal_noise(p + random_offset(seed + 1.0f, dims), shape)};
}

float gradient_texture(Vec3 p, int type) {
    float f = 0.0f;
    switch (type) {
        case 0: f = p.x; break;
        case 1: f = std::fmax(p.x, 0.0f) * std::fmax(p.x, 0.0f); break;
        case 2: {
            const float r = std::clamp(p.x, 0.0f, 1.0f), t = r * r;
            f = 3.0f * t - 2.0f * t * r;
            break;
        }
        case 3: f = (p.x + p.y) * 0.5f; break;
        case 6: f = std::atan2(p.y, p.x) / (2.0f * static_cast<float>(M_PI)) + 0.5f; break;
        default: {
            // Just under 1, so that a unit vector gives exactly 0 (Cycles' bias).
            const float r = std::fmax(0.999999f - std::sqrt(p.x * p.x + p.y * p.y + p.z * p.z), 0.0f);
            f = type == 5 ? r * r : r;
        }
    }
    return saturate(f);
}

Vec3 white_noise_texture(Vec3 v, float w, int dimensions, bool color) {
    switch (dimensions) {
        case 1: return color ? hash_float_to_float3(w) : broadcast(hash_float_to_float(w));
        case 2: return color ? hash_float2_to_float3(v.x, v.y) : broadcast(hash_float2_to_float(v.x, v.y));
        case 3: return color ? hash_float3_to_float3(v) : broadcast(hash_float3_to_float(v.x, v.y, v.z));
        default:
            return color ? hash_float4_to_float3(v.x, v.y, v.z, w) : broadcast(hash_float4_to_float(v.x, v.y, v.z, w));
    }
}

VoronoiOutputs voronoi_texture(Vec3 vector, const VoronoiInputs& raw, const VoronoiSettings& settings) {
    VoronoiInputs in = raw;
    in.detail = std::clamp(in.detail, 0.0f, 15.0f);
    in.roughness = std::clamp(in.roughness, 0.0f, 1.0f);
    in.randomness = std::clamp(in.randomness, 0.0f, 1.0f);
    in.smoothness = std::clamp(in.smoothness / 2.0f, 0.0f, 0.5f);
    const VoronoiCell cell{settings, in.exponent, in.randomness};
    Vec3 p = vector * in.scale;
    if (settings.dimensions == 2) p.z = 0.0f;
    VoronoiOutputs out;
    const float corner = 0.5f + 0.5f * in.randomness;
    if (settings.feature == 3) {
        out.distance = fractal_voronoi_distance_to_edge(cell, p, in, corner);
    } else if (settings.feature == 4) {
        out.radius = voronoi_n_sphere_radius(cell, p);
    } else {
        const float max_distance = cell.distance({0, 0, 0}, broadcast(corner)) * (settings.feature == 1 ? 2.0f : 1.0f);
        const Octave octave = fractal_voronoi(cell, p, in, max_distance);
        out.distance = octave.distance;
        out.color = octave.color;
        out.position = octave.position;
    }
    return out;
}

float wave_texture(Vec3 vector, float scale, float distortion, float detail, float detail_scale,
                   float detail_roughness, float phase, const WaveSettings& settings) {
    Vec3 p = vector * scale;
    p = (p + broadcast(0.000001f)) * 0.999999f;  // Cycles' guard against unit coordinates
    float n;
    if (settings.type == 0) {
        switch (settings.direction) {
            case 0: n = p.x * 20.0f; break;
            case 1: n = p.y * 20.0f; break;
            case 2: n = p.z * 20.0f; break;
            default: n = (p.x + p.y + p.z) * 10.0f;
        }
    } else {
        Vec3 rp = p;
        if (settings.direction == 0) rp.x = 0.0f;
        if (settings.direction == 1) rp.y = 0.0f;
        if (settings.direction == 2) rp.z = 0.0f;
        n = length(rp) * 20.0f;
    }
    n += phase;
    if (distortion != 0.0f) {
        const NoiseShape fbm{0, 3, std::clamp(detail, 0.0f, 15.0f), std::fmax(detail_roughness, 0.0f), 2.0f, 0.0f,
                             1.0f, true};
        const Vec3 q = p * detail_scale;
        n += distortion * (fractal_noise(NoisePoint{{q.x, q.y, q.z, 0.0f}}, fbm) * 2.0f - 1.0f);
    }
    const float two_pi = 2.0f * static_cast<float>(M_PI);
    if (settings.profile == 0) return 0.5f + 0.5f * std::sin(n - 0.5f * static_cast<float>(M_PI));
    n /= two_pi;
    if (settings.profile == 1) return n - std::floor(n);
    return std::fabs(n - std::floor(n + 0.5f)) * 2.0f;
}

uint32_t object_random_id(const char* name) {
    uint32_t i = 0;
    for (const char* c = name; *c; ++c) i = i * 37u + static_cast<uint32_t>(*c);
    return hash_uint2(i, 0u);
}

// Cycles' brick_noise: a fast integer hash in [0, 1).
float brick_noise(uint32_t n) {
    n = (n + 1013u) & 0x7fffffffu;
    n = (n >> 13) ^ n;
    const uint32_t nn = (n * (n * n * 60493u + 19990303u) + 1376312589u) & 0x7fffffffu;
    return 0.5f * (static_cast<float>(nn) / 1073741824.0f);
}

BrickValue brick_texture(Vec3 p, float mortar_size, float mortar_smooth, float bias, float brick_width,
                         float row_height, const BrickSettings& s) {
    const int row = static_cast<int>(bounded_floor(p.y / row_height));
    float offset = 0.0f;
    if (s.offset_frequency && s.squash_frequency) {
        brick_width *= (row % s.squash_frequency) ? 1.0f : s.squash;
        offset = (row % s.offset_frequency) ? 0.0f : brick_width * s.offset;
    }
    const int brick = static_cast<int>(bounded_floor((p.x + offset) / brick_width));
    const float x = (p.x + offset) - brick_width * static_cast<float>(brick);
    const float y = p.y - row_height * static_cast<float>(row);
    const uint32_t key = (static_cast<uint32_t>(row) << 16) + (static_cast<uint32_t>(brick) & 0xFFFFu);
    const float tint = saturate(brick_noise(key) + bias);
    float distance = std::fmin(std::fmin(x, y), std::fmin(brick_width - x, row_height - y));
    float mortar;
    if (distance >= mortar_size) {
        mortar = 0.0f;
    } else if (mortar_smooth == 0.0f) {
        mortar = 1.0f;
    } else {
        distance = 1.0f - distance / mortar_size;
        const float f = distance / mortar_smooth;  // Cycles' smoothstepf
        mortar = f <= 0.0f ? 0.0f : (f >= 1.0f ? 1.0f : (3.0f * f * f - 2.0f * f * f * f));
    }
    return {tint, mortar};
}

Vec3 magic_texture(Vec3 p, float scale, int depth, float distortion) {
    // Cycles 5.0's svm_magic: each step of the depth turns one coordinate by the others.
    const float two_pi = 2.0f * static_cast<float>(M_PI);
    const float px = std::fmod(p.x, two_pi), py = std::fmod(p.y, two_pi), pz = std::fmod(p.z, two_pi);
    float x = std::sin((px + py + pz) * 5.0f * scale);
    float y = std::cos((-px + py - pz) * 5.0f * scale);
    float z = -std::cos((-px - py + pz) * 5.0f * scale);
    if (depth > 0) {
        x *= distortion;
        y *= distortion;
        z *= distortion;
        y = -std::cos(x - y + z) * distortion;
        if (depth > 1) x = std::cos(x - y - z) * distortion;
        if (depth > 2) z = std::sin(-x - y - z) * distortion;
        if (depth > 3) x = -std::cos(-x + y - z) * distortion;
        if (depth > 4) y = -std::sin(-x + y + z) * distortion;
        if (depth > 5) y = -std::cos(-x + y + z) * distortion;
        if (depth > 6) x = std::cos(x + y + z) * distortion;
        if (depth > 7) z = std::sin(x + y - z) * distortion;
        if (depth > 8) x = -std::cos(-x - y + z) * distortion;
        if (depth > 9) y = -std::sin(x - y + z) * distortion;
    }
    if (distortion != 0.0f) {
        const float d = distortion * 2.0f;
        x /= d;
        y /= d;
        z /= d;
    }
    return {0.5f - x, 0.5f - y, 0.5f - z};
}

}  // namespace appm
