#include "settings.h"

#include <cmath>
#include <stdexcept>

namespace appm {

namespace {
[[noreturn]] void fail(const std::string& message) { throw std::invalid_argument("settings: " + message); }
bool strictly_inside_unit(double v) { return v > 0 && v < 1; }
}  // namespace

KernelKind parse_kernel(const std::string& name) {
    if (name == "EPANECHNIKOV") return KernelKind::Epanechnikov;
    if (name == "BIWEIGHT") return KernelKind::Biweight;
    fail("kernel must be 'EPANECHNIKOV' or 'BIWEIGHT', got '" + name + "'");
}

Methods parse_methods(const Settings& settings) {
    settings.validate();
    Methods m;
    m.alpha_mode = settings.alpha_mode == "ADAPTIVE" ? AlphaMode::Adaptive : AlphaMode::Fixed;
    m.gradient_scale = settings.gradient_scale == "PAPER"           ? GradientScale::Paper
                       : settings.gradient_scale == "DIMENSIONLESS" ? GradientScale::Dimensionless
                                                                    : GradientScale::Relative;
    m.kernel = parse_kernel(settings.kernel);
    m.direct_light = settings.direct_light == "SAMPLED" ? DirectLight::Sampled : DirectLight::Photons;
    m.indirect_light = settings.indirect_light == "FINAL_GATHER" ? IndirectLight::FinalGather : IndirectLight::Photons;
    return m;
}

void Settings::validate() const {
    if (photons_per_pass < 1) fail("photons_per_pass must be at least 1, got " + std::to_string(photons_per_pass));
    if (alpha_mode != "ADAPTIVE" && alpha_mode != "FIXED")
        fail("alpha_mode must be 'ADAPTIVE' or 'FIXED', got '" + alpha_mode + "'");
    if (!std::isfinite(beta) || beta < 0) fail("beta must be finite and >= 0, got " + std::to_string(beta));
    if (!strictly_inside_unit(alpha)) fail("alpha must be inside (0, 1), got " + std::to_string(alpha));
    if (!strictly_inside_unit(alpha_min) || !strictly_inside_unit(alpha_max) || alpha_min > alpha_max)
        fail("alpha_min and alpha_max must satisfy 0 < alpha_min <= alpha_max < 1, got " +
             std::to_string(alpha_min) + " and " + std::to_string(alpha_max));
    if (gradient_scale != "RELATIVE" && gradient_scale != "PAPER" && gradient_scale != "DIMENSIONLESS")
        fail("gradient_scale must be 'RELATIVE', 'PAPER' or 'DIMENSIONLESS', got '" + gradient_scale + "'");
    if (!std::isfinite(gradient_sigmas) || gradient_sigmas < 0)
        fail("gradient_sigmas must be finite and >= 0, got " + std::to_string(gradient_sigmas));
    parse_kernel(kernel);
    if (direct_light != "SAMPLED" && direct_light != "PHOTONS")
        fail("direct_light must be 'SAMPLED' or 'PHOTONS', got '" + direct_light + "'");
    if (indirect_light != "PHOTONS" && indirect_light != "FINAL_GATHER")
        fail("indirect_light must be 'PHOTONS' or 'FINAL_GATHER', got '" + indirect_light + "'");
    if (indirect_light == "FINAL_GATHER" && direct_light != "SAMPLED")
        fail("indirect_light 'FINAL_GATHER' needs direct_light 'SAMPLED' (with 'PHOTONS' every light is the photons')");
    if (!std::isfinite(initial_radius) || initial_radius < 0)
        fail("initial_radius must be finite and >= 0 (0 = automatic), got " + std::to_string(initial_radius));
    if (!std::isfinite(tile_stop_threshold) || tile_stop_threshold < 0)
        fail("tile_stop_threshold must be 0 (off) or positive, got " + std::to_string(tile_stop_threshold));
    if (tile_stop_threshold > 0 && !error_estimate)
        fail("tile_stop_threshold needs error_estimate (the tiles stop by their estimated error)");
    if (!std::isfinite(initial_radius_pixels) || initial_radius_pixels <= 0)
        fail("initial_radius_pixels must be positive, got " + std::to_string(initial_radius_pixels));
    if (max_bounces < 0 || max_bounces > 1024) fail("max_bounces must be 0 to 1024, got " + std::to_string(max_bounces));
    if (!std::isfinite(glossy_gather_roughness) || glossy_gather_roughness < 0 || glossy_gather_roughness > 2)
        fail("glossy_gather_roughness must be 0 to 2 (above 1: never gather on glossy), got " + std::to_string(glossy_gather_roughness));
    if (threads < 0) fail("threads must be >= 0 (0 = all cores), got " + std::to_string(threads));
}

}  // namespace appm
