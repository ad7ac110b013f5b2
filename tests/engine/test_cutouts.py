"""If these fail, alpha cutouts (a material's opacity: Blender's Principled Alpha, a Mix Shader with a
Transparent BSDF) do not let camera rays, photons and shadow rays through as Cycles does: a leaf casts
the shadow of its rectangle, or shows it.

The scenes are exact: a black cutout over a diffuse floor under a sun straight down, seen from above. A
ray passes the cutout with probability 1 - opacity, so the floor receives (1 - opacity) of the sun and
is seen through it with that probability: (1 - opacity)^2 rho E / pi, with no interreflection (the
cutout is black, the floor flat)."""
import math

import numpy as np
import pytest

from cutout_scenes import (ALBEDO, R0, RES, SUN, far_from, floor_under_cutout, pixel_centres, render,
                           view_camera)
from ppm_testlib import check_against_reference, ppm


@pytest.mark.parametrize("opacity", [0.4, 0.0])
def test_a_constant_opacity_passes_its_share_of_camera_rays_photons_and_shadow_rays(direct_light, opacity):
    # The cutout covers x < 0. Each pixel there is (1 - opacity)^2 of the lit floor: camera rays and the
    # sun's light (photons or shadow rays) each pass with probability 1 - opacity.
    b, black = floor_under_cutout((-3.0, -3.0), (3.0, 6.0))
    arrays = b.arrays()
    arrays["materials"]["opacity"][black] = opacity
    samples = render(ppm.Scene(**arrays), direct_light)
    lit = ALBEDO * SUN / math.pi
    x, _ = pixel_centres()
    exact = np.where((x < 0)[..., None], (1 - opacity) ** 2 * lit, lit)
    check_against_reference(samples, exact, exact, far_from(lines_x=(0.0,)),
                            what=f"{direct_light}, opacity {opacity}")


def test_an_opacity_texture_cuts_by_the_texel(direct_light):
    # A 2 x 2 image (Closest) over the whole view: opaque in two opposite quadrants (black, and the floor
    # below in shadow), clear in the other two (the floor fully lit). Opacity times the texture's value.
    b, black = floor_under_cutout((-1.5, -1.5), (3.0, 3.0))
    arrays = b.arrays()
    arrays["materials"]["opacity_texture"][black] = 0
    uvs = np.zeros((len(arrays["triangles"]), 3, 2), np.float32)
    uvs[-2:] = [[(0, 0), (1, 0), (1, 1)], [(0, 0), (1, 1), (0, 1)]]  # the cutout's two triangles (quad())
    texels = np.array([[1, 0], [0, 1]], np.float32)  # row 0 at the bottom: opaque at (-, -) and (+, +)
    arrays.update(
        corner_uvs=uvs,
        textures=ppm.records("texture", [dict(image=0, interpolation=ppm.CLOSEST)]),
        images=ppm.records("image", [dict(width=2, height=2)]),
        image_pixels=np.repeat(texels.reshape(-1, 1), 3, axis=1))
    samples = render(ppm.Scene(**arrays), direct_light)
    x, y = pixel_centres()
    opaque = (x < 0) == (y < 0)
    exact = np.where(opaque[..., None], 0.0, ALBEDO * SUN / math.pi)
    check_against_reference(samples, exact, exact, far_from(lines_x=(0.0,), lines_y=(0.0,)),
                            what=f"{direct_light}, textured opacity")


def test_cutout_choices_are_the_same_for_any_thread_count():
    # The choice is a hash of the ray and the triangle, not a per-thread random stream.
    b, black = floor_under_cutout((-3.0, -3.0), (3.0, 6.0))
    arrays = b.arrays()
    arrays["materials"]["opacity"][black] = 0.5
    scene = ppm.Scene(**arrays)
    images = []
    for threads in (1, 2, 3):
        r = ppm.Renderer(scene, view_camera(), ppm.Settings(threads=threads, seed=7, photons_per_pass=5000,
                                                            initial_radius=R0, direct_light="SAMPLED"))
        for _ in range(3):
            r.run_pass()
        out = np.zeros((RES, RES, 4), np.float32)
        r.image(out)
        images.append(out)
    assert np.array_equal(images[0], images[1]) and np.array_equal(images[0], images[2])
    x, _ = pixel_centres()
    # and the cutout is a cutout here too: under it, neither black (opaque) nor the lit floor (ignored)
    under = images[0][..., 0][far_from(lines_x=(0.0,)) & (x < 0)].mean()
    lit = images[0][..., 0][far_from(lines_x=(0.0,)) & (x > 0)].mean()
    assert 0.1 * lit < under < 0.5 * lit, (under, lit)


@pytest.mark.parametrize("opacity", [-0.1, 1.5])
def test_an_opacity_outside_0_to_1_is_refused_by_name(opacity):
    b, black = floor_under_cutout((-3.0, -3.0), (3.0, 6.0))
    arrays = b.arrays()
    arrays["materials"]["opacity"][black] = opacity
    with pytest.raises(ValueError, match=rf"materials\.opacity: index {black} .*expected 0 to 1"):
        ppm.Scene(**arrays)
