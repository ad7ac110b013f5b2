#include "error_estimate.h"

#include <algorithm>
#include <cmath>
#include <functional>

namespace appm {

namespace {
constexpr uint64_t kLargeBlocksNeeded = 4;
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

void for_each_error_tile(int width, int height, const std::function<void(int, int, int, int, size_t)>& body) {
    size_t index = 0;
    for (int ty = 0; ty < height; ty += kErrorTile)
        for (int tx = 0; tx < width; tx += kErrorTile, ++index)
            body(tx, ty, std::min(tx + kErrorTile, width), std::min(ty + kErrorTile, height), index);
}

double PixelError::mse() const { return variance + std::max(bias * bias - bias_variance, 0.0); }

std::vector<float> camera_convergence(const std::vector<PixelStatistics>& pixels, int width, int height,
                                      uint64_t passes) {
    std::vector<float> deltas(pixels.size(), 0.0f);
    for_each_error_tile(width, height, [&](int x0, int y0, int x1, int y1, size_t) {
        // The tile's passes (its pixels stop together).
        const uint64_t n = passes_of(pixels[static_cast<size_t>(y0) * width + x0], passes);
        const int level = block_level(n);
        if (level < 0) return;
        double low = 0, high = 0, ratio = 1;
        for (int y = y0; y < y1; ++y)
            for (int x = x0; x < x1; ++x) {
                const CameraSpread s = camera_spread(pixels[static_cast<size_t>(y) * width + x], n, level);
                low += s.low;
                high += s.high;
                ratio = s.ratio;
            }
        const double delta =
            high > 0 && low > high ? std::min(std::log(low / high) / std::log(ratio), kMaxDelta) : 0.0;
        for (int y = y0; y < y1; ++y)
            for (int x = x0; x < x1; ++x) deltas[static_cast<size_t>(y) * width + x] = static_cast<float>(delta);
    });
    return deltas;
}

PixelError pixel_error(const PixelStatistics& p, uint64_t passes_run, double luminance, double delta) {
    PixelError e;
    const uint64_t passes = passes_of(p, passes_run);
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

void PooledError::add(const PixelStatistics& p, uint64_t passes, double pixel_luminance, double delta) {
    if (p.gathered_passes == 0 || !(pixel_luminance > 0)) return;
    const PixelError e = pixel_error(p, passes, pixel_luminance, delta);
    variance += e.variance;
    bias_excess += e.bias * e.bias - e.bias_variance;
    luminance += pixel_luminance;
    ++pixels;
}

double PooledError::mse() const {
    // V and B^2 - W summed unclamped, the sum clamped: clamping each pixel's B^2 - W at 0 would
    // add its noise, one-sidedly, wherever the bias is small.
    return pixels ? (variance + std::max(bias_excess, 0.0)) / static_cast<double>(pixels) : 0.0;
}

ImageError image_error(const std::vector<PixelStatistics>& pixels, const std::vector<double>& luminances,
                       const std::vector<float>& deltas, uint64_t passes) {
    ImageError out;
    out.estimated = block_level(passes) >= 0;
    PooledError pooled;
    for (size_t i = 0; i < pixels.size(); ++i)  // in pixel order: the same sum for any thread count
        pooled.add(pixels[i], passes, luminances[i], deltas[i]);
    out.pixels = pooled.pixels;
    if (out.pixels == 0) return out;
    const double mse = pooled.mse();
    out.rmse = std::sqrt(mse);
    out.mean_luminance = pooled.luminance / static_cast<double>(pooled.pixels);
    out.relative = out.rmse / out.mean_luminance;
    out.variance_share = mse > 0 ? pooled.variance / (mse * static_cast<double>(pooled.pixels)) : 1.0;
    return out;
}

std::vector<size_t> finished_tiles(const std::vector<PixelStatistics>& pixels, const std::vector<double>& luminances,
                                   int width, int height, uint64_t passes, double threshold) {
    std::vector<size_t> finished;
    if (passes < kTileStopMinPasses || block_level(passes) < 0) return finished;
    const std::vector<float> deltas = camera_convergence(pixels, width, height, passes);
    const ImageError image = image_error(pixels, luminances, deltas, passes);
    if (image.pixels == 0) return finished;
    const double allowed = threshold * image.mean_luminance;
    for_each_error_tile(width, height, [&](int x0, int y0, int x1, int y1, size_t tile) {
        if (pixels[static_cast<size_t>(y0) * width + x0].stopped_after) return;  // stopped already
        PooledError pooled;
        for (int y = y0; y < y1; ++y)
            for (int x = x0; x < x1; ++x) {
                const size_t i = static_cast<size_t>(y) * width + x;
                pooled.add(pixels[i], passes, luminances[i], deltas[i]);
            }
        if (pooled.pixels > 0 && std::sqrt(pooled.mse()) <= allowed) finished.push_back(tile);
    });
    return finished;
}

}  // namespace appm
