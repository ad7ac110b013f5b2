"""If these fail, the adaptive rule sends pixels whose gradient is only photon noise to the lower clamp
(their radius shrinks and their noise stays), or no longer sends a real edge there."""
import math

import numpy as np
import pytest

from ppm_testlib import SceneBuilder, camera, centered_quad, frame_looking, ppm, read_map, run

HEIGHT, DISC = 2.0, 1.4   # the spot's height and the radius of the lit disc it casts
RES, VIEW, R0 = 96, 3.2, 0.02
PASSES, PHOTONS = 100, 20000


@pytest.fixture(scope="module")
def spot_disc():
    """A plane under a spot with a hard cone (blend 0), seen from above in PHOTONS mode: inside the disc
    the light is nearly flat (it falls by cos^3, a relative gradient of at most 0.6 per unit, against a
    noise of order 1 / (R sqrt(N)), a few per unit with N of a few hundred photons), at its rim it jumps
    from full to zero (a real edge, a relative gradient of order 1 / R = 50 per unit). The rim band is 2.7% of the pixels with photons, so
    the top 10% of s (the old rule's low-alpha pixels) is mostly flat pixels with loud noise."""
    b = SceneBuilder()
    m = b.material("DIFFUSE", color=(0.8, 0.8, 0.8))
    b.mesh(*centered_quad((0, 0, 0), (2, 0, 0), (0, 2, 0)), m)
    b.light("SPOT", frame_looking((0, 0, HEIGHT), (0, 0, -1)), 300.0, spot_size=2 * math.atan(DISC / HEIGHT),
            spot_blend=0.0)
    cam = camera(frame_looking((0, 0, 5), (0, 0, -1)), (RES, RES), projection="ORTHOGRAPHIC", ortho_scale=VIEW)
    c = (np.arange(RES) + 0.5) / RES * VIEW - VIEW / 2
    x, y = np.meshgrid(c, -c)
    return b.build(), cam, np.hypot(x, y)


def _low_alpha_fractions(spot_disc, **settings):
    scene, cam, d = spot_disc
    _, r = run(scene, cam, PASSES, photons_per_pass=PHOTONS, initial_radius=R0, direct_light="PHOTONS",
               threads=1, **settings)
    alpha, photons = read_map(r, "alpha"), read_map(r, "photon_count")
    flat = (photons > 0) & (d < DISC - 3 * R0 - VIEW / RES)  # inside the disc, kernel and pixel clear of the rim
    rim = np.abs(d - DISC) < R0 / 2
    low = alpha <= ppm.Settings().alpha_min + 1e-6
    assert flat.sum() > 4000 and rim.sum() > 100
    return low[flat].sum(), flat.sum(), low[rim].mean()


def test_noise_is_not_detail_but_an_edge_is(spot_disc):
    sigmas = ppm.Settings().gradient_sigmas
    assert sigmas > 0, "the default rule must test the gradient against its own noise"
    raw_count, flat, raw_rim = _low_alpha_fractions(spot_disc, gradient_sigmas=0.0)
    count, flat_, rim = _low_alpha_fractions(spot_disc)
    # The raw s sends about 4% of the flat pixels (190 of 4824) to the lower clamp. That count is binomial
    # (standard deviation about 14), so a tenth of it is more than 10 standard deviations away: the
    # test against the gradient's own standard error keeps nearly all of them smooth.
    assert raw_count > 0.02 * flat, f"raw s: only {raw_count} of {flat} flat pixels at alpha_min"
    assert count < raw_count / 10, f"{count} of {flat_} flat pixels at alpha_min (raw s: {raw_count})"
    # The rim: 156 pixels, binomial standard deviation below 4 percentage points at these fractions
    # (measured 0.79 with the raw s, 0.91 with the default): the real edge still shrinks fast.
    assert rim > 0.6, f"only {rim:.2f} of the rim pixels at alpha_min (raw s: {raw_rim:.2f})"


def test_beta_zero_ignores_the_noise_test(spot_disc):
    scene, cam, _ = spot_disc
    _, r = run(scene, cam, 5, photons_per_pass=PHOTONS, initial_radius=R0, direct_light="PHOTONS", threads=1,
               beta=0.0, gradient_sigmas=3.0)
    alpha = read_map(r, "alpha")[read_map(r, "photon_count") > 0]
    assert alpha.size > 1000 and np.all(alpha == 0.5)
