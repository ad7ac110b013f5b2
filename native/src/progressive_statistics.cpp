#include "progressive_statistics.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

namespace appm {

double sigmoid_alpha(double beta, double s, double mu, double alpha_min, double alpha_max, GradientScale scale) {
    // beta = 0 is standard PPM: exactly 1/2, whatever s (even where s - mu is huge).
    double z = 0.0;
    if (beta != 0.0) {
        if (scale == GradientScale::Relative) {
            // s / mu: with mu = 0 (90% of the pixels have no gradient at all) a
            // pixel with s > 0 is detail (z = +inf gives alpha 0, then the clamp).
            double ratio = mu > 0 ? s / mu : (s > 0 ? HUGE_VAL : 0.0);
            z = beta * (ratio - 1.0);
        } else {
            z = beta * (s - mu);
        }
    }
    double alpha;
    if (z >= 0) {
        double e = std::exp(-z);  // in (0, 1]: no overflow
        alpha = e / (1.0 + e);
    } else {
        alpha = 1.0 / (1.0 + std::exp(z));
    }
    return std::clamp(alpha, alpha_min, alpha_max);
}

double percentile(std::vector<double>& values, double q) {
    if (values.empty()) return 0.0;
    size_t rank = static_cast<size_t>(std::ceil(q * values.size()));
    size_t index = rank == 0 ? 0 : std::min(rank - 1, values.size() - 1);
    std::nth_element(values.begin(), values.begin() + index, values.end());
    return values[index];
}

namespace {
double squared_length(const double v[3]) { return v[0] * v[0] + v[1] * v[1] + v[2] * v[2]; }
}  // namespace

double relative_gradient(const PixelStatistics& p, bool dimensionless) {
    double flux_luminance = luminance(p.flux[0], p.flux[1], p.flux[2]);
    if (!(flux_luminance > 0)) return -1.0;
    double g = std::sqrt(squared_length(p.gradient));
    double s = g / flux_luminance;  // N_emitted cancels
    return dimensionless ? s * std::sqrt(p.radius2) : s;
}

double gradient_standard_error(const PixelStatistics& p) {
    const double g2 = squared_length(p.gradient);
    const double n = p.gathered_passes;
    if (n < 2) return std::sqrt(g2);
    return std::sqrt(std::max(0.0, n / (n - 1) * (p.gradient_square - g2 / n)));
}

double significant_gradient(const PixelStatistics& p, bool dimensionless, double sigmas) {
    double s = relative_gradient(p, dimensionless);
    if (s <= 0 || sigmas == 0) return s;
    const double g = std::sqrt(squared_length(p.gradient));
    const double excess = g - sigmas * gradient_standard_error(p);
    return excess > 0 ? s * (excess / g) : 0.0;  // s scales with |S_G|
}

namespace {
// Runs body(i) for every pixel, in parallel: each pixel's update is
// independent, so the result does not depend on the partition.
template <typename Body>
void for_each_pixel(size_t n, Body&& body) {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 1024), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i != r.end(); ++i) body(i);
    });
}

// One pass's part of a pixel's estimate into its block sums (PixelStatistics).
void add_to_blocks(double (&block)[2], double (&block_square)[2], double part, const bool (&complete)[2]) {
    for (int l = 0; l < 2; ++l) {
        block[l] += part;
        if (complete[l]) {
            const double block_mean = block[l] / kErrorBlocks[l];
            block_square[l] += block_mean * block_mean;
            block[l] = 0;
        }
    }
}
}  // namespace

UpdateSummary update_statistics(std::vector<PixelStatistics>& pixels, const std::vector<VisiblePoint>& points,
                                const std::vector<PassGather>& gathers, const AlphaRule& rule,
                                uint64_t pass_index, uint64_t photons_emitted) {

    const size_t n = pixels.size();
    const double per_photon = photons_emitted > 0 ? 1.0 / static_cast<double>(photons_emitted) : 0.0;
    // 1. Accumulate this pass (at this pass's radius), and find s and the
    // part of it that is more than noise (what the rule classifies).
    std::vector<double> s_of(n), detail_of(n);
    const bool dimensionless = rule.scale == GradientScale::Dimensionless;
    for_each_pixel(n, [&](size_t i) {
        PixelStatistics& p = pixels[i];
        const VisiblePoint& vp = points[i];
        if (p.stopped_after) {  // its sums stay as they were; its s still counts towards mu
            s_of[i] = relative_gradient(p, dimensionless);
            detail_of[i] = significant_gradient(p, dimensionless, rule.gradient_sigmas);
            return;
        }
        p.emission[0] += vp.emission.x;
        p.emission[1] += vp.emission.y;
        p.emission[2] += vp.emission.z;
        p.direct[0] += vp.direct.x;
        p.direct[1] += vp.direct.y;
        p.direct[2] += vp.direct.z;
        if (vp.covered) ++p.covered_passes;
        const double camera_part = luminance(vp.emission + vp.direct);  // d_i
        double photon_part = 0;                                          // q_i
        if (vp.valid) {
            const PassGather& g = gathers[i];
            photon_part =
                luminance(vp.weight.x * g.flux[0], vp.weight.y * g.flux[1], vp.weight.z * g.flux[2]) * per_photon;
            const double pass_bias = g.bias * per_photon;  // b_i
            p.bias += pass_bias;
            p.bias_square += pass_bias * pass_bias;
        }
        p.camera_square += camera_part * camera_part;
        const bool complete[2] = {(pass_index + 1) % kErrorBlocks[0] == 0, (pass_index + 1) % kErrorBlocks[1] == 0};
        add_to_blocks(p.photon_block, p.photon_block_square, photon_part, complete);
        add_to_blocks(p.camera_block, p.camera_block_square, camera_part, complete);
        if (vp.valid) {
            if (p.radius2 == 0) p.radius2 = vp.radius2;  // the first visible point sets the radius
            const PassGather& g = gathers[i];
            p.flux[0] += vp.weight.x * g.flux[0];
            p.flux[1] += vp.weight.y * g.flux[1];
            p.flux[2] += vp.weight.z * g.flux[2];
            for (int k = 0; k < 3; ++k) p.gradient[k] += g.gradient[k];
            p.gradient_square += squared_length(g.gradient);
            ++p.gathered_passes;
        }
        s_of[i] = relative_gradient(p, dimensionless);
        detail_of[i] = significant_gradient(p, dimensionless, rule.gradient_sigmas);
        p.s = static_cast<float>(std::max(s_of[i], 0.0));
    });
    // 2. mu over every pixel that has photon energy (reported in fixed mode too),
    // of the raw s: the significance test moves pixels below mu, not mu itself.
    UpdateSummary summary;
    std::vector<double> s_values;
    s_values.reserve(n);
    for (size_t i = 0; i < n; ++i)
        if (s_of[i] >= 0) s_values.push_back(s_of[i]);
    summary.mu = percentile(s_values, 0.9);
    // 3. Shrink the radius of every pixel that received photons (alpha 0 marks
    // the pixels left alone, for the summary below).
    std::vector<double> alpha_of(n, 0.0);
    for_each_pixel(n, [&](size_t i) {
        PixelStatistics& p = pixels[i];
        const uint32_t m = points[i].valid ? gathers[i].photons : 0;
        if (m == 0 || s_of[i] < 0) return;
        double alpha = rule.adaptive ? sigmoid_alpha(rule.beta, detail_of[i], summary.mu, rule.alpha_min,
                                                   rule.alpha_max, rule.scale)
                                     : rule.fixed_alpha;
        double grown = p.photon_count + alpha * m;
        p.radius2 *= grown / (p.photon_count + m);
        p.photon_count = grown;
        p.alpha = static_cast<float>(alpha);
        alpha_of[i] = alpha;
    });
    double alpha_sum = 0;  // in pixel order: the same for any thread count
    for (size_t i = 0; i < n; ++i)
        if (alpha_of[i] > 0) {
            alpha_sum += alpha_of[i];
            ++summary.updated_pixels;
        }
    summary.mean_alpha = summary.updated_pixels ? alpha_sum / summary.updated_pixels : 0.0;
    return summary;
}

}  // namespace appm
