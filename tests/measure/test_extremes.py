"""The engine must stay finite, non-negative, with radius > 0 and alpha inside its clamp at the extremes of every knob (beta, alpha clamps, photons per pass, passes, scene scale, light power); a failure means an overflow, an underflow or a frozen estimator."""
import numpy as np
import pytest

import adaptive_ppm_native as native
from adaptive_ppm_native import scenes


def assert_sane(r, alpha_min=None, alpha_max=None):
    if alpha_min is None:  # the engine's default clamp
        defaults = native.Settings()
        alpha_min, alpha_max = defaults.alpha_min, defaults.alpha_max
    assert np.isfinite(r.rgba).all(), f"{(~np.isfinite(r.rgba)).sum()} non-finite image values"
    assert (r.rgba >= 0).all(), f"{(r.rgba < 0).sum()} negative image values, min {r.rgba.min()}"
    assert np.isfinite(r.radius).all() and np.isfinite(r.count).all() and np.isfinite(r.s).all()
    updated = r.count > 0
    assert updated.any(), "no pixel ever received a photon"
    assert (r.radius[updated] > 0).all(), f"radius reached zero: min {r.radius[updated].min()}"
    a = r.alpha[updated]
    assert (a >= np.float32(alpha_min)).all() and (a <= np.float32(alpha_max)).all(), \
        f"alpha {a.min()}..{a.max()} outside [{alpha_min}, {alpha_max}]"


@pytest.mark.parametrize("gradient_scale", ["RELATIVE", "PAPER", "DIMENSIONLESS"])
@pytest.mark.parametrize("beta", [0.0, 1e-9, 0.7, 1e3, 1e9])
def test_beta_extremes(render, beta, gradient_scale):
    r = render(scenes.cornell_box(), 16, 20, alpha_mode="ADAPTIVE", beta=beta, gradient_scale=gradient_scale,
               photons_per_pass=2000)
    assert_sane(r)
    if beta == 0.0:  # beta 0 is standard PPM with alpha 0.5
        assert np.all(r.alpha[r.count > 0] == np.float32(0.5))


@pytest.mark.parametrize("alpha_min, alpha_max", [(1e-6, 1 - 1e-6), (0.5, 0.5), (0.94, 0.95), (0.05, 0.06)])
def test_alpha_clamps(render, alpha_min, alpha_max):
    # beta 1e9 drives the sigmoid to 0 or 1 everywhere: the clamp alone decides alpha.
    r = render(scenes.cornell_box(), 16, 30, alpha_mode="ADAPTIVE", beta=1e9, alpha_min=alpha_min,
               alpha_max=alpha_max, photons_per_pass=2000)
    assert_sane(r, alpha_min, alpha_max)


@pytest.mark.parametrize("alpha", [1e-6, 1 - 1e-6])
def test_fixed_alpha_limits(render, alpha):
    r = render(scenes.cornell_box(), 16, 30, alpha_mode="FIXED", alpha=alpha, photons_per_pass=2000)
    assert_sane(r, alpha, alpha)


def test_one_photon_per_pass(render):
    r = render(scenes.cornell_box(), 8, 300, photons_per_pass=1)
    assert_sane(r)


def test_ten_million_photons_in_one_pass(render):
    # The cheapest scene (one plane: about one ray segment per photon), both cores. Photons only: with
    # sampled direct light no photon is deposited on a lone plane (tests/engine/test_direct_light.py).
    r = render(scenes.lit_plane("POINT"), 8, 1, photons_per_pass=10_000_000, threads=0, direct_light="PHOTONS")
    assert_sane(r)
    assert r.stats["photons_emitted"] == 10_000_000


def test_ten_thousand_passes(render):
    r = render(scenes.cornell_box(), 8, 10_000, photons_per_pass=20, alpha_mode="ADAPTIVE", beta=0.7)
    assert_sane(r)
    assert r.stats["passes"] == 10_000


@pytest.mark.parametrize("gradient_scale", ["RELATIVE", "PAPER", "DIMENSIONLESS"])
@pytest.mark.parametrize("factor", [1e-4, 1e-3, 1e3, 1e4])
def test_scene_scale(render, factor, gradient_scale):
    base = render(scenes.cornell_box(), 16, 20, photons_per_pass=2000, gradient_scale=gradient_scale)
    r = render(scenes.scaled(scenes.cornell_box(), factor), 16, 20, photons_per_pass=2000,
               gradient_scale=gradient_scale)
    assert_sane(r)
    if gradient_scale in ("RELATIVE", "DIMENSIONLESS"):
        # s / mu and s * R are scale free and the photons are the same: the same alpha map and image up to
        # float32 rounding of the geometry (image measured: at most 2e-5 of the peak at 1e-4 and 1e4; 1e-3
        # allowed). The sigmoid's slope (up to beta / 4 = 1.4 at the default beta) amplifies the rounding of
        # s: alpha measured within 2.4e-3 at 1e-4 (5 of 256 pixels above 1e-3); 1e-2 allowed, far below the
        # 0.4 by which the unit moved the paper rule's mean alpha (issue 9). The paper's s has units
        # 1/length, so its alpha, and its image, legitimately change with scale.
        # A photon path through the glass sphere is chaotic: a Fresnel choice or a kernel's edge that one
        # scale's rounding puts on the other side sends one photon elsewhere, and that pixel's count and alpha
        # move by more than rounding (measured: up to 9 of 256 pixels, alpha by up to 0.04). So most pixels, not
        # all, must agree; a rule that depended on the unit moves them all.
        alpha_moved = np.abs(r.alpha - base.alpha) > 1e-2
        assert alpha_moved.mean() <= 0.05, f"{alpha_moved.sum()} of {alpha_moved.size} pixels changed their alpha"
        assert abs(float(r.alpha.mean()) - float(base.alpha.mean())) < 2e-3
        image_moved = np.abs(r.image - base.image).max(axis=-1) > 1e-3 * base.image.max()
        assert image_moved.mean() <= 0.05, f"{image_moved.sum()} of {image_moved.size} pixels changed"


@pytest.mark.parametrize("factor", [1e-10, 1e10])
def test_light_power(render, factor):
    base = render(scenes.cornell_box(), 16, 20, photons_per_pass=2000)
    r = render(scenes.with_light_power(scenes.cornell_box(), factor), 16, 20, photons_per_pass=2000)
    assert_sane(r)
    # The estimator is linear in power and s = |S_G| / S_L is scale free: the image scales exactly,
    # up to float32 rounding of the accumulated sums (relative 1e-4 allowed).
    np.testing.assert_allclose(r.image / np.float32(factor), base.image, rtol=1e-4, atol=1e-6 * base.image.max())
