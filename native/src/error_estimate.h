// The per-pixel error of the image, bias included (Hachisuka, Jarosz and
// Jensen 2010; shared/ALGORITHM.md section 10), from the statistics each
// pixel keeps (PixelStatistics, luminance): of pass i's own estimate c_i of
// the pixel, and of its kernel bias estimate b_i. After n passes the pixel is
// L = mean of the c_i (the photon part weighted by each pass's photons, which
// are equal unless a pass was finished early or probed for photons: probes
// come before any photon is gathered, so their photon part is 0 but for the
// pass that ends them; photon_allocation.h), and with the passes in
// k = n / b complete blocks of b passes, of means m_j:
//
//   photon part  V_q = b / n * sum_j (m_j - m)^2 / (k - 1)   (of the q_i; camera part V_d below)
//   bias         B = mean of the b_i
//   bias noise   W = sum_i (b_i - B)^2 / (n (n - 1))
//   MSE          = V + max(B^2 - W, 0)
//
// V = V_q + V_d, the photon part's and the camera part's (c_i = q_i + d_i,
// progressive_statistics.h), taken apart because they converge differently.
// V_q: given the radius schedule the passes have their own variances (growing
// as the radius shrinks), and the variance of their mean is the mean of those
// over n. But the photons are one low-discrepancy (Sobol) sequence across
// passes, so consecutive passes fill each other's gaps and the mean converges
// faster than the passes' spread says. Blocks of passes are nearly free of
// it: measured against 6 independent seeds at 64 passes, the spread of single
// passes overestimated the standard deviation 1.7x in the caustic of the
// Cornell box with glass, blocks of 4 1.05x, of 16 1.02x (1.00 where the light
// is indirect). So V_q takes blocks of b = 16 from 4 such blocks (64 passes),
// before that of 4 from 2 blocks (8 passes), of 2 from 2 blocks (4
// passes), and single passes from 2: fewer blocks make a noisier estimate per pixel, not a biased one
// (and the image's, pooled over its pixels, stays steady). The drift of the blocks' means as
// their bias shrinks adds to the spread, so V_q errs high, not low.
// V_d: the camera part (emission, sampled direct light, final gathering) is
// each pixel's own Sobol sequence over its passes, and on a smooth field it
// converges faster than 1/n even in blocks of 16 (the default scene's cube:
// blocks of 16 overstated the standard deviation 1.58x at 64 passes, single
// passes 3.45x). Its variance is modelled as a power of the block size: the
// mean of blocks of b passes has a variance V_d(b) = (b / n) spread_b that
// falls as b^-delta from the iid 1/b, and the n passes are one block:
//
//   V_d = V_d(b_hi) (b_hi / n)^delta,
//   delta = ln(V_d(b_lo) / V_d(b_hi)) / ln(b_hi / b_lo), clamped to [0, 1],
//
// (b_lo, b_hi) = (4, 16) from 64 passes, (1, 4) from 8, (1, 2) from 4, with delta taken
// over 16x16 tiles of pixels (the sums of their V_d(b)) because one pixel's
// is too noisy. At passes 2 and 3 b_hi = 1, and delta, with no second size to measure
// it from, is taken as 1 (early Sobol points are stratified: error_estimate.cpp,
// tile_convergence). delta = 0 is independent passes; a smooth integrand under a
// scrambled Sobol sequence tends to 2 (variance 1/n^3), but the slope is not
// one power over block sizes: on a plane under an area light it is 1.52
// from 4 to 16 passes and 1.0 from 16 to 64, so the clamp at 1 (measured:
// unclamped, the estimate read 0.50 of the seeds' variance there).
// B^2 - W: B is itself an estimate, and E[B^2] = bias^2 + W; subtracting W
// keeps noise in the Laplacian from being read as bias.
// The kernel bias of final gathering's photons (at the points the gather rays
// reach) is not estimated.
#pragma once
#include <cstdint>
#include <functional>
#include <vector>

#include "progressive_statistics.h"

namespace appm {

struct PixelError {
    double variance = 0;       // V = V_q + V_d
    double bias = 0;           // B (signed: the estimate minus the truth)
    double bias_variance = 0;  // W
    double mse() const;        // V + max(B^2 - W, 0)
};

// The side, in pixels, of the tiles that the camera part's exponent is taken
// over and that Noise Threshold stops (Settings::tile_stop_threshold); a
// tile's pixels stop together, so they have the same passes.
constexpr int kErrorTile = 16;
// Tiles stop from this many passes on (the estimate exists from 2).
constexpr uint64_t kTileStopMinPasses = 16;

// Tile `index` (row by row of tiles) of a width x height image: pixels
// x0 <= x < x1, y0 <= y < y1.
struct ErrorTile {
    int x0, y0, x1, y1;
};
ErrorTile error_tile(int width, int height, size_t index);
size_t error_tile_count(int width, int height);

// The camera part's convergence exponent delta of a tile (its pixels' sums
// at two block sizes; at passes 2 and 3, with single passes only, kMaxDelta).
double tile_convergence(const std::vector<PixelStatistics>& pixels, const std::vector<ErrorSums>& errors, int width, const ErrorTile& tile,
                        uint64_t passes);

// The camera part's convergence exponent delta of each pixel (that of its
// tile), in pixel order: width x height pixels. `passes`: the passes run
// (a stopped pixel's own are passes_of).
std::vector<float> camera_convergence(const std::vector<PixelStatistics>& pixels, const std::vector<ErrorSums>& errors,
                                      int width, int height,
                                      uint64_t passes);

// `luminance`: the pixel's current luminance L; `passes`: the passes run;
// `delta`: its camera_convergence. n is passes_of(p, passes). Before two
// complete blocks the spread is unknown: the error is taken as L itself.
PixelError pixel_error(const PixelStatistics& p, const ErrorSums& sums, uint64_t passes, double luminance,
                       double delta);

// The estimated errors of a set of pixels that receive light (a visible
// point in some pass, luminance above 0), pooled: the sums of V and of
// B^2 - W (clamped once, not per pixel) and of the luminance.
struct PooledError {
    double variance = 0, bias_excess = 0, luminance = 0;
    uint64_t pixels = 0;
    // Adds pixel p if it receives light.
    void add(const PixelStatistics& p, const ErrorSums& sums, uint64_t passes, double luminance, double delta);
    double mse() const;  // the mean MSE (0 with no pixels)
};

// The image's relative error (issue 19's Noise Threshold): the RMSE of the
// estimated errors over the pixels that receive light (a visible point in
// some pass, luminance above 0) over those pixels' mean luminance. The mean
// MSE is the mean V plus the mean of B^2 - W, clamped once (not per pixel).
struct ImageError {
    double relative = 0;        // rmse / mean_luminance (0 when no pixel counts)
    double rmse = 0;            // sqrt(mean MSE)
    double mean_luminance = 0;
    double variance_share = 0;  // of the mean MSE, the part that is variance (the rest is bias)
    uint64_t pixels = 0;        // pixels counted
    bool estimated = false;     // the passes make two blocks: the spread is known (else each pixel's error is L)
};

// luminances[i]: pixel i's luminance (the image's); deltas: camera_convergence.
ImageError image_error(const std::vector<PixelStatistics>& pixels, const std::vector<ErrorSums>& errors,
                       const std::vector<double>& luminances,
                       const std::vector<float>& deltas, uint64_t passes);

// Noise Threshold per tile. The image is to reach an RMSE of T = threshold
// times the mean luminance of its pixels that receive light (the image's
// relative error, image_error). Tile i's pooled RMSE e_i falls as
// s_i / sqrt(n_i), s_i its noise per pass, and the image's MSE is the mean
// of the e_i^2 weighted by the tiles' shares w_i of those pixels. A pass
// costs its photons (global) and the pixels of the tiles still running.
// The plan of least cost that reaches T^2 gives the running tiles
// n_i = kappa s_i passes, none fewer than have run and none more than the
// render's last pass N (Lagrange: the marginal MSE per pixel-pass is equal
// among the tiles that stop before N): so quiet tiles stop early, noisy ones
// run to the end. Each pass, after the statistics, the plan (kappa, N) is
// made anew from the tiles' current s_j, N searched from the first end that
// can reach T (every running tile to the end) to three times that, and
// kappa bisected to reach T^2 given the stopped tiles' fixed share; the
// tiles whose planned passes are those already run stop. (Stopping each tile
// at T, as Cycles' pixels, measured 1.08-1.50x the time of every pixel
// rendering every pass to the same RMSE on the occluded plane; the plan
// without the photons' cost, 0.93-0.95x: its noisiest tiles kept every
// pass's photons going.) A tile without pixels that receive light (an empty
// world, or the world seen directly) stops once every lit tile has, so that
// the render can end; while nothing receives light, nothing stops (photons
// may still find it).
struct TileError {
    PooledError pooled;   // of its pixels that receive light
    uint64_t passes = 0;  // its pixels' passes
    bool stopped = false;
};
// Brings every tile's entry up to date (in parallel over tiles); those that
// had stopped keep theirs, since their sums no longer change. luminance(i):
// pixel i's.
void update_tile_errors(const std::vector<PixelStatistics>& pixels, const std::vector<ErrorSums>& errors,
                        const std::function<double(size_t)>& luminance,
                        int width, int height, uint64_t passes, std::vector<TileError>& tiles);
struct FinishedTiles {
    std::vector<size_t> tiles;  // to stop now (tile indices)
    uint64_t lit_tiles = 0;     // tiles with pixels that receive light
    double planned_passes = 0;  // the plan's N: the pass the render is to end at (0: no plan)
    double kappa = 0;           // and its kappa
};
// None before kTileStopMinPasses. The tiles of a width x height crop window.
FinishedTiles finished_tiles(const std::vector<TileError>& tiles, uint64_t passes, double threshold, int width,
                             int height, double photons_per_pass);

}  // namespace appm
