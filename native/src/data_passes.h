// Blender's data passes (Depth, Position, Normal, Object Index, Material
// Index, Mist) and the Emission and Environment light passes, as Cycles
// writes them. Like the denoiser's guides, they come from camera paths of
// their own, taken once after the last pass, so no pass and no per-pixel
// state pays for them. Each path goes straight through transparency (alpha
// cutouts and Transparent BSDFs) weighted by what it lets through, as
// Cycles' transparent bounces do.
#pragma once
#include <cstdint>

#include "pass_input.h"

namespace appm {

// World > Mist Pass: start and depth in world units, falloff the exponent
// (Quadratic 2, Linear 1, Inverse Quadratic 0.5).
struct MistSettings {
    float start = 5, depth = 25, falloff = 2;
};

// The passes to write, each (height, width, channels) with row 0 at the top
// unless bottom_up; a null pointer is a pass not asked for.
struct DataPassRequest {
    int samples = 16;  // camera paths per pixel (the first passes' jitters)
    bool bottom_up = false;
    // View Layer > Passes > Alpha Threshold: the first surface at least this
    // opaque writes Depth, Position, the indices and Normal. A less opaque one
    // writes Depth, Position and the indices where Cycles' camera ray would
    // scatter off it (picking a closure by its sample weight: the others'
    // albedo against the transparency).
    float alpha_threshold = 0.5f;
    MistSettings mist_settings;
    float* depth = nullptr;           // 1: along the view axis; 1e10 where no surface is met
    float* position = nullptr;        // 3: world space
    float* normal = nullptr;          // 3: world-space shading normal facing the camera, mean over the paths
    float* object_index = nullptr;    // 1
    float* material_index = nullptr;  // 1
    float* mist = nullptr;            // 1: 0 up to start, 1 from start + depth and on the world
    float* emission = nullptr;        // 3: emission seen straight from the camera
    float* environment = nullptr;     // 3: the world seen straight from the camera (even on a transparent film)
    // Cryptomatte's Object, Material and Asset layers (CryptomatteLayer order): each (height, width,
    // 2 * levels), the pixel's `levels` most covering ids as (id, coverage) pairs, most first.
    int cryptomatte_levels = 6;
    float* cryptomatte[kCryptomatteLayers] = {nullptr, nullptr, nullptr};
};

// Fills rows [row_begin, row_end) of the crop window. Depth, Position and the
// indices are the first path's, as Cycles writes them at its first sample
// (so edges keep whole values); the others are means over the paths. An id's
// Cryptomatte coverage is the share of the paths' weight its surfaces take
// (the world takes none), as Cycles' matte weight.
void trace_data_pass_rows(const PassInput& in, const DataPassRequest& request, int row_begin, int row_end);

}  // namespace appm
