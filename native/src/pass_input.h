// What the per-pixel steps of a pass (camera paths, direct light) read.
#pragma once
#include <cstdint>

#include "camera.h"
#include "scene.h"
#include "settings.h"

namespace appm {

struct PassInput {
    const Scene& scene;
    const Camera& camera;
    const Settings& settings;
    uint64_t pass_index;
};

}  // namespace appm
