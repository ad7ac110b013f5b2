// Final gathering (Settings::indirect_light 'FINAL_GATHER', with sampled
// direct light): the indirect light at a visible point x is read one bounce
// further, where white noise that a denoiser removes replaces the photon
// map's blotches.
//
// Each pass, each visible point sends one ray by its gathering lobes'
// BSDF, through mirrors, glass and sharp glossy lobes (as camera paths go),
// to a gathering point y. The light leaving y towards x is y's own sampled
// direct light plus this pass's photons around y, within a radius that is
// the same for every pixel and shrinks by pass as in Knaus and Zwicker's
// probabilistic PPM (2011): r_{i+1}^2 = r_i^2 (i + a) / (i + 1), a = 2/3.
// x's own gather then takes only the caustic photons (every bounce since the
// emitter through a lobe camera paths continue through), so that each light
// path is counted once: its last bounce on a gathering lobe before x is y,
// or it has none and is a caustic. The emitters that the final-gather path
// meets, and the direct light of the sharp lobes on its way, are such
// caustics too: the path leaves them out.
//
// The result of a pass is the pixel's: it joins the sampled direct light
// (averaged over passes); the adaptive alpha acts on the caustic photons.
#pragma once
#include <cstdint>
#include <vector>

#include "pass_input.h"
#include "progressive_statistics.h"

namespace appm {

// The first pass's final-gather radius is this multiple of the median
// visible point's starting radius. Measured on the diffuse Cornell box at
// 256^2, 20 s (denoised RMSE, one run each, load 1.7-2.4): 1.4 and 2 alike
// (0.0035), 1 8% and 3 13% worse (bias, and fewer passes: the gather's
// cost grows with the photons it meets).
constexpr double kFinalGatherRadiusScale = 2.0;
// The shrinking of the radius over passes (Knaus and Zwicker's alpha).
constexpr double kFinalGatherAlpha = 2.0 / 3.0;

// Sets gather_points[block.local(row, column)] for the block's visible points
// (points, stored the same way): the gathering point its final-gather ray found
// (valid, weight = the pixel's throughput to it; emission = its direct light
// where the path split there; direct = its direct light otherwise, unless
// !with_direct_light: a second sweep of the pass that needs only the point), or an
// invalid one.
void trace_final_gather_rows(const PassInput& in, const VisiblePoint* points, VisiblePoint* gather_points,
                             const RowBlock& block, bool with_direct_light, uint64_t& rays);

}  // namespace appm
