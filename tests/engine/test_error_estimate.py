"""If these fail, the per-pixel error estimate (error_estimate.h: the Error pass and Noise Threshold) does not
measure the image's error: its variance part disagrees with the spread of independent seeds, or its bias part
with the measured bias of a fixed-radius estimate against the closed form."""
import math

import numpy as np
import pytest

from ppm_testlib import SceneBuilder, camera, centered_quad, frame_looking, ppm, read_image, read_map, settings
from test_analytic_lights import (ALBEDO, POINT_POSITION, POINT_POWER, RES, film_points, plane_scene,
                                  reference_band, view_camera)

WEIGHTS = np.array([0.2126, 0.7152, 0.0722])  # the estimate is of the luminance
PHOTONS = 40000
# From 64 passes the estimate takes blocks of 16 passes (error_estimate.h): 4 blocks, 3 degrees of freedom.
PASSES = 64
SEEDS = range(1, 9)


def luminance(rgb):
    return rgb[..., :3] @ WEIGHTS


def render(scene, passes, seed, **kw):
    """A renderer that keeps the error estimate (unless kw says not to), after `passes` passes."""
    kw = {"error_estimate": True, **kw}
    r = ppm.Renderer(scene, view_camera(), settings(photons_per_pass=PHOTONS, seed=seed, threads=0, **kw))
    for _ in range(passes):
        assert r.run_pass()
    return r


def area_light_plane():
    """The plane under a 1 m square area light, 1.5 m up: no pixel in its penumbra, direct light only."""
    b = plane_scene()
    b.light("AREA", frame_looking((0.2, 0.1, 1.5), (0, 0, -1)), 200.0, area_size=(1.0, 1.0))
    return b.build()


def point_light_plane():
    b = plane_scene()
    b.light("POINT", frame_looking(POINT_POSITION, (0, 0, -1)), POINT_POWER)
    return b.build()


def block_ratios(estimated, empirical, block=4):
    """Ratio of the mean estimated to the mean empirical variance over each block x block tile: the tiles
    are nearly independent (the gather kernel spans about a pixel), so their spread gives the standard error
    of the whole image's ratio."""
    tiles = lambda a: a.reshape(RES // block, block, RES // block, block).mean((1, 3)).ravel()
    return tiles(estimated) / tiles(empirical)


def seed_variances(scene, direct_light):
    """Per pixel: the variance of the image's luminance over independent seeds, and the mean of the seeds'
    estimated variances."""
    images, variances = [], []
    for seed in SEEDS:
        r = render(scene, PASSES, seed, direct_light=direct_light, alpha_mode="FIXED", alpha=2 / 3,
                   initial_radius=0.1)
        images.append(luminance(read_image(r)))
        variances.append(read_map(r, "error_variance"))
    images, variances = np.array(images), np.array(variances)
    assert np.all(np.isfinite(variances)) and np.all(variances >= 0)
    return images.var(0, ddof=1), variances.mean(0)


def ratio_and_standard_error(estimated, empirical):
    ratios = block_ratios(estimated, empirical)
    return estimated.mean() / empirical.mean(), ratios.std(ddof=1) / math.sqrt(len(ratios))


@pytest.mark.parametrize("case", ["area light", "point light"])
def test_variance_part_matches_the_spread_of_independent_seeds(case):
    # Direct light from photons: the variance is the photons', which blocks of passes free from the
    # photons' Sobol sequence across passes.
    scene = area_light_plane() if case == "area light" else point_light_plane()
    empirical, estimated = seed_variances(scene, "PHOTONS")
    ratio, standard_error = ratio_and_standard_error(estimated, empirical)
    # 4 standard errors of the ratio, measured from the 64 tiles' spread (which holds both sides' noise:
    # the seeds' variance per pixel has 7 degrees of freedom, each estimate 3).
    assert abs(ratio - 1) < 4 * standard_error, (
        f"{case}: estimated/empirical variance {ratio:.3f}, standard error {standard_error:.3f}")


def test_variance_of_sampled_direct_light_matches_the_spread_of_independent_seeds():
    # Sampled direct light is one Sobol sequence across a pixel's passes; on a smooth field its mean
    # converges faster than even blocks of 16 passes show (measured 4.0x the variance at 64 passes). The
    # estimate models that convergence from the spreads of blocks of 4 and 16 (error_estimate.h); without
    # the model this reads 4.0, with the model's exponent unclamped 0.50.
    empirical, estimated = seed_variances(area_light_plane(), "SAMPLED")
    ratio, standard_error = ratio_and_standard_error(estimated, empirical)
    assert abs(ratio - 1) < 4 * standard_error, (
        f"estimated/empirical variance {ratio:.3f}, standard error {standard_error:.3f}")


def test_bias_part_matches_the_measured_bias_of_a_fixed_radius():
    # A point light 1.2 m over the plane: irradiance curved enough that a gather radius of 0.25 m reads
    # measurably low under the light and high farther out. alpha 0.9999 keeps the radius fixed (it shrinks
    # by under 0.1% in 64 passes), so the bias is that of one known kernel, and photons carry the direct
    # light, so that the photon estimate is all there is.
    radius = 0.25
    scene = point_light_plane()
    estimates, biases = [], []
    for seed in SEEDS:
        r = render(scene, PASSES, seed, direct_light="PHOTONS", alpha_mode="FIXED", alpha=0.9999,
                   initial_radius=radius)
        estimates.append(luminance(read_image(r)))
        biases.append(read_map(r, "bias"))
    estimates, biases = np.array(estimates), np.array(biases)

    def irradiance(p):
        v = POINT_POSITION - p
        d = np.linalg.norm(v, axis=-1)
        return POINT_POWER / (4 * math.pi) * (v[..., 2] / d) / d ** 2
    exact, _, _ = reference_band(irradiance)
    measured = estimates.mean(0) - luminance(exact)
    estimated = biases.mean(0)
    # Where the bias is largest: the pixels within 0.5 m of the light's foot (its Laplacian is most negative).
    centre = film_points(1)[:, :, 0, :2]
    near = np.linalg.norm(centre - POINT_POSITION[:2], axis=-1) < 0.5
    # The measured bias's noise: the seeds' standard deviation over sqrt(8) per pixel, and in the
    # region's mean over the region's pixels (correlated over about a kernel: 0.25 m, 2.7 pixels wide,
    # so counted as independent per 3 x 3 pixels); the estimate's noise is smaller (8 seeds of 64 passes).
    noise = math.sqrt(estimates.var(0, ddof=1)[near].mean() / len(SEEDS) / (near.sum() / 9))
    # The second-order expansion leaves O(R^4): (R / d)^2 = 4% of the bias at d = 1.2 m.
    assert estimated[near].mean() < 0 and measured[near].mean() < 0
    assert abs(estimated[near].mean() - measured[near].mean()) < 4 * noise + 0.05 * abs(measured[near].mean()), (
        f"bias near the light: estimated {estimated[near].mean():.5f}, measured {measured[near].mean():.5f} "
        f"(noise {noise:.5f})")


def test_without_the_error_estimate_the_image_is_the_same_and_the_state_smaller():
    # The error estimate's sums only watch the passes: a renderer that keeps none renders bitwise the
    # same image and maps, holds 72 bytes a pixel less, and says so when asked for an error.
    scene = point_light_plane()
    kept, lean = (render(scene, 12, 3, error_estimate=flag) for flag in (True, False))
    assert np.array_equal(read_image(kept), read_image(lean))
    for name in ("alpha", "radius", "s", "photon_count"):
        assert np.array_equal(read_map(kept, name), read_map(lean, name)), name
    bytes_per_pixel = {r: r.stats()["state_bytes_per_pixel"] for r in (kept, lean)}
    assert bytes_per_pixel[kept] - bytes_per_pixel[lean] == 72
    assert bytes_per_pixel[lean] == ppm.state_bytes_per_pixel(lean.settings) == ppm.state_bytes_per_pixel() == 64
    assert kept.error_estimate()["estimated"]
    for ask in (lean.error_estimate, lambda: read_map(lean, "error"), lambda: read_map(lean, "bias")):
        with pytest.raises(ValueError, match="keeps no error estimate"):
            ask()
    with pytest.raises(ValueError, match="tile_stop_threshold needs error_estimate"):
        ppm.Settings(error_estimate=False, tile_stop_threshold=0.05).validate()


def test_the_estimate_exists_from_two_passes():
    # After one pass the spread is unknown and each pixel's error is taken as its luminance (nothing can
    # stop on it); from pass 2 the single passes give it (error_estimate.h), so that Noise Threshold can
    # stop a scene that converges in a handful of passes.
    r = render(point_light_plane(), 1, 1)
    lit = luminance(read_image(r)) > 0
    assert not r.error_estimate()["estimated"]
    assert np.allclose(read_map(r, "error")[lit], luminance(read_image(r))[lit], rtol=1e-5)
    assert r.run_pass()
    estimate = r.error_estimate()
    assert estimate["estimated"] and 0 < estimate["relative"] < 0.5, estimate
    error = read_map(r, "error")
    assert np.all(np.isfinite(error)) and np.all(error >= 0)
    assert (error[lit] < luminance(read_image(r))[lit]).mean() > 0.9
