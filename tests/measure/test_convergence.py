"""Error against an analytic answer must fall with passes as theory says (RMSE ~ N^-alpha/2, -1/3 at alpha 2/3); a flatter curve means a frozen radius or a normalisation drift."""
import math

import numpy as np
import pytest

import adaptive_ppm_native as native
from adaptive_ppm_native import scenes

PASSES = (16, 64, 256, 1024)
SEEDS = (1, 2, 3, 4)
SIZE = 24
# Few photons per pass, so that a gather disk receives well under one photon per pass: the regime of
# the theory (independent photons). With many photons per pass the engine's Sobol photons are
# stratified inside each disk and the early passes beat the Poisson error, which flattens the curve
# over a short range of passes (measured: slope -0.18 at 20,000 photons per pass on this plane).
PHOTONS = 200


def point_light_radiance(spec, size):
    """Exact pixel values of scenes.lit_plane('POINT'): L = rho/pi * (P/4pi) * h / d^3 on z = 0,
    averaged over a 4x4 grid inside each pixel (the box filter), via the engine's camera rays."""
    camera = spec.native_camera(size, size)
    light = spec.lights[0]
    rho = spec.materials[0].color[0]
    h = light.matrix[2, 3]
    sub = (np.arange(4) + 0.5) / 4
    ys, xs, sy, sx = np.meshgrid(np.arange(size), np.arange(size), sub, sub, indexing="ij")
    o, d = camera.generate_rays((xs + sx).ravel().astype(np.float32), (ys + sy).ravel().astype(np.float32))
    o, d = np.asarray(o, np.float64), np.asarray(d, np.float64)
    p = o + (-o[:, 2] / d[:, 2])[:, None] * d
    dist = np.linalg.norm(p - light.matrix[:3, 3], axis=1)
    radiance = rho / math.pi * light.energy / (4 * math.pi) * h / dist ** 3
    return radiance.reshape(size, size, 16).mean(axis=2)


def furnace_radiance(spec, size):
    wall = spec.materials[0]
    return np.full((size, size), wall.emission[0] / (1 - wall.color[0]))


def slopes(spec, truth, alpha):
    """Least-squares slope of log RMSE against log passes, one per seed."""
    out = []
    for seed in SEEDS:
        errors = []
        renderer = native.Renderer(spec.native_scene(), spec.native_camera(SIZE, SIZE),
                                   native.Settings(alpha_mode="FIXED", alpha=alpha, photons_per_pass=PHOTONS,
                                                   direct_light="PHOTONS",  # the theory's estimate: all photons
                                                   seed=seed, threads=1))
        rgba = np.empty((SIZE, SIZE, 4), np.float32)
        done = 0
        for n in PASSES:
            while done < n:
                renderer.run_pass()
                done += 1
            renderer.image(rgba)
            errors.append(math.sqrt(float(np.mean((rgba[..., :3].mean(axis=2) - truth) ** 2))))
        out.append(np.polyfit(np.log(PASSES), np.log(errors), 1)[0])
    return np.array(out)


def pre_asymptotic_slope_deviation(alpha):
    """How far from its asymptote (alpha - 1 for the bias, -alpha / 2 for the spread) the least-squares slope over PASSES of each error term of Knaus and
    Zwicker's model lies, with the radius starting at its initial value: R_N^2 / R_1^2 =
    prod_{i<N} (i + alpha) / (i + 1) = Gamma(N + alpha) / (Gamma(N + 1) Gamma(1 + alpha)); the bias ~ the
    mean of R_i^2, the standard deviation ~ sqrt(sum 1 / R_i^2) / N. (The two terms' sum has a slope between
    theirs.)"""
    def r2(n):
        return math.exp(math.lgamma(n + alpha) - math.lgamma(n + 1) - math.lgamma(1 + alpha))
    bias = [sum(r2(i) for i in range(1, n + 1)) / n for n in PASSES]
    spread = [math.sqrt(sum(1 / r2(i) for i in range(1, n + 1))) / n for n in PASSES]
    return max(abs(np.polyfit(np.log(PASSES), np.log(term), 1)[0] - theory)
               for term, theory in ((bias, alpha - 1), (spread, -alpha / 2)))


@pytest.mark.parametrize("scene", ["point_plane", "furnace"])
def test_rmse_slope_matches_theory_for_alpha_two_thirds(scene):
    # Theory (Knaus and Zwicker): variance ~ N^-alpha and bias ~ N^(alpha-1), so RMSE ~ N^-1/3 at
    # alpha = 2/3. Tolerance from the noise: the slopes of independent seeds give a standard error
    # se; the mean must lie within 4 se of -1/3, plus twice the model's own pre-asymptotic deviation over
    # these passes (0.025: the first passes still carry the initial radius; twice, as the engine's radius
    # follows the model in expectation only, its photon counts being random). A flat curve (slope > -0.15)
    # fails.
    spec = scenes.lit_plane("POINT") if scene == "point_plane" else scenes.furnace(0.5, 0.5)
    truth = point_light_radiance(spec, SIZE) if scene == "point_plane" else furnace_radiance(spec, SIZE)
    s = slopes(spec, truth, 2.0 / 3.0)
    se = s.std(ddof=1) / math.sqrt(len(s))
    allowance = 2 * pre_asymptotic_slope_deviation(2.0 / 3.0)
    print(f"{scene}: slopes {np.round(s, 3)}, mean {s.mean():.3f}, se {se:.3f}, allowance {allowance:.3f}")
    assert s.mean() < -0.15, f"error curve is flat: slope {s.mean():.3f}"
    assert abs(s.mean() + 1.0 / 3.0) < 4 * se + allowance, f"slope {s.mean():.3f} +- {se:.3f}, theory -1/3"
