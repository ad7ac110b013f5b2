// Cycles' procedural textures, as its SVM evaluates them (kernel/svm/noise.h, fractal_noise.h,
// voronoi.h, gradient.h, white_noise.h, wave.h, magic.h; its hashes in util/hash.h), so that a
// texture matches Cycles' value for value, not only in look. The shader-node programs
// (shader_program.cpp) call these with their inputs already read.
#pragma once

#include <cstdint>
#include <vector>

#include "vec3.h"

namespace appm {

// Blender's identifiers of the settings these textures take by name, in the order of their numbers.
extern const std::vector<const char*> kGradientTypes, kVoronoiFeatures, kVoronoiMetrics, kWaveTypes,
    kWaveBandsDirections, kWaveRingsDirections, kWaveProfiles;

// Noise Texture in 1D to 4D (`w` the fourth coordinate, the only one in 1D): `type` is kNoiseModes' index
// (fBM, multifractal, ...); the Fac, or the Color output where `color`.
struct NoiseSettings {
    int type = 0, dimensions = 3;
    bool normalize = true;
};
Vec3 noise_texture(Vec3 vector, float w, float scale, float detail, float roughness, float lacunarity,
                   float distortion, float offset, float gain, const NoiseSettings& settings, bool color);

// Gradient Texture's Fac (its Color is the same in every channel); `type` indexes kGradientTypes.
float gradient_texture(Vec3 vector, int type);

// White Noise Texture in `dimensions` 1 to 4 (`w` the fourth coordinate, the only one in 1D): Value,
// or the Color output.
Vec3 white_noise_texture(Vec3 vector, float w, int dimensions, bool color);

// Voronoi Texture in 2D or 3D. `legacy_hash`: the cells' points and colours from the float hashes of
// Blender 4.5 and earlier (5.0 hashes the cells' integer coordinates, PCG).
struct VoronoiSettings {
    int feature = 0;      // kVoronoiFeatures
    int metric = 0;       // kVoronoiMetrics
    int dimensions = 3;
    bool normalize = false;
    bool legacy_hash = false;
};
struct VoronoiInputs {
    float scale = 5.0f, detail = 0.0f, roughness = 0.5f, lacunarity = 2.0f, smoothness = 1.0f, exponent = 0.5f,
          randomness = 1.0f;
};
struct VoronoiOutputs {
    float distance = 0.0f;
    Vec3 color{0, 0, 0};
    Vec3 position{0, 0, 0};
    float radius = 0.0f;
};
VoronoiOutputs voronoi_texture(Vec3 vector, const VoronoiInputs& in, const VoronoiSettings& settings);

// Wave Texture's Fac (its Color is the same in every channel).
struct WaveSettings {
    int type = 0;        // kWaveTypes
    int direction = 0;   // kWaveBandsDirections or kWaveRingsDirections, by type
    int profile = 0;     // kWaveProfiles
};
float wave_texture(Vec3 vector, float scale, float distortion, float detail, float detail_scale,
                   float detail_roughness, float phase, const WaveSettings& settings);

// Brick Texture: the brick's tint (0-1, its hash plus the bias) and the mortar's share at the point.
struct BrickSettings {
    float offset = 0.5f;
    int offset_frequency = 2;
    float squash = 1.0f;
    int squash_frequency = 2;
};
struct BrickValue {
    float tint, mortar;
};
BrickValue brick_texture(Vec3 p, float mortar_size, float mortar_smooth, float bias, float brick_width,
                         float row_height, const BrickSettings& settings);

// Cycles' random id of an object that is not an instance: hash_uint2(hash_string(name), 0), hash_string
// running i = 37 i + c over the name's chars (as Cycles reads them: signed, where char is).
uint32_t object_random_id(const char* name);

// Magic Texture's Color (its Fac is the colour's average) of `depth` 0 to 10.
Vec3 magic_texture(Vec3 vector, float scale, int depth, float distortion);

}  // namespace appm
