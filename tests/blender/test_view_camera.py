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

SETTINGS = dict(photons_per_pass=20000, seed=5, threads=0)


def _image(scene_arrays, camera_keywords):
    renderer = native.Renderer(native.Scene(**scene_arrays), native.Camera(**camera_keywords),
                               native.Settings(**SETTINGS))
    for _ in range(2):
        renderer.run_pass()
    image = np.zeros((renderer.height, renderer.width, 4), np.float32)
    renderer.image(image)
    return image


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
    from_camera = _image(exported.scene_arrays, exported.camera_arrays)
    from_view = _image(exported.scene_arrays, keywords)
    # The same rays up to float rounding: only pixels whose sample lands on an edge may differ.
    differs = np.abs(from_camera - from_view).max(axis=-1) > 1e-3 * max(from_camera.max(), 1e-6)
    assert differs.mean() < 0.02, f"{differs.mean():.1%} of the pixels differ"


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
