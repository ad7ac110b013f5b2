"""If this fails, the Rendered viewport shows the scene from another view than Blender's:
the camera built from a region's view and projection matrices differs from the scene camera
whose matrices they are (field of view, sensor fit, shift, clipping, orthographic scale)."""
import bpy
import numpy as np
import pytest

import adaptive_ppm_native as native
from adaptive_ppm_addon.export import export_scene
from adaptive_ppm_addon.export.view_camera import view_camera_keywords
from conftest import build, scenes

# The view's camera is recovered from float32 matrices (a 4x4 product and inverse): each entry off by a few
# units of 2^-24 = 6e-8 relative, times the matrices' condition (clip_end / clip_start of a projection
# enters the depth row only, which a ray's direction and its origin on the near plane do not use):
# 1e-5 leaves a factor 100.
TOLERANCE = 1e-5


@pytest.mark.parametrize("width, height, camera_type, shift", [
    (64, 40, 'PERSP', (0.0, 0.0)),
    (64, 40, 'PERSP', (0.15, -0.1)),
    (40, 64, 'PERSP', (0.1, 0.2)),    # taller than wide: Blender fits the sensor vertically
    (64, 40, 'ORTHO', (0.1, 0.05)),
])
def test_the_view_of_a_camera_renders_as_that_camera(empty_file, width, height, camera_type, shift):
    scene = build(scenes.cornell_box(glass_sphere=False), width, height)
    camera = scene.camera
    camera.data.type = camera_type
    camera.data.ortho_scale = 5.0
    camera.data.shift_x, camera.data.shift_y = shift
    depsgraph = bpy.context.evaluated_depsgraph_get()
    exported = export_scene(depsgraph, native)
    projection = camera.evaluated_get(depsgraph).calc_matrix_camera(depsgraph, x=width, y=height)
    keywords = view_camera_keywords(width, height, camera.matrix_world.inverted(), projection)

    assert keywords["clip_start"] == pytest.approx(camera.data.clip_start, rel=1e-4)
    assert keywords["clip_end"] == pytest.approx(camera.data.clip_end, rel=1e-4)
    # The same ray through every pixel corner and centre, up to the float32 rounding of the matrices the
    # view is recovered from: TOLERANCE (below) of the scene's size for the origins, of 1 for the directions.
    u, v = np.meshgrid(np.arange(2 * width + 1) / 2, np.arange(2 * height + 1) / 2)
    u, v = u.ravel().astype(np.float32), v.ravel().astype(np.float32)
    from_camera = [np.asarray(a, np.float64) for a in native.Camera(**exported.camera_arrays).generate_rays(u, v)]
    from_view = [np.asarray(a, np.float64) for a in native.Camera(**keywords).generate_rays(u, v)]
    size = np.abs(exported.scene_arrays["positions"]).max()
    assert np.abs(from_camera[0] - from_view[0]).max() <= TOLERANCE * size
    assert np.abs(from_camera[1] - from_view[1]).max() <= TOLERANCE
    # It can fail: half a pixel's step moves the ray by far more (its direction, or its origin if orthographic),
    # so a view half a pixel off would be caught.
    step = max(np.abs(np.diff(from_camera[0], axis=0)).max() / size, np.abs(np.diff(from_camera[1], axis=0)).max())
    assert step > 100 * TOLERANCE


def _orthographic(left, right, bottom, top, near, far):
    p = np.zeros((4, 4))
    p[0, 0], p[1, 1], p[2, 2] = 2 / (right - left), 2 / (top - bottom), -2 / (far - near)
    p[0, 3], p[1, 3], p[2, 3], p[3, 3] = -(right + left) / (right - left), -(top + bottom) / (top - bottom), \
        -(far + near) / (far - near), 1.0
    return p


def test_an_orthographic_view_sees_behind_its_origin_as_blender_does():
    # Blender's orthographic viewport clips at -clip_end/2 .. clip_end/2 around the view origin.
    view = np.eye(4)
    view[:3, 3] = (0.0, 0.0, -3.0)  # the view origin sits 3 units down the world -z... seen from +z
    keywords = view_camera_keywords(80, 40, view, _orthographic(-2, 2, -1, 1, -50.0, 50.0))
    assert keywords["clip_start"] == 0.0 and keywords["clip_end"] == pytest.approx(100.0)
    origin = np.linalg.inv(view)[:3, 3]
    np.testing.assert_allclose(keywords["matrix_world"][:3, 3], origin + np.array([0, 0, 50.0]), rtol=1e-6)
    assert keywords["ortho_scale"] == pytest.approx(4.0)
    assert keywords["shift_x"] == pytest.approx(0.0) and keywords["shift_y"] == pytest.approx(0.0)
