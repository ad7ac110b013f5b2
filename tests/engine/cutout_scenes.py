"""The exact scenes of the cutout and visibility tests: a black quad over a diffuse floor under a sun
straight down, seen from above by an orthographic camera, and how they are rendered and compared."""

import numpy as np

from ppm_testlib import SceneBuilder, camera, centered_quad, frame_looking, quad, render_seeds

RES = 32
VIEW = 3.0           # orthographic view of [-1.5, 1.5]^2 of a 6 x 6 floor
PIXEL = VIEW / RES
R0 = 0.1             # initial radius: about one pixel
ALBEDO = np.array([0.8, 0.5, 0.2])
SUN = 3.0            # W/m^2, straight down
SEEDS = (1, 2, 3, 4)
PASSES = 32
PHOTONS = 40000
FIXED = dict(alpha_mode="FIXED", alpha=2 / 3)  # standard PPM: homogeneous noise (check_against_reference)


def pixel_centres():
    """World (x, y) of each pixel centre, row 0 at +y."""
    c = -VIEW / 2 + (np.arange(RES) + 0.5) * PIXEL
    return np.meshgrid(c, -c)


def far_from(lines_x=(), lines_y=()):
    """Pixels more than 3 pixels (3 initial radii) from the given lines: the kernel blurs edges by R0."""
    x, y = pixel_centres()
    mask = np.ones((RES, RES), bool)
    for lx in lines_x:
        mask &= np.abs(x - lx) > 3 * PIXEL
    for ly in lines_y:
        mask &= np.abs(y - ly) > 3 * PIXEL
    return mask


def floor_under_cutout(cutout_corner, cutout_size):
    """The floor, a black cutout quad at z = 1 (normal up) and the sun; (builder, cutout material index)."""
    b = SceneBuilder()
    floor = b.material("DIFFUSE", color=ALBEDO)
    b.mesh(*centered_quad((0, 0, 0), (3, 0, 0), (0, 3, 0)), floor)
    black = b.material("DIFFUSE", color=(0.0, 0.0, 0.0))
    b.mesh(*quad((cutout_corner[0], cutout_corner[1], 1.0), (cutout_size[0], 0, 0), (0, cutout_size[1], 0)), black)
    b.light("SUN", frame_looking((0, 0, 10), (0, 0, -1)), SUN)
    return b, black


def view_camera():
    return camera(frame_looking((0, 0, 5), (0, 0, -1)), (RES, RES), projection="ORTHOGRAPHIC", ortho_scale=VIEW)


def render(scene, direct_light):
    samples, _ = render_seeds(scene, view_camera(), PASSES, SEEDS, photons_per_pass=PHOTONS, initial_radius=R0,
                              direct_light=direct_light, **FIXED)
    return samples
