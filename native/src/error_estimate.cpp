#include "error_estimate.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <iterator>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace appm {

namespace {
constexpr double kMaxDelta = 1.0;
// The stop plan (finished_tiles): a photon's cost in pixel-passes, measured on the occluded plane
// (100,000 photons 11.8 ms of a pass, 65,536 pixels' camera paths, direct light, coverage, gather
// and update 19 ms: 0.118 against 0.29 us), and the ends it weighs, up to kPlanReach past the
// first that can reach the target.
constexpr double kPhotonCostInPixelPasses = 0.4;
constexpr int kPlanSteps = 24;
constexpr double kPlanReach = 2.0;

// The block sizes the estimate takes the passes in, by the passes run: the
// photon part's spread and the camera part's upper size are kErrorBlocks[high]
// (kSinglePasses: blocks of 1), the camera part's lower size kErrorBlocks[low]
// (kNoLowerSize: none, so its exponent is not measured: tile_convergence). Each level holds from `from`
// passes on (two single passes, two blocks of 2, two of 4, four of 16), the
// latest whose `from` the passes reach.
constexpr int kSinglePasses = -1, kNoLowerSize = -2;
struct BlockLevel {
    int high, low;
    uint64_t from;
};
constexpr BlockLevel kBlockLevels[] = {
    {kSinglePasses, kNoLowerSize, 2}, {0, kSinglePasses, 4}, {1, kSinglePasses, 8}, {2, 1, 64}};

// The passes in a block of level `size_index` (kErrorBlocks, or kSinglePasses).
uint64_t block_size(int size_index) { return size_index == kSinglePasses ? 1 : kErrorBlocks[size_index]; }

// The level of kBlockLevels for `passes` (-1: fewer than its first).
int block_level(uint64_t passes) {
    int level = -1;
    for (int l = 0; l < static_cast<int>(std::size(kBlockLevels)); ++l)
        if (passes >= kBlockLevels[l].from) level = l;
    return level;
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

// The sum of the camera parts d_i over the pixel's `passes` (PixelStatistics keeps their mean).
double camera_sum(const PixelStatistics& p, uint64_t passes) {
    return luminance(p.camera[0], p.camera[1], p.camera[2]) * static_cast<double>(passes);
}

// V_d(b) at the level's two sizes (kBlockLevels).
struct CameraSpread {
    double low = 0, high = 0;
    double ratio = 1;  // b_hi / b_lo
};

// A part's V(b) at the blocks of size index `size` (kErrorBlocks or kSinglePasses): `block` and
// `block_square` its ErrorSums arrays, `single_square` its sum of squares.
double part_spread(double sum, const float* block, const float* block_square, float single_square, int size,
                   uint64_t passes) {
    if (size == kSinglePasses) return block_variance(sum, 0.0, single_square, 1, passes);
    return block_variance(sum, block[size], block_square[size], kErrorBlocks[size], passes);
}

CameraSpread camera_spread(const PixelStatistics& p, const ErrorSums& e, uint64_t passes, int level) {
    const double sum = camera_sum(p, passes);
    const BlockLevel& sizes = kBlockLevels[level];
    CameraSpread s;
    s.high = part_spread(sum, e.camera_block, e.camera_block_square, e.camera_square, sizes.high, passes);
    if (sizes.low != kNoLowerSize) {
        s.low = part_spread(sum, e.camera_block, e.camera_block_square, e.camera_square, sizes.low, passes);
        s.ratio = static_cast<double>(block_size(sizes.high)) / static_cast<double>(block_size(sizes.low));
    }
    return s;
}
}  // namespace

ErrorTile error_tile(int width, int height, size_t index) {
    const size_t across = static_cast<size_t>((width + kErrorTile - 1) / kErrorTile);
    ErrorTile t;
    t.x0 = static_cast<int>(index % across) * kErrorTile;
    t.y0 = static_cast<int>(index / across) * kErrorTile;
    t.x1 = std::min(t.x0 + kErrorTile, width);
    t.y1 = std::min(t.y0 + kErrorTile, height);
    return t;
}

size_t error_tile_count(int width, int height) {
    return static_cast<size_t>((width + kErrorTile - 1) / kErrorTile) *
           static_cast<size_t>((height + kErrorTile - 1) / kErrorTile);
}

double PixelError::mse() const { return variance + std::max(bias * bias - bias_variance, 0.0); }

double tile_convergence(const std::vector<PixelStatistics>& pixels, const std::vector<ErrorSums>& errors, int width, const ErrorTile& t, uint64_t passes) {
    // The tile's passes (its pixels stop together).
    const uint64_t n = passes_of(errors[static_cast<size_t>(t.y0) * width + t.x0], passes);
    const int level = block_level(n);
    if (level < 0) return 0.0;
    // Single passes alone (passes 2 and 3) give no exponent; the first points of each pixel's scrambled
    // Sobol sequence are stratified, so it is taken as the clamp's: measured on the default scene at
    // 512x512, 0 left the estimate at passes 2 and 3 1.82x and 1.56x the actual error, 1 1.28x and
    // 0.90x (measure/results/512/error_estimate_from_pass_2).
    if (kBlockLevels[level].low == kNoLowerSize) return kMaxDelta;
    double low = 0, high = 0, ratio = 1;
    for (int y = t.y0; y < t.y1; ++y)
        for (int x = t.x0; x < t.x1; ++x) {
            const size_t i = static_cast<size_t>(y) * width + x;
            const CameraSpread s = camera_spread(pixels[i], errors[i], n, level);
            low += s.low;
            high += s.high;
            ratio = s.ratio;
        }
    return high > 0 && low > high ? std::min(std::log(low / high) / std::log(ratio), kMaxDelta) : 0.0;
}

std::vector<float> camera_convergence(const std::vector<PixelStatistics>& pixels, const std::vector<ErrorSums>& errors,
                                      int width, int height,
                                      uint64_t passes) {
    std::vector<float> deltas(pixels.size(), 0.0f);
    for (size_t tile = 0; tile < error_tile_count(width, height); ++tile) {
        const ErrorTile t = error_tile(width, height, tile);
        const float delta = static_cast<float>(tile_convergence(pixels, errors, width, t, passes));
        for (int y = t.y0; y < t.y1; ++y)
            for (int x = t.x0; x < t.x1; ++x) deltas[static_cast<size_t>(y) * width + x] = delta;
    }
    return deltas;
}

PixelError pixel_error(const PixelStatistics& p, const ErrorSums& sums, uint64_t passes_run, double luminance,
                       double delta) {
    PixelError e;
    const uint64_t passes = passes_of(sums, passes_run);
    const int level = block_level(passes);
    if (level < 0) {
        e.variance = luminance * luminance;
        return e;
    }
    const double n = static_cast<double>(passes);
    const int high = kBlockLevels[level].high;
    const double size = static_cast<double>(block_size(high));
    // The photon part's sum: every pass's c_i less the camera parts.
    const double camera = camera_sum(p, passes), photon = n * luminance - camera;
    const double photon_variance =
        part_spread(photon, sums.photon_block, sums.photon_block_square, sums.photon_square, high, passes);
    const double camera_variance = camera_spread(p, sums, passes, level).high * std::pow(size / n, delta);
    e.variance = photon_variance + camera_variance;
    e.bias = sums.bias / n;
    e.bias_variance = std::max(sums.bias_square - n * e.bias * e.bias, 0.0) / (n * (n - 1.0));
    return e;
}

void PooledError::add(const PixelStatistics& p, const ErrorSums& sums, uint64_t passes, double pixel_luminance,
                      double delta) {
    if (p.gathered_passes == 0 || !(pixel_luminance > 0)) return;
    const PixelError e = pixel_error(p, sums, passes, pixel_luminance, delta);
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

ImageError image_error(const std::vector<PixelStatistics>& pixels, const std::vector<ErrorSums>& errors,
                       const std::vector<double>& luminances,
                       const std::vector<float>& deltas, uint64_t passes) {
    ImageError out;
    out.estimated = block_level(passes) >= 0;
    PooledError pooled;
    for (size_t i = 0; i < pixels.size(); ++i)  // in pixel order: the same sum for any thread count
        pooled.add(pixels[i], errors[i], passes, luminances[i], deltas[i]);
    out.pixels = pooled.pixels;
    if (out.pixels == 0) return out;
    const double mse = pooled.mse();
    out.rmse = std::sqrt(mse);
    out.mean_luminance = pooled.luminance / static_cast<double>(pooled.pixels);
    out.relative = out.rmse / out.mean_luminance;
    out.variance_share = mse > 0 ? pooled.variance / (mse * static_cast<double>(pooled.pixels)) : 1.0;
    return out;
}

void update_tile_errors(const std::vector<PixelStatistics>& pixels, const std::vector<ErrorSums>& errors,
                        const std::function<double(size_t)>& luminance,
                        int width, int height, uint64_t passes, std::vector<TileError>& tiles) {
    tiles.resize(error_tile_count(width, height));
    tbb::parallel_for(tbb::blocked_range<size_t>(0, tiles.size(), 1), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t tile = r.begin(); tile != r.end(); ++tile) {
            TileError& out = tiles[tile];
            if (out.stopped) continue;  // its sums no longer change
            const ErrorTile t = error_tile(width, height, tile);
            const ErrorSums& first = errors[static_cast<size_t>(t.y0) * width + t.x0];
            const double delta = tile_convergence(pixels, errors, width, t, passes);
            out.pooled = PooledError{};
            for (int y = t.y0; y < t.y1; ++y)
                for (int x = t.x0; x < t.x1; ++x) {
                    const size_t i = static_cast<size_t>(y) * width + x;
                    out.pooled.add(pixels[i], errors[i], passes, luminance(i), delta);
                }
            out.passes = passes_of(first, passes);
            out.stopped = first.stopped_after != 0;
        }
    });
}

namespace {
// Running tile i's passes under the plan (kappa, N): kappa s_i, at least the passes run, at most N.
double planned_passes(double kappa, double noise, double passes, double last) {
    return std::min(std::max(kappa * noise, passes), last);
}
}  // namespace

FinishedTiles finished_tiles(const std::vector<TileError>& tiles, uint64_t passes_run, double threshold,
                             int width, int height, double photons_per_pass) {
    FinishedTiles out;
    if (passes_run < kTileStopMinPasses || block_level(passes_run) < 0) return out;
    const double passes = static_cast<double>(passes_run);
    // The image's mean luminance over the pixels that receive light, in tile order.
    double luminance = 0, lit_pixels = 0;
    for (const TileError& t : tiles) {
        luminance += t.pooled.luminance;
        lit_pixels += static_cast<double>(t.pooled.pixels);
        if (t.pooled.pixels) ++out.lit_tiles;
    }
    if (lit_pixels == 0) return out;  // nothing receives light yet: photons may still find it
    const double target = threshold * luminance / lit_pixels;  // T
    // The stopped tiles' share of the image's MSE (fixed), and the running tiles' noise per pass s_i,
    // weight w_i (their share of the lit pixels) and cost (their pixels).
    double stopped_mse = 0;
    std::vector<size_t> unlit;  // running tiles without pixels that receive light
    struct Running {
        size_t index;
        double noise, weight, pixels;
    };
    std::vector<Running> running;
    for (size_t i = 0; i < tiles.size(); ++i) {
        const TileError& t = tiles[i];
        const double weight = static_cast<double>(t.pooled.pixels) / lit_pixels;
        if (t.stopped) {
            stopped_mse += weight * t.pooled.mse();
            continue;
        }
        if (t.pooled.pixels == 0) {
            unlit.push_back(i);
            continue;
        }
        const ErrorTile bounds = error_tile(width, height, i);
        running.push_back({i, std::sqrt(t.pooled.mse() * passes), weight,
                           static_cast<double>((bounds.x1 - bounds.x0) * (bounds.y1 - bounds.y0))});
    }
    const double budget = target * target - stopped_mse;  // what the running tiles may leave
    if (budget <= 0) return out;                          // the target is out of reach: all go on
    // The image's MSE if running tiles get `kappa` and the render ends at pass `last`.
    auto mse_of = [&](double kappa, double last) {
        double mse = 0;
        for (const Running& r : running)
            mse += r.weight * r.noise * r.noise / planned_passes(kappa, r.noise, passes, last);
        return mse;
    };
    // The fewest passes that reach it at all (every running tile to the end), and the plan of least cost
    // among ends from there on: the photons of every pass plus the running tiles' pixels.
    double uniform = 0;
    for (const Running& r : running) uniform += r.weight * r.noise * r.noise;
    const double first_end = std::max(uniform / budget, passes);
    double best_cost = INFINITY, best_kappa = INFINITY;
    for (int step = 0; step <= kPlanSteps; ++step) {
        const double last = first_end * (1.0 + kPlanReach * step / kPlanSteps);
        // kappa: the MSE falls as kappa grows. Bracket the least kappa that meets the budget, from
        // above (high meets it) and below (low does not, or is negligible), then bisect in log.
        double high = 1;
        while (mse_of(high, last) > budget && high < 1e30) high *= 4;
        if (mse_of(high, last) > budget) continue;
        double low = high;
        while (mse_of(low, last) <= budget && low > 1e-30) low /= 4;
        for (int k = 0; k < 40; ++k) {
            const double mid = std::sqrt(low * high);
            (mse_of(mid, last) > budget ? low : high) = mid;
        }
        double cost = kPhotonCostInPixelPasses * photons_per_pass * last;
        for (const Running& r : running) cost += r.pixels * planned_passes(high, r.noise, passes, last);
        if (cost < best_cost) best_cost = cost, best_kappa = high, out.planned_passes = last;
    }
    out.kappa = best_kappa;
    // Tiles whose planned passes are those already run stop now; the unlit ones once no lit tile runs.
    for (const Running& r : running)
        if (best_kappa * r.noise <= passes) out.tiles.push_back(r.index);
    if (out.tiles.size() == running.size()) out.tiles.insert(out.tiles.end(), unlit.begin(), unlit.end());
    return out;
}

}  // namespace appm
