#include "error_estimate.h"

#include <algorithm>
#include <cmath>

namespace appm {

namespace {
constexpr uint64_t kLargeBlocksNeeded = 4;
constexpr int kConvergenceTile = 16;  // pixels on a side of the tiles delta is taken over
constexpr double kMaxDelta = 1.0;

// The level of kErrorBlocks the photon part's spread is taken at: the larger
// blocks once there are kLargeBlocksNeeded of them, else the smaller (-1:
// fewer than two of those).
int block_level(uint64_t passes) {
    if (passes / kErrorBlocks[1] >= kLargeBlocksNeeded) return 1;
    return passes / kErrorBlocks[0] >= 2 ? 0 : -1;
}

// The variance of the mean of n passes if blocks of `size` were independent:
// size / n times the spread of the complete blocks' means. `sum`: the part's
// sum over all n passes; `open_block`: the incomplete block's sum;
// `square_means`: the sum over the complete blocks of their mean^2.
double block_variance(double sum, double open_block, double square_means, uint64_t size, uint64_t passes) {
    const uint64_t blocks = passes / size;
    const double k = static_cast<double>(blocks);
    const double mean = (sum - open_block) / (k * static_cast<double>(size));
    const double spread = std::max(square_means - k * mean * mean, 0.0) / (k - 1.0);
    return spread * static_cast<double>(size) / static_cast<double>(passes);
}

double camera_sum(const PixelStatistics& p) {
    return luminance(p.emission[0] + p.direct[0], p.emission[1] + p.direct[1], p.emission[2] + p.direct[2]);
}

// V_d(b) at the level pair's two sizes (error_estimate.h): level 1 is blocks
// of 4 and 16, level 0 single passes and blocks of 4.
struct CameraSpread {
    double low = 0, high = 0;
    double ratio = 1;  // b_hi / b_lo
};

CameraSpread camera_spread(const PixelStatistics& p, uint64_t passes, int level) {
    const double sum = camera_sum(p);
    CameraSpread s;
    s.high = block_variance(sum, p.camera_block[level], p.camera_block_square[level], kErrorBlocks[level], passes);
    if (level == 1) {
        s.low = block_variance(sum, p.camera_block[0], p.camera_block_square[0], kErrorBlocks[0], passes);
        s.ratio = static_cast<double>(kErrorBlocks[1]) / kErrorBlocks[0];
    } else {
        s.low = block_variance(sum, 0.0, p.camera_square, 1, passes);
        s.ratio = kErrorBlocks[0];
    }
    return s;
}
}  // namespace

double PixelError::mse() const { return variance + std::max(bias * bias - bias_variance, 0.0); }

std::vector<float> camera_convergence(const std::vector<PixelStatistics>& pixels, int width, int height,
                                      uint64_t passes) {
    std::vector<float> deltas(pixels.size(), 0.0f);
    const int level = block_level(passes);
    if (level < 0) return deltas;
    for (int ty = 0; ty < height; ty += kConvergenceTile) {
        for (int tx = 0; tx < width; tx += kConvergenceTile) {
            const int y1 = std::min(ty + kConvergenceTile, height), x1 = std::min(tx + kConvergenceTile, width);
            double low = 0, high = 0, ratio = 1;
            for (int y = ty; y < y1; ++y)
                for (int x = tx; x < x1; ++x) {
                    const CameraSpread s = camera_spread(pixels[static_cast<size_t>(y) * width + x], passes, level);
                    low += s.low;
                    high += s.high;
                    ratio = s.ratio;
                }
            const double delta =
                high > 0 && low > high ? std::min(std::log(low / high) / std::log(ratio), kMaxDelta) : 0.0;
            for (int y = ty; y < y1; ++y)
                for (int x = tx; x < x1; ++x) deltas[static_cast<size_t>(y) * width + x] = static_cast<float>(delta);
        }
    }
    return deltas;
}

PixelError pixel_error(const PixelStatistics& p, uint64_t passes, double luminance, double delta) {
    PixelError e;
    const int level = block_level(passes);
    if (level < 0) {
        e.variance = luminance * luminance;
        return e;
    }
    const double n = static_cast<double>(passes);
    const double size = kErrorBlocks[level];
    // The photon part's sum: every pass's c_i less the camera parts.
    const double camera = camera_sum(p), photon = n * luminance - camera;
    const double photon_variance =
        block_variance(photon, p.photon_block[level], p.photon_block_square[level], kErrorBlocks[level], passes);
    const double camera_variance = camera_spread(p, passes, level).high * std::pow(size / n, delta);
    e.variance = photon_variance + camera_variance;
    e.bias = p.bias / n;
    e.bias_variance = std::max(p.bias_square - n * e.bias * e.bias, 0.0) / (n * (n - 1.0));
    return e;
}

ImageError image_error(const std::vector<PixelStatistics>& pixels, const std::vector<double>& luminances,
                       const std::vector<float>& deltas, uint64_t passes) {
    ImageError out;
    out.estimated = block_level(passes) >= 0;
    // Summed as V and B^2 - W unclamped, the sum clamped: clamping each pixel's B^2 - W at 0 would
    // add its noise, one-sidedly, wherever the bias is small.
    double variance = 0, bias_excess = 0, luminance = 0;
    for (size_t i = 0; i < pixels.size(); ++i) {  // in pixel order: the same sum for any thread count
        const PixelStatistics& p = pixels[i];
        if (p.gathered_passes == 0 || !(luminances[i] > 0)) continue;
        const PixelError e = pixel_error(p, passes, luminances[i], deltas[i]);
        variance += e.variance;
        bias_excess += e.bias * e.bias - e.bias_variance;
        luminance += luminances[i];
        ++out.pixels;
    }
    if (out.pixels == 0) return out;
    const double count = static_cast<double>(out.pixels);
    const double mse = variance + std::max(bias_excess, 0.0);
    out.rmse = std::sqrt(mse / count);
    out.mean_luminance = luminance / count;
    out.relative = out.rmse / out.mean_luminance;
    out.variance_share = mse > 0 ? variance / mse : 1.0;
    return out;
}

}  // namespace appm
