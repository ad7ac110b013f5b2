// Step 1 of a pass: one jittered camera path per pixel, through mirrors,
// glass and sharp glossy lobes, to the point where it gathers photons (the
// pixel's visible point for this pass).
#pragma once
#include <cstdint>
#include <vector>

#include "pass_input.h"
#include "progressive_statistics.h"

namespace appm {

// Where a path that looks for a gathering point starts.
struct PathStart {
    Vec3 origin, direction;  // origin already off any surface
    float t_far;
    Vec3 throughput;
    float path_length;  // distance from the camera so far (the automatic radius reads it)
    // A camera path counts the light it meets along the way (emitters, and
    // the direct light of the lobes it continues through) into vp.emission;
    // a final-gather path leaves that to the caustic photons.
    bool from_camera;
    RayKind kind;  // of its first ray: camera, or the lobe a final-gather ray left by (diffuse)
};

// Follows a path through mirrors, glass and sharp glossy lobes to the first
// point that gathers (vp.valid, its weight the path's throughput over the
// choices' probabilities), adding the light it counts to vp.emission; leaves
// vp.radius2 to the caller. Returns the path's length from the camera.
float follow_to_gather_point(const PassInput& in, PathStart start, SampleStream& samples, VisiblePoint& vp,
                             uint64_t& rays);

// Fills points[block.local(row, column)] for the pixels of the block. `pixels`
// supplies the current radius (0 = not yet set, then the automatic radius comes
// from the footprint).
void trace_camera_rows(const PassInput& in, const std::vector<PixelStatistics>& pixels, VisiblePoint* points,
                       const RowBlock& block, uint64_t& rays);

}  // namespace appm
