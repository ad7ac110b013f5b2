"""If this fails, a broken scene crashes the render, renders a silent black image, or
the user is not told clearly what is wrong (no camera, nothing to render, no light,
NaN coordinates, zero scale, invalid light)."""
import bpy
import numpy as np
import pytest

from adaptive_ppm_addon import engine
from conftest import build, render_exr, rgba, scenes, set_exr_output

FAST = dict(passes=2, photons_per_pass=10000, threads=0)


def _render_fails(scene, tmp_path, message, by_engine=True):
    """The render reports an ERROR naming the problem, and writes no image."""
    path = tmp_path / "never.exr"
    set_exr_output(scene, path)
    engine.last_render_stats.clear()
    # bpy turns an ERROR report of the render into RuntimeError (Blender shows it to the user).
    with pytest.raises(RuntimeError, match=message):
        bpy.ops.render.render(write_still=True, scene=scene.name)
    if by_engine:
        assert message.lower() in engine.last_render_stats["error"].lower()
    assert not path.exists()


def test_no_camera(empty_file, tmp_path):
    scene = build(scenes.cornell_box(), 16, 16, **FAST)
    scene.camera = None
    # Blender itself stops before the engine runs (the engine has its own message for scripts
    # that call it without that check).
    _render_fails(scene, tmp_path, "no camera", by_engine=False)


def test_nothing_to_render(empty_file, tmp_path):
    scene = build(scenes.lit_plane('SUN'), 16, 16, **FAST)
    bpy.data.objects["plane"].hide_render = True
    _render_fails(scene, tmp_path, "Nothing to render")


def test_no_stop_condition(empty_file, tmp_path):
    scene = build(scenes.cornell_box(), 16, 16, **FAST)
    scene.adaptive_ppm.passes = 0
    _render_fails(scene, tmp_path, "set Passes or a Time Limit")


def _warned(fragment):
    return [m for m in engine.last_render_stats["export_warnings"] if fragment in m]


def test_no_light_warns_and_renders(empty_file, tmp_path, capfd):
    scene = build(scenes.cornell_box(), 16, 16, **FAST)
    bpy.data.objects.remove(bpy.data.objects["ceiling_light"])
    image = rgba(render_exr(scene, tmp_path / "dark.exr"))
    assert _warned("no light")
    assert "no light" in capfd.readouterr().out, "the warning reaches the user"
    assert (image[..., :3] == 0).all() and (image[..., 3] == 1).all()


def test_nan_coordinates_are_dropped_with_a_warning(empty_file, tmp_path):
    scene = build(scenes.cornell_box(), 16, 16, **FAST)
    mesh = bpy.data.meshes.new("broken")
    mesh.from_pydata([(0, 0, 0.5), (0.2, 0, 0.5), (0, 0.2, 0.5), (0.2, 0.2, 0.5)], [], [(0, 1, 2), (1, 3, 2)])
    coordinates = np.empty(12, dtype=np.float32)
    mesh.vertices.foreach_get("co", coordinates)
    coordinates[3] = np.nan
    mesh.vertices.foreach_set("co", coordinates)
    scene.collection.objects.link(bpy.data.objects.new("broken", mesh))
    image = rgba(render_exr(scene, tmp_path / "nan.exr"))
    assert _warned("'broken'") and _warned("NaN")
    assert np.isfinite(image).all() and (image[..., :3].sum(axis=-1) > 0).mean() > 0.9


def test_zero_scale_object_is_skipped_with_a_warning(empty_file, tmp_path):
    scene = build(scenes.cornell_box(), 16, 16, **FAST)
    bpy.data.objects["block"].scale = (1.0, 0.0, 1.0)
    image = rgba(render_exr(scene, tmp_path / "flat.exr"))
    assert _warned("'block' has a zero scale")
    assert np.isfinite(image).all() and (image[..., :3].sum(axis=-1) > 0).mean() > 0.9


def test_negative_light_is_skipped_with_a_warning(empty_file, tmp_path):
    scene = build(scenes.cornell_box(), 16, 16, **FAST)
    bpy.data.lights["ceiling_light"].energy = -30.0
    image = rgba(render_exr(scene, tmp_path / "negative.exr"))
    assert _warned("'ceiling_light' has an invalid strength") and _warned("no light")
    assert (image >= 0).all()
