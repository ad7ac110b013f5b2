"""If these fail, the same scene, settings and seed do not give a bitwise identical render (threads, order, or a hidden RNG)."""
import math

import numpy as np
import pytest

from ppm_testlib import (SceneBuilder, box_inward, camera, centered_quad, frame_looking, ppm, read_image,
                         read_map, settings, translation, uv_sphere)

RES = (24, 20)
PASSES = 6
MAPS = ("alpha", "radius", "s", "photon_count")


@pytest.fixture(scope="module")
def scene():
    """A small Cornell box: open front, emissive ceiling quad, a point light, a grey world, glass and mirror spheres.
    Six passes: the photons' sharing among emitters changes between them (photon_allocation.cpp)."""
    b = SceneBuilder()
    white = b.material("DIFFUSE", color=(0.75, 0.75, 0.75))
    red = b.material("DIFFUSE", color=(0.7, 0.1, 0.1))
    lamp = b.material("DIFFUSE", color=(0.5, 0.5, 0.5), emission=(8.0, 8.0, 8.0))
    glass = b.material("GLASS", color=(1, 1, 1), ior=1.5)
    mirror = b.material("MIRROR", color=(0.9, 0.9, 0.9))
    walls = box_inward((-1, -1, -1), (1, 1, 1))
    for k, (p, t) in enumerate(walls):
        if k == 5:
            continue  # open towards the camera (+z)
        b.mesh(p, t, red if k == 0 else white)
    b.mesh(*centered_quad((0, 0.99, 0), (0.3, 0, 0), (0, 0, -0.3)), lamp)
    b.mesh(*uv_sphere((-0.4, -0.6, -0.2), 0.35, 32, 16), glass)
    b.mesh(*uv_sphere((0.45, -0.65, 0.3), 0.3, 32, 16), mirror)
    b.light("POINT", translation((0.5, 0.6, 0.4)), 20.0)
    b.world = (0.05, 0.05, 0.05)  # with the lamp's two triangles and the light: four emitters for the light tree
    return b.build()


def cam():
    return camera(frame_looking((0, 0, 3.4), (0, 0, -1)), RES)


def render(scene, **kw):
    kw.setdefault("photons_per_pass", 20000)
    r = ppm.Renderer(scene, cam(), settings(**kw))
    for _ in range(PASSES):
        assert r.run_pass()
    return {"image": read_image(r), **{m: read_map(r, m) for m in MAPS}}


def assert_identical(a, b, what):
    for k in a:
        diff = a[k] != b[k]
        assert not diff.any(), f"{what}: {k} differs in {diff.sum()} values, first at {np.argwhere(diff)[0].tolist()}"


def test_same_seed_twice(scene, direct_light):
    # Exact equality: nothing in a render may depend on time, addresses or scheduling.
    assert_identical(render(scene, seed=5, direct_light=direct_light), render(scene, seed=5, direct_light=direct_light),
                     "same seed")


def test_threads_do_not_change_the_image(scene, direct_light):
    # 1 thread, all cores and more threads than cores: bitwise the same.
    one = render(scene, threads=1, direct_light=direct_light)
    assert_identical(one, render(scene, threads=0, direct_light=direct_light), "threads=1 vs threads=0")
    assert_identical(one, render(scene, threads=3, direct_light=direct_light), "threads=1 vs threads=3")


def test_beta_zero_is_fixed_alpha_one_half(scene, direct_light):
    # alpha = 1 / (1 + exp(0)) = 1/2 exactly, inside the default clamps: the same arithmetic as FIXED 0.5.
    adaptive = render(scene, alpha_mode="ADAPTIVE", beta=0.0, direct_light=direct_light)
    fixed = render(scene, alpha_mode="FIXED", alpha=0.5, direct_light=direct_light)
    assert_identical(adaptive, fixed, "beta=0 vs FIXED alpha=0.5")
    a = adaptive["alpha"][adaptive["photon_count"] > 0]
    assert a.size and np.all(a == np.float32(0.5))


def test_seed_changes_the_noise(scene, direct_light):
    # A different seed must give a different (independent) render; otherwise seeds are ignored.
    a = render(scene, seed=1, direct_light=direct_light)["image"]
    b = render(scene, seed=2, direct_light=direct_light)["image"]
    assert not np.array_equal(a, b)


def test_direct_light_modes_differ(scene):
    # The setting reaches the engine: sampled direct light gives another render of the same seed, with
    # fewer photons deposited (none at a first diffuse hit straight from a light).
    photons = ppm.Renderer(scene, cam(), ppm.Settings(photons_per_pass=20000, direct_light="PHOTONS"))
    sampled = ppm.Renderer(scene, cam(), ppm.Settings(photons_per_pass=20000, direct_light="SAMPLED"))
    assert photons.run_pass() and sampled.run_pass()
    assert not np.array_equal(read_image(photons), read_image(sampled))
    assert sampled.stats()["photons_deposited"] < photons.stats()["photons_deposited"]
    assert sampled.stats()["shadow_rays"] > 0 and photons.stats()["shadow_rays"] == 0


def test_renderers_share_a_scene(scene):
    # Two renderers of one Scene, interleaved pass by pass, give the same as one alone (no shared state).
    ref = render(scene, seed=9)
    r1 = ppm.Renderer(scene, cam(), ppm.Settings(seed=9, photons_per_pass=20000))
    r2 = ppm.Renderer(scene, cam(), ppm.Settings(seed=3, photons_per_pass=20000))
    for _ in range(PASSES):
        assert r1.run_pass() and r2.run_pass()
    assert_identical(ref, {"image": read_image(r1), **{m: read_map(r1, m) for m in MAPS}}, "interleaved")


def test_bottom_up_is_a_flip(scene):
    # image(bottom_up=True) is the same pixels with rows reversed, bitwise.
    r = ppm.Renderer(scene, cam(), ppm.Settings(photons_per_pass=5000))
    r.run_pass()
    top = np.zeros((r.height, r.width, 4), np.float32)
    bottom = np.zeros_like(top)
    r.image(top)
    r.image(bottom, bottom_up=True)
    assert np.array_equal(top[::-1], bottom)
