#include "progressive_statistics.h"

#include "disk_coverage.h"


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

double significant_gradient(const PixelStatistics& p, double s, double sigmas) {
    if (s <= 0 || sigmas == 0) return s;
    const double g = std::sqrt(squared_length(p.gradient));
    const double excess = g - sigmas * gradient_standard_error(p);
    return excess > 0 ? s * (excess / g) : 0.0;  // s scales with |S_G|
}

namespace {
// One pass's part of a pixel's estimate into its block sums (ErrorSums).
void add_to_blocks(float (&block)[kErrorBlockSizes], float (&block_square)[kErrorBlockSizes], double part,
                   const bool (&complete)[kErrorBlockSizes]) {
    for (int l = 0; l < kErrorBlockSizes; ++l) {
        block[l] += part;
        if (complete[l]) {
            const double block_mean = static_cast<double>(block[l]) / kErrorBlocks[l];
            block_square[l] += block_mean * block_mean;
            block[l] = 0;
        }
    }
}

// Of the pixel's s as its update found it (p.s, before the radius shrank: the dimensionless s
// reads the radius) and of its gradient's noise, which the shrink does not change.
double alpha_by_rule(const PixelStatistics& p, const AlphaRule& rule, double mu) {
    if (!rule.adaptive) return rule.fixed_alpha;
    const double detail = significant_gradient(p, p.s, rule.gradient_sigmas);
    return sigmoid_alpha(rule.beta, detail, mu, rule.alpha_min, rule.alpha_max, rule.scale);
}
}  // namespace

void update_pixel(PixelStatistics& p, ErrorSums* e, const PassSums& r, const AlphaRule& rule, const PassScale& scale,
                  const PassMu& mu, UpdateTally& tally) {
    const bool dimensionless = rule.scale == GradientScale::Dimensionless;
    if (p.stopped) {  // its sums stay as they were; its s still counts towards mu
        p.s = static_cast<float>(relative_gradient(p, dimensionless));
        return;
    }
    const double per_photon = scale.photons_emitted > 0 ? 1.0 / static_cast<double>(scale.photons_emitted) : 0.0;
    bool complete[kErrorBlockSizes];
    for (int l = 0; l < kErrorBlockSizes; ++l) complete[l] = (scale.pass_index + 1) % kErrorBlocks[l] == 0;
    // 1. Accumulate this pass (at this pass's radius), and find s (p.s; -1 where undefined).
    double camera[3] = {r.camera[0], r.camera[1], r.camera[2]};
    if (r.valid)
        for (int k = 0; k < 3; ++k) camera[k] += r.final_gather[k] * per_photon;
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
        const double coverage = p.coverage();
        const double divide = scale.divide_by_coverage ? 1.0 / std::max<double>(coverage, kMinimumCoverage) : 1.0;
        const double flux[3] = {r.flux[0] * divide, r.flux[1] * divide, r.flux[2] * divide};
        const double gradient[3] = {r.gradient[0] * divide, r.gradient[1] * divide, r.gradient[2] * divide};
        double bias = r.bias * divide;
        if (scale.divide_by_coverage && coverage > 0)
            bias -= luminance(flux[0], flux[1], flux[2]) * (p.coverage_bias() / coverage);
        photon_part = luminance(flux[0], flux[1], flux[2]) * per_photon;
        if (e) {
            const double pass_bias = bias * per_photon;  // b_i
            e->bias += pass_bias;
            e->bias_square += pass_bias * pass_bias;
        }
        for (int k = 0; k < 3; ++k) {
            p.flux[k] += flux[k];
            p.gradient[k] += gradient[k];
        }
        p.gradient_square += squared_length(gradient);
        ++p.gathered_passes;
    }
    if (e) {
        e->camera_square += camera_part * camera_part;
        e->photon_square += photon_part * photon_part;
        add_to_blocks(e->photon_block, e->photon_block_square, photon_part, complete);
        add_to_blocks(e->camera_block, e->camera_block_square, camera_part, complete);
    }
    p.s = static_cast<float>(relative_gradient(p, dimensionless));
    // 2. Shrink the radius if it received photons, by the part of its s that is more than noise
    // (what the rule classifies).
    if (!(r.valid && r.photons > 0 && p.s >= 0)) return;
    if (!mu.known) {  // the first pass: N = 0, and the update waits for this pass's mu
        p.photon_count = static_cast<float>(r.photons);
        p.waits_for_mu = 1;
        return;
    }
    const double alpha = alpha_by_rule(p, rule, mu.value);
    const double grown = p.photon_count + alpha * r.photons;
    p.radius2 *= grown / (p.photon_count + r.photons);
    p.photon_count = grown;
    tally.alpha_sum += alpha;
    ++tally.updated;
}

void finish_waiting_update(PixelStatistics& p, const AlphaRule& rule, double mu, UpdateTally& tally) {
    if (!p.waits_for_mu) return;
    const double alpha = alpha_by_rule(p, rule, mu);
    p.radius2 *= alpha;
    p.photon_count *= alpha;
    p.waits_for_mu = 0;
    tally.alpha_sum += alpha;
    ++tally.updated;
}

double pass_mu(const std::vector<PixelStatistics>& pixels, bool& any) {
    size_t counted = 0;
    const double mu = quantile_of(pixels.size(), [&](size_t i) { return pixels[i].s; }, 0.9, &counted);
    any = counted > 0;
    return mu;
}

double alpha_of(const PixelStatistics& p, const AlphaRule& rule, double mu) {
    return p.photon_count > 0 ? alpha_by_rule(p, rule, mu) : 0.0;
}

}  // namespace appm
