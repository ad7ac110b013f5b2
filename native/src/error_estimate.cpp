#include "error_estimate.h"

#include <algorithm>
#include <cmath>

namespace appm {

namespace {
constexpr uint64_t kLargeBlocksNeeded = 4;
}  // namespace

double PixelError::mse() const { return variance + std::max(bias * bias - bias_variance, 0.0); }

PixelError pixel_error(const PixelStatistics& p, uint64_t passes, double luminance) {
    PixelError e;
    // The larger blocks once there are kLargeBlocksNeeded of them, else the smaller from two.
    const int level = passes / kErrorBlocks[1] >= kLargeBlocksNeeded ? 1 : 0;
    const uint64_t size = kErrorBlocks[level], blocks = passes / size;
    if (blocks < 2) {
        e.variance = luminance * luminance;
        return e;
    }
    const double n = static_cast<double>(passes), k = static_cast<double>(blocks);
    // The complete blocks' mean: every pass's c_i but the incomplete block's.
    const double block_mean = (n * luminance - p.radiance_block[level]) / (k * size);
    const double spread =
        std::max(p.radiance_block_square[level] - k * block_mean * block_mean, 0.0) / (k - 1.0);
    e.variance = spread * size / n;
    e.bias = p.bias / n;
    e.bias_variance = std::max(p.bias_square - n * e.bias * e.bias, 0.0) / (n * (n - 1.0));
    return e;
}

ImageError image_error(const std::vector<PixelStatistics>& pixels, const std::vector<double>& luminances,
                       uint64_t passes) {
    ImageError out;
    out.estimated = passes / kErrorBlocks[0] >= 2;
    // Summed as V and B^2 - W unclamped, the sum clamped: clamping each pixel's B^2 - W at 0 would
    // add its noise, one-sidedly, wherever the bias is small.
    double variance = 0, bias_excess = 0, luminance = 0;
    for (size_t i = 0; i < pixels.size(); ++i) {  // in pixel order: the same sum for any thread count
        const PixelStatistics& p = pixels[i];
        if (p.gathered_passes == 0 || !(luminances[i] > 0)) continue;
        const PixelError e = pixel_error(p, passes, luminances[i]);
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
