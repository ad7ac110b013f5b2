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
from ppm_testlib import SceneBuilder, centered_quad, check_against_reference, frame_looking, ppm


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


def test_a_lit_cutout_shows_its_opacity_of_its_light(direct_light):
    # A white cutout of opacity 0.4 alone under the sun, over nothing (a black world): Cycles shows
    # 0.4 rho E / pi. A camera ray stops at it with probability 0.4, and the light it then sees is the
    # sun's whole: the photons that stop there (0.4 of them) carry 1 / 0.4 of their power.
    b = SceneBuilder()
    white = b.material("DIFFUSE", color=ALBEDO)
    b.mesh(*centered_quad((0, 0, 1.0), (3, 0, 0), (0, 3, 0)), white)
    b.light("SUN", frame_looking((0, 0, 10), (0, 0, -1)), SUN)
    arrays = b.arrays()
    arrays["materials"]["opacity"][white] = 0.4
    samples = render(ppm.Scene(**arrays), direct_light)
    exact = np.broadcast_to(0.4 * ALBEDO * SUN / math.pi, samples.shape[1:]).copy()
    check_against_reference(samples, exact, exact, np.ones((RES, RES), bool), what=f"{direct_light}, lit cutout")


def test_through_a_transparent_lobe_the_camera_ray_keeps_the_films_alpha():
    # A Transparent BSDF (glass of IOR 1) that the engine keeps as a lobe, on a transparent film over
    # nothing: the camera's ray goes straight through and meets nothing, so alpha is 0 there, as in
    # Cycles (it was 1: the first hit counted as covered).
    b = SceneBuilder()
    clear = b.material(lobes=[dict(kind=ppm.LOBE_GLASS, color=(1, 1, 1), tint=(1, 1, 1), ior=1.0)])
    b.mesh(*centered_quad((0, 0, 0), (3, 0, 0), (0, 3, 0)), clear)
    b.light("SUN", frame_looking((0, 0, 10), (0, 0, -1)), SUN)
    r = ppm.Renderer(b.build(), view_camera(), ppm.Settings(seed=1, photons_per_pass=2000, initial_radius=R0,
                                                            transparent_background=True))
    for _ in range(2):
        r.run_pass()
    image = np.ones((RES, RES, 4), np.float32)
    r.image(image)
    assert np.all(image[..., 3] == 0.0), image[..., 3].max()


def test_an_emitting_cutout_is_refused_by_name():
    # Light samples see an emitter whole: its emission cannot be cut out at random (the export sends
    # Cycles' exact sum instead).
    b, black = floor_under_cutout((-3.0, -3.0), (3.0, 6.0))
    arrays = b.arrays()
    arrays["materials"]["opacity"][black] = 0.5
    arrays["materials"]["emission"][black] = (1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match=rf"materials\.opacity: index {black} emits, so it must be opaque"):
        ppm.Scene(**arrays)
