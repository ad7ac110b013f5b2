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
//   variance     V = b / n * sum_j (m_j - m)^2 / (k - 1)
//   bias         B = mean of the b_i
//   bias noise   W = sum_i (b_i - B)^2 / (n (n - 1))
//   MSE          = V + max(B^2 - W, 0)
//
// V: given the radius schedule the passes have their own variances (growing
// as the radius shrinks), and the variance of their mean is the mean of those
// over n. But the passes are not independent: photons and the sampled direct
// light are one low-discrepancy (Sobol) sequence across passes, so that
// consecutive passes fill each other's gaps and the mean converges faster
// than the passes' spread says. Blocks of passes are nearly free of it:
// measured against 6 independent seeds at 64 passes, the spread of single
// passes overestimated the standard deviation 1.9x on the direct-lit walls of
// the Cornell box with glass and 1.7x in its caustic, blocks of 4 passes 1.17x
// and 1.05x, blocks of 16 1.01x and 1.02x (1.00 where the light is indirect);
// on the occluded plane's penumbrae 3.0x, 1.84x and 1.37x. So b is 16 from
// 4 such blocks (64 passes), before that 4 from 2 blocks (8 passes): fewer
// blocks make a noisier estimate per pixel, not a biased one. The drift of the blocks'
// means as their bias shrinks adds to the spread, so V errs high, not low.
// B^2 - W: B is itself an estimate, and E[B^2] = bias^2 + W; subtracting W
// keeps noise in the Laplacian from being read as bias.
// Sampled direct light, emission and final gathering enter through c_i, by
// their own spread; the kernel bias of final gathering's photons (at the
// points the gather rays reach) is not estimated.
#pragma once
#include <cstdint>
#include <vector>

#include "progressive_statistics.h"

namespace appm {

struct PixelError {
    double variance = 0;       // V
    double bias = 0;           // B (signed: the estimate minus the truth)
    double bias_variance = 0;  // W
    double mse() const;        // V + max(B^2 - W, 0)
};

// `luminance`: the pixel's current luminance L; `passes`: n. Before two
// complete blocks the spread is unknown: the error is taken as L itself.
PixelError pixel_error(const PixelStatistics& p, uint64_t passes, double luminance);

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

// luminances[i]: pixel i's luminance (the image's).
ImageError image_error(const std::vector<PixelStatistics>& pixels, const std::vector<double>& luminances,
                       uint64_t passes);

}  // namespace appm
