#include "disk_coverage.h"

#include <algorithm>
#include <cmath>

namespace appm {

namespace {

// Photons count at a visible point only from a surface facing its way
// (renderer.cpp's kNormalAgreement): a probe's surface must too.
constexpr float kProbeNormalAgreement = 0.7f;
// A probe looks for the surface within this share of the radius of the
// tangent plane, above and below: curved surfaces fall away from it by
// d^2 / (2 rho), well inside for radii of curvature above 2.5 radii.
constexpr float kProbeHeight = 0.2f;

// Probe points: a Vogel spiral (equal-area radii, the golden angle between
// neighbours), so that no edge direction is favoured, turned by the caller's
// angle so that neighbouring pixels' patterns differ.
constexpr float kGoldenAngle = 2.39996323f;

}  // namespace

DiskCoverage disk_coverage(const Scene& scene, Vec3 position, Vec3 normal, float radius, KernelKind kernel,
                           float rotation, uint64_t& rays) {
    const Frame frame(normal);
    const float offset = scene.ray_offset(position);
    const float height = std::max(kProbeHeight * radius, 4 * offset);
    const Vec3 lifted = position + normal * height;
    const double radius2 = static_cast<double>(radius) * radius;
    const double probe_area = kPiD * radius2 / kCoverageProbes;
    double covered = 0, total = 0, covered_bias = 0;
    for (int k = 0; k < kCoverageProbes; ++k) {
        const float rho = std::sqrt((k + 0.5f) / kCoverageProbes);  // each probe stands for an equal area
        const KernelWeight kernel_weight = evaluate_kernel(kernel, static_cast<double>(rho * rho) * radius2, radius2);
        const double weight = kernel_weight.value;
        const float phi = rotation + kGoldenAngle * k;
        const Vec3 along = frame.t * std::cos(phi) + frame.b * std::sin(phi);
        const float distance = rho * radius;
        total += weight;
        // A wall between the point and the probe (a concave corner): no photon lands there on this side.
        ++rays;
        if (scene.occluded(lifted, along, distance, kGeometryRay)) continue;
        // The surface under the probe, facing the same way (none beyond a convex edge).
        const Vec3 probe = lifted + along * distance;
        ++rays;
        RayHit hit = scene.intersect(probe, -normal, 2.0f * height, kGeometryRay);
        if (!hit.hit()) continue;
        SurfacePoint sp = scene.surface_point(hit, -normal);
        if (dot(sp.facing_normal, normal) >= kProbeNormalAgreement) {
            covered += weight;
            covered_bias += kernel_weight.bias * probe_area;
        }
    }
    // (The equal-area radii make the bias weights of all probes sum to 0 exactly, as over the whole disk.)
    if (!(total > 0)) return {};
    return {static_cast<float>(covered / total), static_cast<float>(covered_bias)};
}

}  // namespace appm
