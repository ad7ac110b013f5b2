// Render settings, as the Python API and the Blender panel name them.
#pragma once
#include <cstdint>
#include <string>

#include "kernels.h"

namespace appm {

struct Settings {
    int64_t photons_per_pass = 100000;
    std::string alpha_mode = "ADAPTIVE";  // "ADAPTIVE": per-pixel alpha from beta; "FIXED": alpha
    // 0 = standard PPM with alpha 0.5. 5.6 (with the RELATIVE scale): flat
    // regions at alpha_max, the top 10% of s at alpha_min where the gradient is
    // more than its noise (gradient_sigmas). Measured at 256^2
    // with sampled direct light (measure.trade, README): error falls with
    // beta from 0.7 to 5.6 and barely moves beyond (5.6 is the knee of mean
    // alpha against beta, measure.beta_response).
    double beta = 5.6;
    double alpha = 2.0 / 3.0;             // FIXED mode (2/3 minimises the asymptotic MSE)
    double alpha_min = 0.5;               // adaptive alpha clamp, strictly inside (0, 1): see below
    double alpha_max = 0.95;
    // Why 0.5: a low alpha_min lets pixels whose noisy s stays above mu shrink
    // every pass into dark speckles (Cornell box, 128^2: 2.3% of the pixels at
    // 0.05, 0.02% at 0.4; python -m adaptive_ppm_native.bench --clamps). At
    // 256^2 and 10M photons the error kept falling as alpha_min rose from 0.4
    // to 0.7 and 0.8; 0.5 is the highest that keeps beta 0 exactly standard
    // PPM (alpha 1/2 is inside the clamp).
    // "RELATIVE": beta (s / mu - 1), scale-free (the same alpha map in mm, m or km);
    // "PAPER": beta (s - mu), s = |grad L| / L in 1/length (depends on the unit);
    // "DIMENSIONLESS": beta (s R - mu), mu the percentile of s R.
    std::string gradient_scale = "RELATIVE";
    // The adaptive rule uses only the part of |grad L| above this many standard
    // errors of its own estimate (the spread of the passes' gradients): a flat
    // pixel whose s is noise is not sent to alpha_min. 0: the raw s. Measured at
    // 256^2 with sampled direct light (measure.trade, README): with 2, beta 5.6
    // beats fixed alpha 0.5, 2/3 and 0.9 in every region of both Figure-1
    // scenes and ties 0.95 where it does not beat it; 0 loses to 0.9 by about
    // 20% in the Cornell box's flat and indirect regions, 1 loses to 0.95 by
    // 1-2% there, 3 gives up most of the caustic's gain.
    double gradient_sigmas = 2;
    std::string kernel = "EPANECHNIKOV";   // or "BIWEIGHT"
    // "SAMPLED": direct light by one light sample and shadow ray per pixel and
    // pass, photons only from their second interaction on (indirect light and
    // caustics); "PHOTONS": all light from photons (the paper's method).
    std::string direct_light = "SAMPLED";
    // With sampled direct light: "PHOTONS": the visible points gather every
    // photon (indirect light and caustics); "FINAL_GATHER": each visible point
    // sends one ray by its BSDF and reads the light where it lands (that
    // point's own light sample and this pass's photons, final_gather.h), and
    // gathers only the caustic photons itself.
    std::string indirect_light = "PHOTONS";
    double initial_radius = 0;             // 0 = from the pixel footprint; > 0 world units
    double initial_radius_pixels = 2.0;    // footprint multiple for the automatic radius
    int max_bounces = 12;                  // camera (mirror, glass) and photon path depth
    // Camera paths continue through glossy lobes of smaller Blender roughness
    // (by sampling them, like a mirror) and make their visible point on rougher
    // ones, where photons are gathered with the BSDF. Measured choice:
    // README.md, "Where camera paths stop on glossy surfaces".
    // Above 1: continue through every glossy lobe.
    double glossy_gather_roughness = 0.5;
    uint64_t seed = 0;
    int threads = 0;  // 0 = all cores
    bool transparent_background = false;  // film_transparent: background alpha 0
    // Noise Threshold's per-pixel part: from kTileStopMinPasses on, 16x16
    // tiles stop tracing camera paths and gathering by the plan of least cost
    // that brings the image's relative error to this (finished_tiles in
    // error_estimate.h; the photons stay global); 0 = every pixel renders
    // every pass. Measured not to pay, so the add-on does not set it.
    double tile_stop_threshold = 0;
    // Keep the per-pixel sums of the error estimate (error_estimate.h: 72 bytes a
    // pixel, on top of 64): error_estimate(), the error maps and the tile stop read
    // them. Off unless asked: the add-on asks only for Noise Threshold and the Error pass.
    bool error_estimate = false;
    // Keep each pass's sums per pixel (60 bytes a pixel more) so that cancel() stops a pass at once
    // wherever it is. Without it a pass of one photon batch updates the pixels in its sweep, which
    // then runs to its end (Renderer::run_pass). The viewport, which restarts at every change of
    // the view, sets it.
    bool prompt_cancel = false;

    // Throws std::invalid_argument naming the first bad setting.
    void validate() const;
};

// The settings that choose a method by name, parsed once (parse_methods):
// every pass reads these, never the names.
enum class AlphaMode { Adaptive, Fixed };
enum class GradientScale {
    Relative,       // "RELATIVE": z = beta (s / mu - 1); no unit, so scale-free
    Paper,          // "PAPER": z = beta (s - mu), s in 1/length: depends on the scene's unit
    Dimensionless,  // "DIMENSIONLESS": z = beta (s R - mu), mu the percentile of s R
};
enum class DirectLight { Sampled, Photons };
enum class IndirectLight { Photons, FinalGather };

struct Methods {
    AlphaMode alpha_mode = AlphaMode::Adaptive;
    GradientScale gradient_scale = GradientScale::Relative;
    KernelKind kernel = KernelKind::Epanechnikov;
    DirectLight direct_light = DirectLight::Sampled;
    IndirectLight indirect_light = IndirectLight::Photons;
};

// Validates every setting (std::invalid_argument naming the first bad one) and parses the names.
Methods parse_methods(const Settings& settings);
KernelKind parse_kernel(const std::string& name);

// Which estimator counts light that reached a surface after `scatterings`
// scatterings since it left its emitter (0: straight from the emitter).
// The one rule the camera pass, the direct-light step and the photon pass
// all ask, so that no light is counted twice or left out: with sampled
// direct light, the light samples count what comes straight from an emitter
// and the photons (gathered, or read by the final gather) everything after;
// otherwise the photons count all of it.
enum class Estimator { LightSamples, Photons };
inline Estimator estimator_of(const Methods& m, int scatterings) {
    return m.direct_light == DirectLight::Sampled && scatterings == 0 ? Estimator::LightSamples : Estimator::Photons;
}
inline bool samples_direct_light(const Methods& m) { return estimator_of(m, 0) == Estimator::LightSamples; }
inline bool gathers_finally(const Methods& m) { return m.indirect_light == IndirectLight::FinalGather; }

// The GGX alpha from which glossy lobes gather: rounded as the materials' own
// alpha = roughness^2 (in float, as alpha_of_roughness, but not clamped:
// above 1 no glossy lobe gathers), so that a lobe at the threshold gathers.
inline float gather_alpha_of(const Settings& s) {
    float r = static_cast<float>(s.glossy_gather_roughness);
    return r * r;
}

}  // namespace appm
