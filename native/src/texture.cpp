#include "texture.h"

#include <algorithm>
#include <cmath>

namespace appm {

float srgb_to_linear(float c) {
    if (c < 0.04045f) return c < 0 ? 0.0f : c * (1.0f / 12.92f);
    return std::pow((c + 0.055f) * (1.0f / 1.055f), 2.4f);
}

namespace {

int wrap_periodic(int i, int n) {
    i %= n;
    return i < 0 ? i + n : i;
}

// Texel (ix, iy) under the extension; Clip: outside the image is black.
Vec3 texel(const TextureImage& image, TextureExtension extension, int ix, int iy) {
    const int w = image.width, h = image.height;
    switch (extension) {
        case TextureExtension::Repeat:
            ix = wrap_periodic(ix, w);
            iy = wrap_periodic(iy, h);
            break;
        case TextureExtension::Extend:
            ix = std::min(std::max(ix, 0), w - 1);
            iy = std::min(std::max(iy, 0), h - 1);
            break;
        case TextureExtension::Clip:
            if (ix < 0 || iy < 0 || ix >= w || iy >= h) return {0, 0, 0};
            break;
    }
    const float* p = image.rgb.data() + 3 * (static_cast<size_t>(iy) * w + ix);
    return {p[0], p[1], p[2]};
}

// Uniform cubic B-spline weights of the four texels around a fraction t
// (Cycles' Cubic interpolation: smooth, does not pass through the texels).
void bspline_weights(float t, float w[4]) {
    w[0] = (((-1.0f / 6.0f) * t + 0.5f) * t - 0.5f) * t + (1.0f / 6.0f);
    w[1] = ((0.5f * t - 1.0f) * t) * t + (2.0f / 3.0f);
    w[2] = ((-0.5f * t + 0.5f) * t + 0.5f) * t + (1.0f / 6.0f);
    w[3] = (1.0f / 6.0f) * t * t * t;
}

}  // namespace

Vec3 Texture::sample(float u, float v) const {
    const float* m = uv_transform;
    float su = m[0] * u + m[1] * v + m[2];
    float sv = m[3] * u + m[4] * v + m[5];
    if (!std::isfinite(su) || !std::isfinite(sv)) return {0, 0, 0};
    // Bring far coordinates near the image (texel indices stay small integers):
    // one period for Repeat; for Extend and Clip everything a texel beyond the edge reads the same.
    switch (extension) {
        case TextureExtension::Repeat:
            su -= std::floor(su);
            sv -= std::floor(sv);
            break;
        case TextureExtension::Extend:
        case TextureExtension::Clip:  // outside the image is black, blended into the edge by Linear and Cubic
            su = std::min(std::max(su, -1.0f), 2.0f);
            sv = std::min(std::max(sv, -1.0f), 2.0f);
            break;
    }
    const TextureImage& img = *image;
    // Image coordinates in texels: texel i covers [i, i + 1), its centre at i + 0.5.
    const float x = su * img.width, y = sv * img.height;
    Vec3 value;
    if (interpolation == TextureInterpolation::Closest) {
        value = texel(img, extension, static_cast<int>(std::floor(x)), static_cast<int>(std::floor(y)));
    } else if (interpolation == TextureInterpolation::Linear) {
        // Between the four nearest texel centres.
        const float fx = std::floor(x - 0.5f), fy = std::floor(y - 0.5f);
        const float tx = x - 0.5f - fx, ty = y - 0.5f - fy;
        const int ix = static_cast<int>(fx), iy = static_cast<int>(fy);
        value = (texel(img, extension, ix, iy) * (1 - tx) + texel(img, extension, ix + 1, iy) * tx) * (1 - ty) +
                (texel(img, extension, ix, iy + 1) * (1 - tx) + texel(img, extension, ix + 1, iy + 1) * tx) * ty;
    } else {
        const float fx = std::floor(x - 0.5f), fy = std::floor(y - 0.5f);
        float wx[4], wy[4];
        bspline_weights(x - 0.5f - fx, wx);
        bspline_weights(y - 0.5f - fy, wy);
        const int ix = static_cast<int>(fx), iy = static_cast<int>(fy);
        for (int j = 0; j < 4; ++j) {
            Vec3 row{0, 0, 0};
            for (int i = 0; i < 4; ++i) row += texel(img, extension, ix - 1 + i, iy - 1 + j) * wx[i];
            value += row * wy[j];
        }
    }
    if (img.srgb_encoded) value = {srgb_to_linear(value.x), srgb_to_linear(value.y), srgb_to_linear(value.z)};
    return value * scale;
}

}  // namespace appm
