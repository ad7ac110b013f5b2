"""If these fail, a pass traces photons that no visible point can gather for good (Blender's default cube:
with sampled direct light a convex object alone has no indirect light, and the photons were 40% of its
pass), or it stops tracing them where they do light what the camera sees, or the image changes because of
it, or the choice depends on the thread count (photon_allocation.cpp: after 2 passes, while no photon of
the render has been gathered, a pass traces a 64th of Photons per Pass; once one is, every pass traces
them all)."""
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


def photon_history(scene, passes, photons, seed=3, **settings):
    """Per pass: (photons traced, photons gathered, whether the stats call it a probe), and the renderer."""
    r = ppm.Renderer(scene, view(), ppm.Settings(photons_per_pass=photons, seed=seed, **settings))
    traced, used, probing, last_used = [], [], [], 0
    for _ in range(passes):
        assert r.run_pass()
        s = r.stats()
        traced.append(s["photons_last_pass"])
        used.append(s["photons_used"] - last_used)
        probing.append(s["probing"])
        last_used = s["photons_used"]
    assert sum(traced) == r.stats()["photons_emitted"]
    return np.array(traced), np.array(used), np.array(probing), r


def expected_counts(used, photons):
    """What the rule traces in each pass, from the photons gathered in the passes before it."""
    counts, gathered_so_far = [], 0
    for index, gathered in enumerate(used):
        probe = index >= IDLE_PASSES and gathered_so_far == 0
        counts.append(max(1, photons // PROBE_DIVISOR) if probe else photons)
        gathered_so_far += gathered
    return np.array(counts)


def test_a_lone_convex_cube_probes_with_a_64th_of_the_photons_and_renders_the_same_image():
    traced, used, probing, r = photon_history(lone_cube(), 8, 20000)
    assert (used == 0).all(), used  # nothing for a photon to light that the camera sees
    assert list(traced) == [20000, 20000] + [20000 // 64] * 6, traced
    assert list(probing) == [False, False] + [True] * 6, probing
    # The image is the sampled direct light's alone, as without any photon (max bounces 0: none traced).
    direct = ppm.Renderer(lone_cube(), view(), ppm.Settings(photons_per_pass=20000, seed=3, max_bounces=0))
    for _ in range(8):
        assert direct.run_pass()
    assert direct.stats()["photons_emitted"] == 0
    np.testing.assert_array_equal(read_image(r), read_image(direct))


def test_photons_that_light_what_the_camera_sees_are_all_traced_every_pass():
    for direct_light in ("SAMPLED", "PHOTONS"):
        traced, used, probing, _ = photon_history(lone_cube(floor=True), 6, 20000, direct_light=direct_light)
        assert (used > 0).all(), (direct_light, used)
        assert (traced == 20000).all() and not probing.any(), (direct_light, traced)


def test_probing_stops_for_good_at_the_first_photon_gathered_for_any_thread_count():
    # The floor's indirect light from a few photons a pass (32; a probe is 1): with most seeds the first 2
    # passes gather none, probing begins, and a probe's photon is gathered at last. Each pass follows the
    # rule from the passes before it; once a photon is gathered, no pass probes again, however few the
    # next passes gather; and one thread traces what two do.
    photons, ended = 32, 0
    for seed in range(12):
        traced, used, probing, r = photon_history(lone_cube(floor=True), 400, photons, seed=seed, threads=2)
        np.testing.assert_array_equal(traced, expected_counts(used, photons))
        np.testing.assert_array_equal(probing, traced < photons)
        assert used.any(), (seed, traced)
        first = np.flatnonzero(used)[0]
        assert not probing[first + 1:].any(), (seed, traced)
        if probing.any():
            ended += 1
        if probing.any() and ended <= 2:  # the probes' choices with one thread, for two seeds that probed
            traced_1, used_1, _, r_1 = photon_history(lone_cube(floor=True), 400, photons, seed=seed, threads=1)
            np.testing.assert_array_equal(traced_1, traced)
            np.testing.assert_array_equal(used_1, used)
            np.testing.assert_array_equal(read_image(r_1), read_image(r))
    assert ended >= 3, f"only {ended} of 12 seeds probed and then found a photon: the case is not exercised"
