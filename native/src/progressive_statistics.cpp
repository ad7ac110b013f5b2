#include "progressive_statistics.h"

#include "disk_coverage.h"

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
template <typename Real>
double squared_length(const Real v[3]) {
    return static_cast<double>(v[0]) * v[0] + static_cast<double>(v[1]) * v[1] + static_cast<double>(v[2]) * v[2];
}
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
void add_to_blocks(float (&block)[2], float (&block_square)[2], double part, const bool (&complete)[2]) {
    for (int l = 0; l < 2; ++l) {
        block[l] += part;
        if (complete[l]) {
            const double block_mean = static_cast<double>(block[l]) / kErrorBlocks[l];
            block_square[l] += block_mean * block_mean;
            block[l] = 0;
        }
    }
}
}  // namespace

UpdateSummary update_statistics(std::vector<PixelStatistics>& pixels, std::vector<ErrorSums>& errors,
                                const std::vector<PassSums>& pass, const AlphaRule& rule, const PassScale& scale) {
    const size_t n = pixels.size();
    const double per_photon = scale.photons_emitted > 0 ? 1.0 / static_cast<double>(scale.photons_emitted) : 0.0;
    const bool dimensionless = rule.scale == GradientScale::Dimensionless;
    const bool complete[2] = {(scale.pass_index + 1) % kErrorBlocks[0] == 0,
                              (scale.pass_index + 1) % kErrorBlocks[1] == 0};
    // 1. Accumulate this pass (at this pass's radius), and find s (p.s; -1 where undefined).
    for_each_pixel(n, [&](size_t i) {
        PixelStatistics& p = pixels[i];
        const PassSums& r = pass[i];
        if (p.stopped_after) {  // its sums stay as they were; its s still counts towards mu
            p.s = static_cast<float>(relative_gradient(p, dimensionless));
            return;
        }
        double camera[3] = {r.camera[0], r.camera[1], r.camera[2]};
        if (scale.final_gather_flux && r.valid)
            for (int k = 0; k < 3; ++k) camera[k] += scale.final_gather_flux[3 * i + k] * per_photon;
        // (Every pixel that renders takes part in every pass, so this pass is its (pass_index + 1)-th.)
        const double passes = static_cast<double>(scale.pass_index + 1);
        for (int k = 0; k < 3; ++k) p.camera[k] += (camera[k] - p.camera[k]) / passes;
        if (r.covered) ++p.covered_passes;
        const double camera_part = luminance(camera[0], camera[1], camera[2]);  // d_i
        double photon_part = 0;                                                 // q_i
        if (r.valid) {
            // Divided by the share of the disk photons can reach (sampled direct light), and
            // since on a cut disk a uniform field's bias estimate is not 0 (the bias weights
            // balance over the whole disk only), while the division leaves a uniform field
            // right: the bias less what it reads of the divided flux as if it were uniform,
            // bias_share / share of it.
            const double divide = scale.divide_by_coverage ? 1.0 / std::max(p.coverage, kMinimumCoverage) : 1.0;
            const double flux[3] = {r.flux[0] * divide, r.flux[1] * divide, r.flux[2] * divide};
            const double gradient[3] = {r.gradient[0] * divide, r.gradient[1] * divide, r.gradient[2] * divide};
            double bias = r.bias * divide;
            if (scale.divide_by_coverage && p.coverage > 0)
                bias -= luminance(flux[0], flux[1], flux[2]) * (p.coverage_bias / p.coverage);
            photon_part = luminance(flux[0], flux[1], flux[2]) * per_photon;
            if (!errors.empty()) {
                const double pass_bias = bias * per_photon;  // b_i
                errors[i].bias += pass_bias;
                errors[i].bias_square += pass_bias * pass_bias;
            }
            for (int k = 0; k < 3; ++k) {
                p.flux[k] += flux[k];
                p.gradient[k] += gradient[k];
            }
            p.gradient_square += squared_length(gradient);
            ++p.gathered_passes;
        }
        if (!errors.empty()) {
            ErrorSums& e = errors[i];
            e.camera_square += camera_part * camera_part;
            add_to_blocks(e.photon_block, e.photon_block_square, photon_part, complete);
            add_to_blocks(e.camera_block, e.camera_block_square, camera_part, complete);
        }
        p.s = static_cast<float>(relative_gradient(p, dimensionless));
    });
    // 2. mu over every pixel that has photon energy (reported in fixed mode too),
    // of the raw s: the significance test moves pixels below mu, not mu itself.
    UpdateSummary summary;
    {
        std::vector<double> s_values;  // the pass's scratch (Renderer::kPassScratchBytesPerPixel)
        s_values.reserve(n);
        for (size_t i = 0; i < n; ++i)
            if (pixels[i].s >= 0) s_values.push_back(pixels[i].s);
        summary.mu = percentile(s_values, 0.9);
    }
    // 3. Shrink the radius of every pixel that received photons, by the part of its
    // s that is more than noise (what the rule classifies).
    auto updated = [&](size_t i) { return pass[i].valid && pass[i].photons > 0 && pixels[i].s >= 0; };
    for_each_pixel(n, [&](size_t i) {
        PixelStatistics& p = pixels[i];
        if (!updated(i)) return;
        const double detail = significant_gradient(p, dimensionless, rule.gradient_sigmas);
        const double alpha = rule.adaptive
                                 ? sigmoid_alpha(rule.beta, detail, summary.mu, rule.alpha_min, rule.alpha_max, rule.scale)
                                 : rule.fixed_alpha;
        const uint32_t m = pass[i].photons;
        const double grown = p.photon_count + alpha * m;
        p.radius2 *= grown / (p.photon_count + m);
        p.photon_count = grown;
        p.alpha = static_cast<float>(alpha);
    });
    double alpha_sum = 0;  // in pixel order: the same for any thread count
    for (size_t i = 0; i < n; ++i)
        if (updated(i)) {
            alpha_sum += pixels[i].alpha;
            ++summary.updated_pixels;
        }
    summary.mean_alpha = summary.updated_pixels ? alpha_sum / summary.updated_pixels : 0.0;
    return summary;
}

}  // namespace appm
