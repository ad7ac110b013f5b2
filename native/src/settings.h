// Render settings, as the Python API and the Blender panel name them.
#pragma once
#include <cstdint>
#include <string>

namespace appm {

struct Settings {
    int64_t photons_per_pass = 100000;
    std::string alpha_mode = "ADAPTIVE";  // "ADAPTIVE": per-pixel alpha from beta; "FIXED": alpha
    double beta = 0.7;                    // 0 = standard PPM with alpha 0.5
    double alpha = 2.0 / 3.0;             // FIXED mode (2/3 minimises the asymptotic MSE)
    double alpha_min = 0.4;               // adaptive alpha clamp, strictly inside (0, 1): see below
    double alpha_max = 0.95;
    // Why 0.4: on the Cornell box (128^2, 25k photons, 40 passes, beta 0.7) an
    // alpha_min of 0.05 let 2.3% of the pixels' radii collapse into dark
    // speckles (their noisy s stays above mu, so they shrink every pass);
    // 0.4 leaves 0.02% with the same flat-region noise
    // (python -m adaptive_ppm_native.bench --clamps).
    std::string gradient_scale = "PAPER";  // "PAPER": s = |grad L| / L; "DIMENSIONLESS": s * R
    std::string kernel = "EPANECHNIKOV";   // or "BIWEIGHT"
    // "SAMPLED": direct light by one light sample and shadow ray per pixel and
    // pass, photons only from their second interaction on (indirect light and
    // caustics); "PHOTONS": all light from photons (the paper's method).
    std::string direct_light = "SAMPLED";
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

    // Throws std::invalid_argument naming the first bad setting.
    void validate() const;
};

// The GGX alpha from which glossy lobes gather: rounded as the materials' own
// alpha = roughness^2 (in float), so that a lobe at the threshold gathers.
inline float gather_alpha_of(const Settings& s) {
    float r = static_cast<float>(s.glossy_gather_roughness);
    return r * r;
}

}  // namespace appm
