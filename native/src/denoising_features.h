// The denoiser's guides: per pixel, the albedo and the camera-space normal
// of the first surface that is not mirror-like, found through mirrors and
// glass, as Cycles writes its "Denoising Albedo" and "Denoising Normal"
// passes (Blender 4.2-5.0). They come from their own camera paths, taken
// once when asked for, so that no pass and no per-pixel state pays for them.
#pragma once
#include <cstdint>

#include "pass_input.h"

namespace appm {

// Fills rows [row_begin, row_end) of the crop window: albedo and normal are
// (height, width, 3), row 0 at the top unless bottom_up, each the mean over
// `samples` jittered paths per pixel (the jitters of the first passes' camera
// paths), or over `varying_samples` where those paths disagree (an edge, glass
// or a mirror looked through: the guide is noisy only there; denoising_features.cpp).
// varying_samples <= samples: every pixel takes `samples`.
void trace_denoising_feature_rows(const PassInput& in, int samples, int varying_samples, float* albedo, float* normal,
                                  bool bottom_up, int row_begin, int row_end);

}  // namespace appm
