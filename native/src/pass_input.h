// What the per-pixel steps of a pass (camera paths, direct light) read.
#pragma once
#include <cstdint>

#include "camera.h"
#include "sampler.h"
#include "scene.h"
#include "settings.h"

namespace appm {

struct PassInput {
    const Scene& scene;
    const Camera& camera;
    const Settings& settings;
    const Methods& methods;  // settings, parsed
    uint64_t pass_index;
};

// The sample sequence of full-frame pixel (fx, fy) in one stream (camera,
// direct light, final gather: each its own stream_seed), at this pass: one
// sequence per pixel, indexed by pass, so that its samples are stratified over passes.
inline SampleStream pixel_samples(uint64_t stream_seed, const PassInput& in, int fx, int fy) {
    return SampleStream(stream_seed ^ mix64((static_cast<uint64_t>(fy) << 32) | static_cast<uint32_t>(fx)),
                        in.pass_index);
}

// The camera's sequence of a pixel. Its first point (next5) is the ray's
// jitter and the first light sample where the ray lands: the direct-light step draws it again.
inline SampleStream camera_samples(const PassInput& in, int fx, int fy) {
    return pixel_samples(mix64(in.settings.seed * 2 + 1), in, fx, fy);
}

}  // namespace appm
