// Per-pixel progressive statistics (SPPM) and the adaptive alpha of Fu and
// Jensen: alpha = 1 / (1 + exp(beta (s - mu))), s = |grad L| / L,
// mu = 90th percentile of s over the pixels that have photons. The default
// argument is the scale-free beta (s / mu - 1) (GradientScale::Relative).
// s enters the sigmoid only by as much as |grad L| exceeds gradient_sigmas
// standard errors of its own estimate (significant_gradient); mu is the
// percentile of the raw s.
//
// A pixel is updated as soon as its tile has gathered the pass (update_pixel),
// so that what a pass gathers lives only per tile. mu, the percentile over
// every pixel, is known only once the last tile is done: alpha therefore uses
// the previous pass's mu. The first pass has none; its pixels keep their
// photon count M and wait for the pass's own mu (finish_waiting_update),
// which is exact there since N = 0: N' = alpha M and R'^2 = alpha R^2 need
// nothing else.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "settings.h"
#include "vec3.h"

namespace appm {

// The passes a render can hold: float32 counts (N, the running means) are exact up to 2^24, and
// the pixel's count of covered passes is 24 bits.
constexpr uint64_t kMaxPasses = (1u << 24) - 1;

// What a pixel keeps across passes, 64 bytes, in float32: rounding each pass's sum to
// float moves the photon estimate and the error estimate's variance by at most
// 1e-5 and 3e-4 of themselves after 10,000 passes, far below their own noise
// (measure.float32_sums, docs/engine-state.md); the camera part is a mean (see
// camera). The update computes in double.
struct PixelStatistics {
    float radius2 = 0;           // R^2; 0 until the pixel's first visible point
    // N, the accumulated (alpha-weighted) photon count; while waits_for_mu, the first pass's M.
    float photon_count = 0;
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
    float s = -1;                 // the relative gradient of the last update (-1: none yet; the s map shows 0)
    // The share of the gather kernel on surface photons can land on
    // (disk_coverage.h, sampled direct light only): the running mean of the
    // coverage_probes probes of this pixel's visible points so far, and the same mean of the
    // probes' DiskCoverage::bias_share, in 16 bits each (coverage(), coverage_bias()).
    uint16_t coverage_bits = kCoverageOne;
    int16_t coverage_bias_bits = 0;
    uint32_t covered_passes : 24;  // passes that count towards alpha (VisiblePoint::covered)
    // Probes so far; past 63 it steps back by 8, which keeps the count above the running mean's
    // memory and the probe pattern's turn (an eighth, kCoverageTurn) as they were.
    uint32_t coverage_probes : 6;
    uint32_t waits_for_mu : 1;     // the first pass's update waits for its mu (photon_count holds M)
    uint32_t stopped : 1;          // its tile stopped (Settings::tile_stop_threshold; ErrorSums has when)
    uint32_t gathered_passes = 0;  // passes with a visible point (photons gathered, possibly none)

    PixelStatistics() : covered_passes(0), coverage_probes(0), waits_for_mu(0), stopped(0) {}

    static constexpr uint16_t kCoverageOne = 65535;  // coverage in [0, 1], 1/65535 a step
    static constexpr float kBiasShareStep = 1.0f / 32767.0f;  // bias_share lies in [-1, 1] (kernels.h)
    float coverage() const { return coverage_bits / static_cast<float>(kCoverageOne); }
    float coverage_bias() const { return coverage_bias_bits * kBiasShareStep; }
    void set_coverage(float share) {
        coverage_bits = static_cast<uint16_t>(std::lround(std::clamp(share, 0.0f, 1.0f) * kCoverageOne));
    }
    void set_coverage_bias(float share) {
        coverage_bias_bits = static_cast<int16_t>(std::lround(std::clamp(share, -1.0f, 1.0f) / kBiasShareStep));
    }
    void count_probe() { coverage_probes = coverage_probes == 63 ? 56 : coverage_probes + 1; }
};
static_assert(sizeof(PixelStatistics) == 64, "PixelStatistics is counted in state_bytes_per_pixel");

// The error estimate takes the passes in blocks of these sizes (error_estimate.h).
constexpr int kErrorBlockSizes = 3;
constexpr uint32_t kErrorBlocks[kErrorBlockSizes] = {2, 4, 16};

// For the error estimate (error_estimate.h), per pixel, luminance, kept only
// with Settings::error_estimate: pass i's own estimate of the pixel is
// c_i = d_i + q_i, d_i its camera part (emission, sampled direct light, final
// gathering: from the pixel's own sample stream) and q_i its photon part; b_i
// is its kernel bias estimate (kernels.h). Per block size kErrorBlocks[l], for
// q and for d: the sum of the current, incomplete block, and the sum over the
// complete blocks of (their mean)^2; and the sums of d_i^2 and q_i^2 (blocks of 1).
struct ErrorSums {
    float photon_block[kErrorBlockSizes] = {0, 0, 0};
    float photon_block_square[kErrorBlockSizes] = {0, 0, 0};
    float camera_block[kErrorBlockSizes] = {0, 0, 0};
    float camera_block_square[kErrorBlockSizes] = {0, 0, 0};
    float camera_square = 0;
    float photon_square = 0;  // sum of q_i^2 (blocks of 1: the estimate's passes 2 and 3)
    float bias = 0;         // sum of b_i
    float bias_square = 0;  // sum of b_i^2
    // Stopped by Settings::tile_stop_threshold (which needs the error estimate): the passes and the
    // photons emitted when it stopped, which its sums are over (0: it still renders).
    uint32_t stopped_after = 0;
    float stopped_photons = 0;  // (float: 1e-7 of the photons, a stop's normalisation)
};
static_assert(sizeof(ErrorSums) == 72, "ErrorSums is counted in state_bytes_per_pixel");

// The passes a pixel's sums are over, `passes` having run (its error sums say when it stopped).
inline uint64_t passes_of(const ErrorSums& e, uint64_t passes) {
    return e.stopped_after ? e.stopped_after : passes;
}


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

// What one pass brought a pixel, gathered photon batch by photon batch: a pass of one batch
// keeps them per tile (the tile's pixels are updated when it is done), one of several per pixel
// (Renderer::keeps_pass_sums), so that a cancelled pass leaves the pixels as they were.
struct PassSums {
    float flux[3] = {0, 0, 0};      // sum w_p K(d_p), times the visible point's weight (the coverage's division comes in the update)
    float gradient[3] = {0, 0, 0};  // sum lum(w_p) grad K(d_p), weight included
    float bias = 0;                 // sum lum(w_p) bias(d_p) (KernelWeight::bias), weight included
    uint32_t photons = 0;           // M
    // the light that does not depend on the radius: emission along the camera path and sampled
    // direct light (with final gathering, also its point's; its photons come in the update)
    float camera[3] = {0, 0, 0};
    // final gathering: the photons its final-gather point gathered, times that point's weight
    // (added to the camera part over the photons emitted)
    float final_gather[3] = {0, 0, 0};
    uint8_t valid = 0;    // the pass found a visible point (VisiblePoint::valid)
    uint8_t covered = 0;  // VisiblePoint::covered
    uint8_t radius_set = 0;  // the pass set the pixel's first radius (taken back if it is cancelled)
};
static_assert(sizeof(PassSums) == 60, "PassSums is counted in state_bytes_per_pixel and tile_buffer_bytes");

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

// The q-quantile (nearest rank) of value(i) over the i in [0, n) whose value is not negative
// (the others are left out); 0 if there is none, and `counted` says how many there were. Exact,
// and in 64K counters rather than a copy of the values: a radix select on the bits of the
// floats, which order as their bit patterns when not negative (two passes of 16 bits each, after
// one that counts).
template <typename Value>
float quantile_of(size_t n, Value&& value, double q, size_t* counted = nullptr) {
    std::vector<uint32_t> histogram(1u << 16);
    auto bits_of = [](float v) {  // (-0 as +0, which it equals)
        uint32_t b;
        std::memcpy(&b, &v, sizeof b);
        return v == 0 ? 0u : b;
    };
    size_t m = 0;
    for (size_t i = 0; i < n; ++i) {
        const float v = value(i);
        if (v >= 0) ++histogram[bits_of(v) >> 16], ++m;
    }
    if (counted) *counted = m;
    if (m == 0) return 0.0f;
    const size_t rank = static_cast<size_t>(std::ceil(q * static_cast<double>(m)));
    size_t index = rank == 0 ? 0 : std::min(rank - 1, m - 1);  // into the sorted values
    auto select = [&](size_t& index) {  // the bin holding the index-th value, and the index within it
        uint32_t bin = 0;
        while (index >= histogram[bin]) index -= histogram[bin++];
        return bin;
    };
    const uint32_t high = select(index);
    std::fill(histogram.begin(), histogram.end(), 0u);
    for (size_t i = 0; i < n; ++i) {
        const float v = value(i);
        const uint32_t bits = bits_of(v);
        if (v >= 0 && bits >> 16 == high) ++histogram[bits & 0xffffu];
    }
    const uint32_t low = select(index);
    const uint32_t bits = high << 16 | low;
    float result;
    std::memcpy(&result, &bits, sizeof result);
    return result;
}

// How the pass's sums are read (update_pixel).
struct PassScale {
    uint64_t pass_index;       // this pass's number from 0
    uint64_t photons_emitted;  // its emitted photons: its own estimate of a pixel is its gathered flux over them
    // Sampled direct light: the photon sums are divided by the pixel's disk coverage (disk_coverage.h).
    bool divide_by_coverage;
};

// The mu the pass's alpha uses: the previous pass's, or none yet (the first pass waits for its own).
struct PassMu {
    bool known = false;
    double value = 0;
};

// What the updates of a block of pixels found: their count and the sum of their alphas
// (summed block by block in a fixed order, so that the mean is the same for any thread count).
struct UpdateTally {
    double alpha_sum = 0;
    uint32_t updated = 0;
};

// Adds the pass r to the pixel (e: its error sums, or null without Settings::error_estimate)
// and shrinks its radius:
//   N' = N + alpha M,  R'^2 = R^2 (N + alpha M) / (N + M),
// alpha by the rule from the pixel's s and mu. A pixel with no photons this pass, or no photon
// energy ever (S_L = 0), keeps its radius and count. Without a known mu the pixel keeps M
// (waits_for_mu) for finish_waiting_update.
void update_pixel(PixelStatistics& p, ErrorSums* e, const PassSums& r, const AlphaRule& rule, const PassScale& scale,
                  const PassMu& mu, UpdateTally& tally);

// The first pass's alpha, once its mu is known: N' = alpha M, R'^2 = alpha R^2.
void finish_waiting_update(PixelStatistics& p, const AlphaRule& rule, double mu, UpdateTally& tally);

// The pass's mu: the 90th percentile of s over the pixels that have photon energy (of the raw s:
// the significance test moves pixels below mu, not mu itself); `any`: whether there were any.
double pass_mu(const std::vector<PixelStatistics>& pixels, bool& any);

// The alpha map: for a pixel the last pass updated, the alpha it shrank by, given the mu that
// pass used; for one it did not (no photons this pass), the alpha its s and that mu would give;
// 0 for a pixel never updated.
double alpha_of(const PixelStatistics& p, const AlphaRule& rule, double mu);

// The relative gradient s of a pixel (scaled by R when dimensionless), or -1
// where it is undefined (no photon energy yet).
double relative_gradient(const PixelStatistics& p, bool dimensionless);

// The standard error of |S_G| from the spread of the passes' gradients:
// sqrt(n / (n - 1) (sum |g_i|^2 - |S_G|^2 / n)), the square root of the trace of
// the covariance of S_G (independent passes). With fewer than two passes the
// spread is unknown and the whole |S_G| is taken as noise.
double gradient_standard_error(const PixelStatistics& p);

// The significant part of the pixel's s (relative_gradient): (|S_G| - sigmas * standard error)^+ / S_L,
// the same scale (sigmas 0: s itself). A gradient that is mostly the estimate's own noise counts as none.
double significant_gradient(const PixelStatistics& p, double s, double sigmas);

}  // namespace appm
