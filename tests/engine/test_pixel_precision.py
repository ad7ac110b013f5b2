"""If this fails, a pixel's float32 record drifts: light that is the same in every pass (a sun on a
plane, the world seen directly) comes out a little brighter or darker the longer the render runs,
as a float32 sum of it would (1e-4 after 10,000 passes, always the same way)."""
import numpy as np

from ppm_testlib import normalize, ppm, read_image
from test_analytic_lights import frame_looking, plane_scene, view_camera


def test_light_that_is_the_same_every_pass_stays_exactly_as_the_first_pass_gave_it():
    # Direct light only (no photons) from a sun without angle: every pass gives every pixel the same
    # value, so the image after 3000 passes is bitwise the image after one.
    b = plane_scene()
    b.light("SUN", frame_looking((0, 0, 10), normalize([0.3, -0.2, -1.0])), 3.0)
    r = ppm.Renderer(b.build(), view_camera(), ppm.Settings(max_bounces=0, threads=0))
    assert r.run_pass()
    first = read_image(r)
    assert first[..., :3].min() > 0
    for _ in range(2999):
        assert r.run_pass()
    assert np.array_equal(read_image(r), first)
