// Step 1 of a pass: one jittered camera path per pixel, through mirrors and
// glass, to its first diffuse point (the pixel's visible point for this pass).
#pragma once
#include <cstdint>
#include <vector>

#include "camera.h"
#include "progressive_statistics.h"
#include "scene.h"
#include "settings.h"

namespace appm {

struct CameraPassInput {
    const Scene& scene;
    const Camera& camera;
    const Settings& settings;
    uint64_t pass_index;
};

// Fills points[row * width + column] for the pixels of rows [row_begin, row_end)
// of the crop window. `pixels` supplies the current radius (0 = not yet set,
// then the automatic radius comes from the footprint).
void trace_camera_rows(const CameraPassInput& in, const std::vector<PixelStatistics>& pixels,
                       std::vector<VisiblePoint>& points, int row_begin, int row_end, uint64_t& rays);

}  // namespace appm
