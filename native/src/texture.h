// Image textures as Cycles samples them: an image (float RGB, pixel (0, 0)
// at the bottom-left, u to the right, v up) read through an Image Texture
// node's interpolation and extension, after the node's UV transform (Mapping
// node), scaled by a constant (the emission strength).
#pragma once
#include <array>
#include <cstddef>
#include <vector>

#include "vec3.h"

namespace appm {

enum class TextureInterpolation : int { Closest = 0, Linear = 1, Cubic = 2 };
enum class TextureExtension : int { Repeat = 0, Extend = 1, Clip = 2 };

struct TextureImage {
    int width = 0, height = 0;
    // Values are sRGB-encoded and decoded after interpolation, as Cycles
    // keeps 8-bit sRGB images (so that Linear blends encoded values as it does).
    bool srgb_encoded = false;
    std::vector<float> rgb;  // (height, width, 3), row 0 at the bottom
    size_t bytes() const { return rgb.capacity() * sizeof(float); }
};

struct Texture {
    const TextureImage* image = nullptr;
    TextureInterpolation interpolation = TextureInterpolation::Linear;
    TextureExtension extension = TextureExtension::Repeat;
    // (u', v') = (a u + b v + c, d u + e v + f), row-major [a b c; d e f].
    float uv_transform[6] = {1, 0, 0, 0, 1, 0};
    Vec3 scale{1, 1, 1};

    // The value at the surface's (u, v). Clip: texels outside the image are black (Closest is
    // black outside [0, 1]^2, Linear fades to black over the outer half texel, as in Cycles).
    Vec3 sample(float u, float v) const;
};

// A triangle's UV at barycentric coordinates (u, v) of its vertices 1 and 2,
// from its corners' UVs (u0, v0, u1, v1, u2, v2).
struct UV {
    float s = 0, t = 0;
};
inline UV uv_at(const std::array<float, 6>& corners, float u, float v) {
    const float w = 1.0f - u - v;
    return {corners[0] * w + corners[2] * u + corners[4] * v, corners[1] * w + corners[3] * u + corners[5] * v};
}

// Cycles' color_srgb_to_linear, per channel.
float srgb_to_linear(float encoded);

}  // namespace appm
