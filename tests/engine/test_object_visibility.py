"""If these fail, a material row's visibility (Blender's Object > Visibility: the rays that see an
object) or holdout does not do what Cycles does: an object hidden from camera rays is still seen, one
that casts no shadow still shadows, one hidden from glossy rays still shows in a mirror, or a holdout
is not a hole in the image.

The scenes are exact (cutout_scenes.py): a black quad over half of a diffuse floor under a sun
straight down, seen from above."""
import math

import numpy as np
import pytest

from cutout_scenes import (ALBEDO, FIXED, R0, RES, SUN, far_from, floor_under_cutout, pixel_centres, render,
                           view_camera)
from ppm_testlib import SceneBuilder, centered_quad, check_against_reference, ppm, quad

EVERY = ppm.RAY_CAMERA | ppm.RAY_DIFFUSE | ppm.RAY_GLOSSY | ppm.RAY_TRANSMISSION | ppm.RAY_SHADOW
LIT = ALBEDO * SUN / math.pi
OVER = far_from(lines_x=(0.0,))


def half_covered(visibility, holdout=0):
    """The floor with a black quad over x < 0 whose material row has this visibility and holdout."""
    b, black = floor_under_cutout((-3.0, -3.0), (3.0, 6.0))
    arrays = b.arrays()
    arrays["materials"]["visibility"][black] = visibility
    arrays["materials"]["holdout"][black] = holdout
    return ppm.Scene(**arrays)


def expect(samples, under, what):
    x, _ = pixel_centres()
    exact = np.where((x < 0)[..., None], under, LIT)
    check_against_reference(samples, exact, exact, OVER, what=what)


def test_hidden_from_camera_rays_it_still_casts_its_shadow(direct_light):
    expect(render(half_covered(EVERY & ~ppm.RAY_CAMERA), direct_light), 0.0 * LIT, direct_light)


def test_hidden_from_shadow_rays_and_the_camera_it_leaves_the_floor_lit(direct_light):
    # Photons' first flight and light samples' shadow rays both pass it.
    expect(render(half_covered(EVERY & ~(ppm.RAY_CAMERA | ppm.RAY_SHADOW)), direct_light), LIT, direct_light)


def test_an_object_hidden_from_every_ray_is_not_there(direct_light):
    expect(render(half_covered(0), direct_light), LIT, direct_light)


def test_a_holdout_is_black_with_alpha_0_on_an_opaque_film():
    r = ppm.Renderer(half_covered(EVERY, holdout=1), view_camera(),
                     ppm.Settings(seed=3, photons_per_pass=5000, initial_radius=R0, direct_light="SAMPLED", **FIXED))
    for _ in range(4):
        r.run_pass()
    image = np.zeros((RES, RES, 4), np.float32)
    r.image(image)
    x, _ = pixel_centres()
    held = OVER & (x < 0)
    assert np.all(image[held] == 0.0), image[held][:3]
    assert np.all(image[OVER & (x > 0), 3] == 1.0)
    np.testing.assert_allclose(image[OVER & (x > 0), :3], np.broadcast_to(LIT, image[OVER & (x > 0), :3].shape),
                               rtol=1e-4)  # the sun sampled without noise on the open half


def test_hidden_from_glossy_rays_it_is_not_in_the_mirror(direct_light):
    # A mirror floor under a uniform world W, a black quad over x < 0 hidden from camera rays: the camera
    # sees the quad in the mirror (black), or, hidden from glossy rays too, the world (W) everywhere.
    def mirror_scene(visibility):
        b = SceneBuilder()
        mirror = b.material("MIRROR", color=(1.0, 1.0, 1.0))
        b.mesh(*centered_quad((0, 0, 0), (3, 0, 0), (0, 3, 0)), mirror)
        black = b.material("DIFFUSE", color=(0.0, 0.0, 0.0))
        b.mesh(*quad((-3.0, -3.0, 1.0), (3.0, 0, 0), (0, 6.0, 0)), black)
        b.world = (0.5, 0.5, 0.5)
        arrays = b.arrays()
        arrays["materials"]["visibility"][black] = visibility
        return ppm.Scene(**arrays)

    x, _ = pixel_centres()
    for visibility, under in ((EVERY & ~ppm.RAY_CAMERA, 0.0), (EVERY & ~(ppm.RAY_CAMERA | ppm.RAY_GLOSSY), 0.5)):
        samples = render(mirror_scene(visibility), direct_light)
        exact = np.where((x < 0)[..., None], under, 0.5) * np.ones(3)
        check_against_reference(samples, exact, exact, OVER, what=f"{direct_light}, visibility {visibility}")


def test_a_visibility_outside_the_ray_bits_is_refused_by_name():
    b, black = floor_under_cutout((-3.0, -3.0), (3.0, 6.0))
    arrays = b.arrays()
    arrays["materials"]["visibility"][black] = 32
    with pytest.raises(ValueError, match=rf"materials\.visibility: index {black} is 32, expected 0 to 31"):
        ppm.Scene(**arrays)
