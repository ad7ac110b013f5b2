"""If these fail, a pass stopped by cancel() changes the renderer: the next pass would then start
from state that no completed pass made (its radii set the grid's cell size, so a cancelled and
resumed render would no longer match one that was never cancelled)."""
import time

import numpy as np

from ppm_testlib import pass_in_background, ppm, read_image, read_map
from test_analytic_lights import point_light_case, view_camera


def test_a_cancelled_first_pass_leaves_no_radius_and_no_image():
    # A billion photons: the pass runs for minutes on any machine, so cancel() one second in lands
    # after its first sweep has given the pixels their radii (the camera paths come before the photons'
    # first batch ends), and long before the pass could end.
    builder, _ = point_light_case()
    r = ppm.Renderer(builder.build(), view_camera(), ppm.Settings(photons_per_pass=10**9, threads=0))
    def cancel_a_second_in():
        time.sleep(1.0)
        r.cancel()
    assert pass_in_background(r, cancel_a_second_in) is False and r.passes == 0
    assert not read_map(r, "radius").any(), "the cancelled pass's radii were kept"
    assert not read_image(r).any()
    # Run again, it renders as a renderer that was never cancelled (both end after their first batch).
    fresh = ppm.Renderer(builder.build(), view_camera(), ppm.Settings(photons_per_pass=10**9, threads=0))
    for renderer in (r, fresh):
        renderer.resume()
        renderer.finish_pass()
        assert renderer.run_pass()
    assert np.array_equal(read_image(r), read_image(fresh))
    assert np.array_equal(read_map(r, "radius"), read_map(fresh, "radius"))
