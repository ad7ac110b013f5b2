"""If these fail, a pass stopped by cancel() changes the renderer: the next pass would then start
from state that no completed pass made (its radii set the grid's cell size, so a cancelled and
resumed render would no longer match one that was never cancelled)."""
import time

import numpy as np

from ppm_testlib import (SceneBuilder, box_inward, camera, centered_quad, frame_looking, pass_in_background, ppm,
                         read_image, read_map, translation)
from test_analytic_lights import point_light_case, view_camera


def assert_a_cancelled_first_pass_leaves_nothing(r, seconds):
    """cancel() `seconds` into r's first pass, which is then still tracing photons: the pass is discarded,
    and with it the radii its first camera sweep gave the pixels."""
    def cancel_a_second_in():
        time.sleep(seconds)
        r.cancel()
    assert pass_in_background(r, cancel_a_second_in) is False and r.passes == 0
    assert not read_map(r, "radius").any(), "the cancelled pass's radii were kept"
    assert not read_image(r).any()


def test_a_cancelled_first_pass_leaves_no_radius_and_no_image():
    # A billion photons: the pass runs for minutes on any machine, so cancel() one second in lands
    # after its first sweep has given the pixels their radii (the camera paths come before the photons'
    # first batch ends), and long before the pass could end.
    builder, _ = point_light_case()
    r = ppm.Renderer(builder.build(), view_camera(), ppm.Settings(photons_per_pass=10**9, threads=0))
    assert_a_cancelled_first_pass_leaves_nothing(r, 1.0)
    # Run again, it renders as a renderer that was never cancelled (both end after their first batch).
    fresh = ppm.Renderer(builder.build(), view_camera(), ppm.Settings(photons_per_pass=10**9, threads=0))
    for renderer in (r, fresh):
        renderer.resume()
        renderer.finish_pass()
        assert renderer.run_pass()
    assert np.array_equal(read_image(r), read_image(fresh))
    assert np.array_equal(read_map(r, "radius"), read_map(fresh, "radius"))


def mirror_box():
    """A closed box of mirrors lit from inside, with a dark diffuse patch on its floor: a photon bounces
    about 500 times before it lands on the patch (and is mostly absorbed there), so that one batch of
    photons takes long to trace (35 s on this machine) while depositing few (one a photon, about)."""
    b = SceneBuilder()
    b.meshes(box_inward((-1, -1, -1), (1, 1, 1)), b.material("MIRROR", color=(1.0, 1.0, 1.0)))
    b.mesh(*centered_quad((0, 0, -0.99), (0.1, 0, 0), (0, 0.1, 0)), b.material("DIFFUSE", color=(0.05, 0.05, 0.05)))
    b.light("POINT", translation((0.2, 0.1, 0.3)), 100.0)
    return b.build()


def test_a_cancelled_first_pass_of_one_batch_leaves_no_radius_and_no_image():
    # A pass of one batch updates its pixels in its sweep, so it is cancelled only while its photons are
    # traced, after the sweep that gave the pixels their first radii; those are taken back. (Its 32x32
    # camera paths take milliseconds, its photons half a minute on this machine: the cancel lands among
    # them on one ten times faster or slower.)
    r = ppm.Renderer(mirror_box(), camera(frame_looking((0, 0, 0.5), (0, 0, -1)), (32, 32)),
                     ppm.Settings(photons_per_pass=ppm.PHOTON_BATCH, max_bounces=1024, threads=0))
    assert_a_cancelled_first_pass_leaves_nothing(r, 0.25)


def test_a_cancel_during_the_sweep_of_a_pass_of_one_batch_keeps_that_pass_whole():
    # Direct light without bounces traces no photon: the pass is one sweep, which updates the pixels tile
    # by tile and so, once begun, runs to its end. cancel() a tenth of a second in (a pass of these 2.25
    # million pixels takes longer on this machine) leaves the image of a whole pass, as an uncancelled
    # renderer's first; the next pass stops at once.
    builder, _ = point_light_case()
    def renderer():
        return ppm.Renderer(builder.build(), camera(frame_looking((0, 0, 5), (0, 0, -1)), (1500, 1500)),
                            ppm.Settings(max_bounces=0, threads=0))
    r, fresh = renderer(), renderer()
    def cancel_soon():
        time.sleep(0.1)
        r.cancel()
    assert pass_in_background(r, cancel_soon) is True and r.passes == 1
    assert r.run_pass() is False and r.passes == 1
    assert fresh.run_pass()
    assert read_image(r).any() and np.array_equal(read_image(r), read_image(fresh))


def test_with_prompt_cancel_a_cancel_during_the_sweep_leaves_the_pixels_as_they_were():
    # The viewport's setting: the pass keeps its sums per pixel, so that its sweep stops at the next tile
    # and the pass is discarded. The same pass as above (0.7 s on this machine), cancelled 20 ms in, after a
    # first: mid-sweep here and on a machine ten times faster (a cancel before the sweep began would be
    # discarded as well).
    builder, _ = point_light_case()
    r = ppm.Renderer(builder.build(), camera(frame_looking((0, 0, 5), (0, 0, -1)), (1500, 1500)),
                     ppm.Settings(max_bounces=0, threads=0, prompt_cancel=True))
    assert r.run_pass()
    before = read_image(r)
    def cancel_soon():
        time.sleep(0.02)
        r.cancel()
    assert pass_in_background(r, cancel_soon) is False and r.passes == 1
    assert np.array_equal(read_image(r), before)
