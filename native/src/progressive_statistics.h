// Per-pixel progressive statistics (SPPM) and the adaptive alpha of Fu and
// Jensen: alpha = 1 / (1 + exp(beta (s - mu))), s = |grad L| / L,
// mu = 90th percentile of s over the pixels that have photons. The default
// argument is the scale-free beta (s / mu - 1) (GradientScale::Relative).
// s enters the sigmoid only by as much as |grad L| exceeds gradient_sigmas
// standard errors of its own estimate (significant_gradient); mu is the
// percentile of the raw s.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "settings.h"
#include "vec3.h"

namespace appm {

// What a pixel keeps across passes, in float32: rounding each pass's sum to
// float moves the photon estimate and the error estimate's variance by at most
// 1e-5 and 3e-4 of themselves after 10,000 passes, far below their own noise
// (measure.float32_sums, docs/engine-state.md); the camera part is a mean (see
// camera). The update computes in double.
struct PixelStatistics {
    float radius2 = 0;           // R^2; 0 until the pixel's first visible point
    float photon_count = 0;      // N, the accumulated (alpha-weighted) photon count
    float flux[3] = {0, 0, 0};   // S_L: sum over passes of w_p K_{R_i}(d_p), RGB
    float gradient[3] = {0, 0, 0};  // S_G: sum over passes of lum(w_p) grad K_{R_i}(d_p)
    // emission seen along the camera paths and sampled direct light (final gathering's too): their
    // mean over the pixel's passes, kept as a mean rather than a sum so that a value that is the
    // same every pass (the world seen directly, a sun on a plane) stays exact in float32 (a float
    // sum of it drifts by 1e-4 after 10,000 passes, always the same way)
    float camera[3] = {0, 0, 0};
    // sum over passes of |g_i|^2, g_i = that pass's gathered gradient: with
    // gathered_passes, the sample variance of the passes' gradients, i.e. the
    // noise of S_G (Settings::gradient_sigmas)
    float gradient_square = 0;
    float alpha = 0;              // the alpha of the last update (for the alpha map)
    float s = -1;                 // the relative gradient of the last update (-1: none yet; the s map shows 0)
    // The share of the gather kernel on surface photons can land on
    // (disk_coverage.h, sampled direct light only): the running mean of the
    // coverage_probes probes of this pixel's visible points so far.
    float coverage = 1;
    float coverage_bias = 0;      // the same running mean of the probes' DiskCoverage::bias_share
    uint32_t coverage_probes = 0;
    uint32_t covered_passes = 0;  // passes that count towards alpha (VisiblePoint::covered)
    uint32_t gathered_passes = 0; // passes with a visible point (photons gathered, possibly none)
    // Stopped by Settings::tile_stop_threshold: the passes and the photons
    // emitted when it stopped, which its sums are over (0: it still renders).
    uint32_t stopped_after = 0;
    float stopped_photons = 0;  // (float: 1e-7 of the photons, a stop's normalisation)
};

// For the error estimate (error_estimate.h), per pixel, luminance, kept only
// with Settings::error_estimate: pass i's own estimate of the pixel is
// c_i = d_i + q_i, d_i its camera part (emission, sampled direct light, final
// gathering: from the pixel's own sample stream) and q_i its photon part; b_i
// is its kernel bias estimate (kernels.h). Per block size kErrorBlocks[l], for
// q and for d: the sum of the current, incomplete block, and the sum over the
// complete blocks of (their mean)^2; and the sum of d_i^2 (blocks of 1).
struct ErrorSums {
    float photon_block[2] = {0, 0};
    float photon_block_square[2] = {0, 0};
    float camera_block[2] = {0, 0};
    float camera_block_square[2] = {0, 0};
    float camera_square = 0;
    float bias = 0;         // sum of b_i
    float bias_square = 0;  // sum of b_i^2
};
static_assert(sizeof(ErrorSums) == 44, "ErrorSums is counted in state_bytes_per_pixel");

// The passes a pixel's sums are over, `passes` having run.
inline uint64_t passes_of(const PixelStatistics& p, uint64_t passes) {
    return p.stopped_after ? p.stopped_after : passes;
}

// The error estimate takes the passes in blocks of these sizes (error_estimate.h).
constexpr uint32_t kErrorBlocks[2] = {4, 16};

struct Material;

// This pass's camera path end: the first point where it gathers photons
// (a diffuse or rough glossy lobe), if any.
struct VisiblePoint {
    Vec3 position;
    Vec3 normal;          // facing the camera path
    Vec3 shading_normal;  // interpolated normal, same side (the cosine of sampled direct light)
    Vec3 weight;          // path throughput over the probability of gathering here; Lambert: times colour / pi
    Vec3 outgoing;        // towards the camera along the path (the BSDF's view direction)
    // The material whose lobes `lobes` (a mask) gather here; null: only
    // Lambert lobes, whose constant BSDF is folded into weight.
    const Material* material = nullptr;
    uint32_t lobes = 0;
    Vec3 color;           // the material's colour texture here (its textured lobes read it)
    float mix = 0;        // the material's mix texture here (a textured Mix Shader's lobes read it)
    float roughness = 0;  // the material's roughness texture here (its lobes of textured roughness read it)
    Vec3 emission;        // emission picked up along the path in this pass
    Vec3 direct;          // sampled direct light reflected towards the camera, this pass
    double radius2 = 0;   // gather radius of this pass, squared
    bool valid = false;   // a gathering point was found
    bool direct_done = false;  // its direct light is already in `emission` (the camera pass took it)
    bool covered = false; // counts towards alpha: the camera ray hit geometry (or the film is opaque), not a holdout
    bool mapped_normal = false;  // shading_normal comes from a normal map (photons are weighed by it)
};

// What one pass brought a pixel, gathered tile by tile (and photon batch by
// batch): update_statistics applies the whole pass at once, so that a cancelled
// pass leaves the pixels as they were. The visible points themselves live only
// while their tile is worked on.
struct PassSums {
    float flux[3] = {0, 0, 0};      // sum w_p K(d_p), times the visible point's weight (the coverage's division comes in the update)
    float gradient[3] = {0, 0, 0};  // sum lum(w_p) grad K(d_p), weight included
    float bias = 0;                 // sum lum(w_p) bias(d_p) (KernelWeight::bias), weight included
    uint32_t photons = 0;           // M
    // the light that does not depend on the radius: emission along the camera path and sampled
    // direct light (with final gathering, also its point's; its photons come in the update)
    float camera[3] = {0, 0, 0};
    uint8_t valid = 0;    // the pass found a visible point (VisiblePoint::valid)
    uint8_t covered = 0;  // VisiblePoint::covered
    uint8_t radius_set = 0;  // the pass set the pixel's first radius (taken back if it is cancelled)
};
static_assert(sizeof(PassSums) == 48, "PassSums is counted in state_bytes_per_pixel");
static_assert(sizeof(PixelStatistics) == 84, "PixelStatistics is counted in state_bytes_per_pixel");

// The alpha settings, as the statistics update reads them (from Settings).
struct AlphaRule {
    bool adaptive;
    double beta;
    double fixed_alpha;
    double alpha_min, alpha_max;
    GradientScale scale;
    double gradient_sigmas = 0;  // s counts only above this many standard errors of S_G (0: raw s)
};

// 1 / (1 + exp(z)) without overflow for any z, then clamped; z from the rule's
// scale (see GradientScale). beta 0 gives exactly 1/2 before the clamp.
double sigmoid_alpha(double beta, double s, double mu, double alpha_min, double alpha_max,
                     GradientScale scale = GradientScale::Paper);

// The q-quantile (nearest rank) of values; reorders them. Empty: 0.
double percentile(std::vector<double>& values, double q);

struct UpdateSummary {
    double mu = 0;
    double mean_alpha = 0;  // over the pixels updated this pass
    uint32_t updated_pixels = 0;
};

// How the pass's sums are read (update_statistics).
struct PassScale {
    uint64_t pass_index;       // this pass's number from 0
    uint64_t photons_emitted;  // its emitted photons: its own estimate of a pixel is its gathered flux over them
    // Sampled direct light: the photon sums are divided by the pixel's disk coverage (disk_coverage.h).
    bool divide_by_coverage;
    // Final gathering: RGB per pixel, the photons its final-gather point gathered, times that
    // point's weight (added to the camera part over photons_emitted); null: none.
    const float* final_gather_flux;
};

// Adds the pass to the statistics and shrinks the radii:
//   N' = N + alpha M,  R'^2 = R^2 (N + alpha M) / (N + M).
// Pixels with no photons this pass, or no photon energy ever (S_L = 0), keep
// their radius and count and are left out of the percentile.
// errors: the pixels' error sums, or empty (Settings::error_estimate off).
UpdateSummary update_statistics(std::vector<PixelStatistics>& pixels, std::vector<ErrorSums>& errors,
                                const std::vector<PassSums>& pass, const AlphaRule& rule, const PassScale& scale);

// The relative gradient s of a pixel (scaled by R when dimensionless), or -1
// where it is undefined (no photon energy yet).
double relative_gradient(const PixelStatistics& p, bool dimensionless);

// The standard error of |S_G| from the spread of the passes' gradients:
// sqrt(n / (n - 1) (sum |g_i|^2 - |S_G|^2 / n)), the square root of the trace of
// the covariance of S_G (independent passes). With fewer than two passes the
// spread is unknown and the whole |S_G| is taken as noise.
double gradient_standard_error(const PixelStatistics& p);

// The significant part of s: (|S_G| - sigmas * standard error)^+ / S_L, the
// same scale as relative_gradient (sigmas 0: relative_gradient itself). A
// gradient that is mostly the estimate's own noise counts as none.
double significant_gradient(const PixelStatistics& p, bool dimensionless, double sigmas);

}  // namespace appm
