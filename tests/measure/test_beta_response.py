"""Beta must act gradually: from 0 (alpha 1/2 exactly) the mean alpha must rise with every doubling of beta by more than the seeds' noise, with no step holding most of the rise; a failure means a cliff (the sigmoid saturating, as the paper's unit-dependent s did) or a plateau (beta doing nothing)."""
import numpy as np
import pytest

import adaptive_ppm_native as native
from adaptive_ppm_native import scenes

BETAS = (0.0, 0.35, 0.7, 1.4, 2.8, 5.6)  # 0, then doublings up to the soft maximum and the default beyond it
SEEDS = (0, 1, 2, 3)
SIZE, PASSES, PHOTONS = 24, 8, 4000


@pytest.fixture(scope="module")
def mean_alpha():
    """mean_alpha[beta] = per-seed mean alpha over the pixels that received photons (default rule)."""
    spec = scenes.cornell_box()
    scene, camera = spec.native_scene(), spec.native_camera(SIZE, SIZE)
    out = {}
    for beta in BETAS:
        values = []
        for seed in SEEDS:
            r = native.Renderer(scene, camera, native.Settings(photons_per_pass=PHOTONS, threads=1, seed=seed,
                                                               beta=beta))
            for _ in range(PASSES):
                r.run_pass()
            alpha, count = np.empty((SIZE, SIZE), np.float32), np.empty((SIZE, SIZE), np.float32)
            r.alpha(alpha)
            r.photon_count(count)
            assert (count > 0).sum() > SIZE * SIZE // 2
            if beta == 0.0:
                assert np.all(alpha[count > 0] == np.float32(0.5)), "beta 0 must be standard PPM, alpha 1/2"
            values.append(float(alpha[count > 0].mean()))
        out[beta] = np.array(values)
    return out


def test_the_default_scale_is_scale_free():
    assert native.Settings().gradient_scale == "RELATIVE"


def test_mean_alpha_rises_with_every_doubling(mean_alpha):
    for lo, hi in zip(BETAS, BETAS[1:]):
        step = mean_alpha[hi] - mean_alpha[lo]  # paired by seed: the same photons
        se = step.std(ddof=1) / np.sqrt(len(SEEDS))
        # Measured (24^2, 8 x 4000 photons): steps 0.02-0.13, seed spread below 0.005.
        assert step.mean() > 4 * se + 1e-3, f"beta {lo} -> {hi}: mean alpha moved {step.mean():.4f} +- {se:.4f}"


def soft_maximum() -> float:
    """The beta at which a flat pixel's alpha 1/(1 + e^-beta) meets Alpha Max (2.94 for the default 0.95).
    With the noise test nearly every pixel at this budget is flat (its s is noise), so the mean alpha
    follows that curve up to here; above it only the pixels with a significant gradient still move
    (test_mean_alpha_rises_with_every_doubling requires that they do)."""
    alpha_max = native.Settings().alpha_max
    return float(np.log(alpha_max / (1 - alpha_max)))


def test_no_cliff_and_no_plateau(mean_alpha):
    betas = [b for b in BETAS if b <= soft_maximum()]
    assert len(betas) >= 5
    means = np.array([mean_alpha[b].mean() for b in betas])
    steps = np.diff(means)
    rise = means[-1] - means[0]
    assert rise > 0.2, f"beta 0 -> {betas[-1]} moves mean alpha only by {rise:.3f}"
    # Measured (default rule, gradient_sigmas 2): steps 0.085, 0.079, 0.126, 0.134 up to 2.8 (19-32% of
    # the rise each), then 0.021 to 5.6.
    assert steps.max() < 0.5 * rise, f"a cliff: steps {np.round(steps, 3)} of a rise of {rise:.3f}"
    assert steps[1:].min() > 0.05 * rise, f"a plateau: steps {np.round(steps, 3)} of a rise of {rise:.3f}"
