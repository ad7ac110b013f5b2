"""If these fail, a pass traces photons that no visible point can gather for good (Blender's default cube:
with sampled direct light a convex object alone has no indirect light, and the photons were 40% of its
pass), or it stops tracing them where they do light what the camera sees, or the image changes because of
it (photon_allocation.cpp: after 2 passes with none of their photons gathered, a pass traces a 64th of
Photons per Pass, until one is gathered again)."""
import numpy as np

from ppm_testlib import SceneBuilder, box_outward, camera, centered_quad, frame_looking, ppm, read_image, translation

RES = (24, 16)
IDLE_PASSES, PROBE_DIVISOR = 2, 64


def lone_cube(floor=False):
    """A diffuse cube lit by a point light, seen from above; (floor) over a floor, which the cube's bounce
    light reaches."""
    b = SceneBuilder()
    grey = b.material("DIFFUSE", color=(0.6, 0.6, 0.6))
    b.meshes(box_outward((-0.5, -0.5, 0.0), (0.5, 0.5, 1.0)), grey)
    if floor:
        b.mesh(*centered_quad((0, 0, 0), (4, 0, 0), (0, 4, 0)), grey)
    b.light("POINT", translation((1.5, -1.0, 3.0)), 200.0)
    return b.build()


def view():
    return camera(frame_looking((2.5, -3.5, 3.0), (-2.5, 3.5, -2.5)), RES)


def photon_history(scene, passes, photons, **settings):
    """Per pass: (photons traced, photons gathered), and the renderer."""
    r = ppm.Renderer(scene, view(), ppm.Settings(photons_per_pass=photons, seed=3, **settings))
    traced, used, last_used = [], [], 0
    for _ in range(passes):
        assert r.run_pass()
        s = r.stats()
        traced.append(s["photons_last_pass"])
        used.append(s["photons_used"] - last_used)
        last_used = s["photons_used"]
    assert sum(traced) == r.stats()["photons_emitted"]
    return np.array(traced), np.array(used), r


def expected_counts(used, photons):
    """What the rule traces in each pass, from the photons gathered in the passes before it."""
    counts, idle = [], 0
    for gathered in used:
        counts.append(photons if idle < IDLE_PASSES else max(1, photons // PROBE_DIVISOR))
        idle = idle + 1 if gathered == 0 else 0
    return np.array(counts)


def test_a_lone_convex_cube_probes_with_a_64th_of_the_photons_and_renders_the_same_image():
    traced, used, r = photon_history(lone_cube(), 8, 20000)
    assert (used == 0).all(), used  # nothing for a photon to light that the camera sees
    assert list(traced) == [20000, 20000] + [20000 // 64] * 6, traced
    # The image is the sampled direct light's alone, as without any photon (max bounces 0: none traced).
    direct = ppm.Renderer(lone_cube(), view(), ppm.Settings(photons_per_pass=20000, seed=3, max_bounces=0))
    for _ in range(8):
        assert direct.run_pass()
    assert direct.stats()["photons_emitted"] == 0
    np.testing.assert_array_equal(read_image(r), read_image(direct))


def test_photons_that_light_what_the_camera_sees_are_all_traced_every_pass():
    for direct_light in ("SAMPLED", "PHOTONS"):
        traced, used, _ = photon_history(lone_cube(floor=True), 6, 20000, direct_light=direct_light)
        assert (used > 0).all(), (direct_light, used)
        assert (traced == 20000).all(), (direct_light, traced)


def test_probing_stops_at_the_first_photon_gathered():
    # The floor's indirect light from a few photons a pass: some passes gather none of theirs, some do, so the
    # rule both starts probing and returns to every photon; each pass follows it from the passes before.
    photons = 256
    traced, used, _ = photon_history(lone_cube(floor=True), 400, photons)
    np.testing.assert_array_equal(traced, expected_counts(used, photons))
    probe = traced < photons
    assert probe.any() and (~probe[1:] & probe[:-1]).any(), (traced, used)  # probing began and ended
