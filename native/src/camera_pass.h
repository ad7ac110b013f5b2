// Step 1 of a pass: one jittered camera path per pixel, through mirrors,
// glass and sharp glossy lobes, to the point where it gathers photons (the
// pixel's visible point for this pass).
#pragma once
#include <cstdint>
#include <vector>

#include "pass_input.h"
#include "progressive_statistics.h"

namespace appm {

// Fills points[row * width + column] for the pixels of rows [row_begin, row_end)
// of the crop window. `pixels` supplies the current radius (0 = not yet set,
// then the automatic radius comes from the footprint).
void trace_camera_rows(const PassInput& in, const std::vector<PixelStatistics>& pixels,
                       std::vector<VisiblePoint>& points, int row_begin, int row_end, uint64_t& rays);

}  // namespace appm
