// The share of a visible point's gather kernel that lies on surfaces photons
// can land on and count there (its own surface or one continuing it, facing
// the same way): 1 on an open surface, about 1/2 along an edge or a wall's
// foot, 1/4 in a corner. The photon density estimate divides by the kernel's
// whole mass, so near edges and corners it reads low by this share (the
// furnace's dark edges, issue 18); dividing a pass's gathered flux by it
// removes that bias. Measured by probing the geometry at fixed points of the
// disk, weighted by the kernel.
#pragma once

#include "kernels.h"
#include "scene.h"

namespace appm {

// The least share divided by: a sliver of surface (a thin rim) would otherwise
// multiply its few photons' noise without bound.
constexpr float kMinimumCoverage = 0.25f;

// Probe points per call (the cost: up to two rays each); the caller averages calls
// with the pattern turned by kCoverageTurn each time.
constexpr int kCoverageProbes = 8;
constexpr float kCoverageTurn = 0.785398163f;  // an eighth of a turn

struct DiskCoverage {
    float share = 1;  // the kernel-weighted share of the disk that is covered
    // The integral over the covered part of the kernel's bias weight
    // (KernelWeight::bias): what the bias estimate of a uniform field of
    // radiance 1 reads there. 0 on a whole disk, whose bias weights balance;
    // not on a cut one (error_estimate.h takes it out).
    float bias_share = 0;
};

// The coverage of the disk of `radius` about `position`, in the plane of
// `normal` (facing the camera path): its points that have a surface photons
// would be gathered from, not behind a wall that cuts the disk, and not beyond
// an edge where the surface ends.
// `rotation` (radians) turns the pattern of probe points.
// Adds the rays it traces to `rays`.
DiskCoverage disk_coverage(const Scene& scene, Vec3 position, Vec3 normal, float radius, KernelKind kernel,
                           float rotation, uint64_t& rays);

}  // namespace appm
