"""If these fail, extreme settings or scenes produce NaN, infinity, negative values, frozen radii or a scale-dependent image."""
import math

import numpy as np
import pytest

from ppm_testlib import (SceneBuilder, assert_valid_render, box_outward, camera, centered_quad, frame_looking,
                         ppm, read_image, read_map, run)


def lit_plane(strength_scale=1.0):
    """A 4 x 4 plane with a box on it, lit by a spot (narrow: part of the view gets no photons) and a point."""
    b = SceneBuilder()
    m = b.material("DIFFUSE", color=(0.7, 0.6, 0.5))
    b.mesh(*centered_quad((0, 0, 0), (2, 0, 0), (0, 2, 0)), m)
    b.meshes(box_outward((-0.3, -0.3, 0), (0.3, 0.3, 0.6)), m)
    b.light("SPOT", frame_looking((0.5, 0.2, 2.0), (0, 0, -1)), 300.0 * strength_scale,
            spot_size=math.radians(50), spot_blend=0.3)
    b.light("AREA", frame_looking((-1.0, 0.5, 1.5), (0.3, 0, -1)), 40.0 * strength_scale, area_size=(0.5, 0.5))
    return b


def persp_camera(res=(24, 24), scale=1.0):
    return camera(frame_looking((0, -3.5, 3.0), (0, 3.5, -3.0)), res, scale=scale, lens=35.0)


@pytest.fixture(scope="module")
def plane_scene():
    return lit_plane().build()


@pytest.mark.parametrize("beta", [1e-9, 1e9])
def test_beta_extremes(plane_scene, beta):
    # beta 1e-9: beta (s - mu) is at most 1e-9 * 1e4 here, so alpha = 1/2 within 1e-4.
    # beta 1e9: the sigmoid is a step at mu: a pixel the last pass updated gets the default alpha_min above
    # mu, alpha_max below (1/2 = alpha_min at s == mu exactly). On the raw s (gradient_sigmas 0): with the
    # default noise test, this budget's gradients are all noise and every pixel is below mu
    # (tests/engine/test_gradient_noise.py checks that mechanism).
    r = ppm.Renderer(plane_scene, persp_camera(), ppm.Settings(photons_per_pass=20000, beta=beta, gradient_sigmas=0.0))
    for _ in range(19):
        assert r.run_pass()
    count_before, s_before = read_map(r, "photon_count"), read_map(r, "s")
    mu_applied = r.stats()["mu"]  # a pass's alpha uses the mu of the pass before (the last tile gives its own)
    assert r.run_pass()
    assert_valid_render(r)
    count = read_map(r, "photon_count")
    if beta < 1:
        a = read_map(r, "alpha")[count > 0]  # every pass's alpha is 1/2
        assert a.size > 100 and np.all(np.abs(a - 0.5) < 1e-4), f"alpha in [{a.min()}, {a.max()}]"
        return
    updated = count > count_before  # the pixels the last pass updated, with the previous pass's mu
    a = read_map(r, "alpha")[updated]
    assert a.size > 100
    defaults = ppm.Settings()
    s, mu = read_map(r, "s"), r.stats()["mu"]
    # mu is the 90th percentile (rank ceil(0.9 n)) of s over the pixels with photon energy (here those with
    # photons: every material has an albedo); the map holds s in float32, which keeps the order.
    energy = np.sort(s[count > 0])
    assert np.float32(mu) == energy[int(np.ceil(0.9 * energy.size)) - 1]
    # Exact, but for the pixels whose float32 s is within its rounding (2^-24 relative, twice) of the mu
    # their alpha used.
    s = s[updated]
    above, below = s > mu_applied * (1 + 2 ** -23), s < mu_applied * (1 - 2 ** -23)
    assert np.all(a[above] == np.float32(defaults.alpha_min)) and np.all(a[below] == np.float32(defaults.alpha_max))
    assert np.all((a >= np.float32(defaults.alpha_min)) & (a <= np.float32(defaults.alpha_max)))
    # mu_applied is the previous pass's own percentile: at most 10% of that pass's pixels with energy lay
    # above it. And the step is there to see in the last pass.
    before = s_before[count_before > 0]
    assert (before > mu_applied * (1 + 2 ** -23)).sum() <= before.size - np.ceil(0.9 * before.size)
    assert 0 < above.sum() and below.sum() > 0.5 * a.size


def test_the_first_pass_shrinks_by_the_alpha_of_its_own_mu(plane_scene):
    # A pass's alpha uses the mu of the pass before; the first has none, so its pixels wait for its own
    # (exact: N = 0, so R'^2 = alpha R^2). With a step sigmoid at mu, the radius of a pixel with photons
    # shrinks by alpha_min above this pass's mu and by alpha_max below it.
    radius = 0.05
    r = ppm.Renderer(plane_scene, persp_camera(), ppm.Settings(photons_per_pass=20000, beta=1e9, gradient_sigmas=0.0,
                                                               initial_radius=radius))
    assert r.run_pass()
    defaults = ppm.Settings()
    s, count, shrunk = read_map(r, "s"), read_map(r, "photon_count"), read_map(r, "radius")
    mu, energy = r.stats()["mu"], count > 0
    ratio = (shrunk[energy] / np.float32(radius)) ** 2
    above, below = s[energy] > mu * (1 + 2 ** -23), s[energy] < mu * (1 - 2 ** -23)
    assert above.sum() > 0 and below.sum() > 0.5 * energy.sum()
    assert np.allclose(ratio[above], defaults.alpha_min, rtol=1e-6)
    assert np.allclose(ratio[below], defaults.alpha_max, rtol=1e-6)
    assert np.allclose(read_map(r, "alpha")[energy][above], defaults.alpha_min, rtol=1e-6)
    assert np.all(shrunk[~energy & (shrunk > 0)] == np.float32(radius))  # no photons: no shrink


def test_alpha_clamps_at_their_limits(plane_scene):
    # Clamps just inside (0, 1) with a step sigmoid: both are reached, nothing leaves [alpha_min, alpha_max],
    # radii stay > 0 after 100 passes (alpha near 0 shrinks them by up to sqrt(1e-6) per pass).
    lo, hi = 1e-6, 1 - 1e-6
    # On the raw s (gradient_sigmas 0), so that the step sends the top 10% to alpha_min.
    img, r = run(plane_scene, persp_camera(), 100, photons_per_pass=3000, beta=1e9, alpha_min=lo, alpha_max=hi,
                 gradient_sigmas=0.0)
    assert_valid_render(r, img)
    a = read_map(r, "alpha")[read_map(r, "photon_count") > 0]
    assert np.all((a >= np.float32(lo)) & (a <= np.float32(hi)))
    assert np.isclose(a, lo, rtol=1e-3).any() and np.isclose(a, hi, atol=1e-6).any()


@pytest.mark.parametrize("alpha", [1e-6, 1 - 1e-6])
def test_fixed_alpha_extremes(plane_scene, alpha):
    img, r = run(plane_scene, persp_camera(), 100, photons_per_pass=3000, alpha_mode="FIXED", alpha=alpha)
    assert_valid_render(r, img)
    assert img[..., :3].max() > 0


def test_equal_clamps_are_a_fixed_alpha(plane_scene):
    # alpha_min = alpha_max = 0.3 forces alpha = 0.3 wherever photons arrived: the same arithmetic as
    # FIXED 0.3, so equal up to float rounding (1e-6 relative, far below any noise).
    a, ra = run(plane_scene, persp_camera(), 10, photons_per_pass=5000, alpha_min=0.3, alpha_max=0.3)
    f, rf = run(plane_scene, persp_camera(), 10, photons_per_pass=5000, alpha_mode="FIXED", alpha=0.3)
    np.testing.assert_allclose(a, f, rtol=1e-6, atol=0)
    np.testing.assert_allclose(read_map(ra, "radius"), read_map(rf, "radius"), rtol=1e-6)


def test_one_photon_per_pass(plane_scene):
    img, r = run(plane_scene, persp_camera(), 300, photons_per_pass=1)
    assert_valid_render(r, img)
    assert r.stats()["photons_emitted"] == 300


def test_ten_thousand_passes():
    # 10,000 passes of 16 photons on a 4 x 4 image: the state stays finite and R > 0; the radius only
    # ever shrinks, and where photons arrived it has shrunk.
    b = lit_plane()
    scene = b.build()
    cam = persp_camera((4, 4))
    r = ppm.Renderer(scene, cam, ppm.Settings(photons_per_pass=16, initial_radius=0.3))
    for _ in range(10000):
        assert r.run_pass()
    assert r.passes == 10000 and r.stats()["passes"] == 10000
    assert_valid_render(r)
    rad = read_map(r, "radius")
    n = read_map(r, "photon_count")
    assert np.all(rad <= 0.3 * (1 + 1e-6))
    assert np.all(rad[n > 0] < 0.3)


@pytest.mark.parametrize("k", [1e-8, 1e8])
def test_light_power_scales_the_image(k):
    # Same seed: the photon paths do not depend on power and s = |grad L|/L is scale-free, so every
    # radius is the same and image(k P) = k image(P) up to float rounding. Float32 photon powers round
    # differently (6e-8) after scaling, moving s by ~1e-7 relative and alpha by beta * s * 1e-7 < 1e-5
    # (s < 100 here): allow 1e-4 relative. A fixed-point accumulator losing bits would be far off.
    cam = persp_camera()
    base, r1 = run(lit_plane().build(), cam, 10, photons_per_pass=5000)
    scene_k = lit_plane(k).build()
    scaled, rk = run(scene_k, cam, 10, photons_per_pass=5000)
    assert_valid_render(rk, scaled)
    assert scene_k.total_power == pytest.approx(k * lit_plane().build().total_power, rel=1e-5)
    np.testing.assert_allclose(scaled[..., :3] / k, base[..., :3], rtol=1e-4, atol=1e-30)
    np.testing.assert_array_equal(scaled[..., 3], base[..., 3])
    np.testing.assert_allclose(read_map(rk, "radius"), read_map(r1, "radius"), rtol=1e-4)


def emissive_room():
    """Floor, a box and an emissive quad overhead (radiance is scale-free), plus a sun (irradiance too)."""
    b = SceneBuilder()
    m = b.material("DIFFUSE", color=(0.7, 0.7, 0.7))
    lamp = b.material("DIFFUSE", color=(0, 0, 0), emission=(5.0, 5.0, 5.0))
    b.mesh(*centered_quad((0, 0, 0), (2, 0, 0), (0, 2, 0)), m)
    b.meshes(box_outward((-0.4, -0.4, 0), (0.4, 0.4, 0.8)), m)
    b.mesh(*centered_quad((0.5, 0.5, 2.0), (0.5, 0, 0), (0, -0.5, 0)), lamp)  # normal -z
    b.light("SUN", frame_looking((0, 0, 5), (0.4, 0.3, -1)), 2.0)
    return b


@pytest.mark.parametrize("gradient_scale", ["RELATIVE", "DIMENSIONLESS"])
@pytest.mark.parametrize("scale", [1e-3, 1e3])
def test_scene_scale_free(scale, gradient_scale):
    # Everything scaled (geometry, lights, camera, clip planes; automatic radius): with a scale-free
    # gradient scale (the default s / mu, or s * R) the image is the same. Float32 rounding of the scaled
    # geometry differs, so compare with the noise: the RMS difference must be below 1/10 of the RMS
    # difference between two seeds.
    b = emissive_room()
    kw = dict(photons_per_pass=8000, gradient_scale=gradient_scale)
    ref, _ = run(b.build(), persp_camera(), 12, seed=0, **kw)
    other_seed, _ = run(b.build(), persp_camera(), 12, seed=1, **kw)
    scaled, r = run(b.build(scale), persp_camera(scale=scale), 12, seed=0, **kw)
    assert_valid_render(r, scaled)
    noise = np.sqrt(np.mean((ref[..., :3] - other_seed[..., :3]) ** 2))
    diff = np.sqrt(np.mean((scaled[..., :3] - ref[..., :3]) ** 2))
    assert noise > 0
    assert diff <= 0.1 * noise, f"scaled by {scale}: RMS difference {diff:.3g}, seed-to-seed noise {noise:.3g}"


@pytest.mark.parametrize("scale", [1e-3, 1e3])
def test_scene_scale_paper(scale):
    # The paper's s has units 1/length, so the image may change, but it must stay finite and lit.
    b = emissive_room()
    img, r = run(b.build(scale), persp_camera(scale=scale), 12, photons_per_pass=8000, gradient_scale="PAPER")
    assert_valid_render(r, img)
    assert img[..., :3].mean() > 0


def test_regions_without_photons():
    # Orthographic view of a plane lit only by a narrow spot at (1, 0): pixels farther from the lit disk
    # (radius 2 tan 15 deg = 0.54) than 2 initial radii plus a pixel diagonal receive no photon at all,
    # so they are exactly 0 with alpha 1, N = 0 and the initial radius; nothing is NaN.
    b = SceneBuilder()
    m = b.material("DIFFUSE", color=(0.8, 0.8, 0.8))
    b.mesh(*centered_quad((0, 0, 0), (2, 0, 0), (0, 2, 0)), m)
    b.light("SPOT", frame_looking((1.0, 0, 2.0), (0, 0, -1)), 100.0, spot_size=math.radians(30), spot_blend=0.0)
    scene = b.build()
    res, view, R0 = 32, 5.0, 0.1  # the view [-2.5, 2.5]^2 includes background around the plane
    cam = camera(frame_looking((0, 0, 5), (0, 0, -1)), (res, res), projection="ORTHOGRAPHIC", ortho_scale=view)
    img, r = run(scene, cam, 20, photons_per_pass=20000, initial_radius=R0)
    assert_valid_render(r, img)
    c = (np.arange(res) + 0.5) / res * view - view / 2
    X, Y = np.meshgrid(c, -c)
    on_plane = (np.abs(X) < 2 - 0.1) & (np.abs(Y) < 2 - 0.1)
    background = (np.abs(X) > 2 + 0.1) | (np.abs(Y) > 2 + 0.1)
    dark = on_plane & (np.hypot(X - 1.0, Y) > 2 * math.tan(math.radians(15)) + 2 * R0 + view / res * 1.5)
    lit = on_plane & (np.hypot(X - 1.0, Y) < 0.4)
    assert dark.sum() > 100 and lit.sum() > 10
    assert np.all(img[dark][:, :3] == 0) and np.all(img[dark][:, 3] == 1)
    assert np.all(img[lit][:, :3] > 0)
    assert np.all(read_map(r, "photon_count")[dark] == 0)
    np.testing.assert_allclose(read_map(r, "radius")[dark], R0, rtol=1e-6)
    assert np.all(img[background][:, :3] == 0) and np.all(img[background][:, 3] == 1)
    # with a transparent film the background is (0, 0, 0, 0) and the plane stays opaque
    img_t, rt = run(scene, cam, 2, photons_per_pass=20000, initial_radius=R0, transparent_background=True)
    assert np.all(img_t[background] == 0)
    assert np.all(img_t[on_plane][:, 3] == 1)


def test_scene_without_light():
    # No light at all: a black image, has_light False and a warning; never NaN.
    b = SceneBuilder()
    m = b.material("DIFFUSE")
    b.mesh(*centered_quad((0, 0, 0), (2, 0, 0), (0, 2, 0)), m)
    scene = b.build()
    assert scene.light_count == 0 and scene.total_power == 0
    img, r = run(scene, persp_camera(), 3, photons_per_pass=1000)
    assert_valid_render(r, img)
    assert np.all(img[..., :3] == 0)
    st = r.stats()
    assert st["has_light"] is False and len(st["warnings"]) >= 1
