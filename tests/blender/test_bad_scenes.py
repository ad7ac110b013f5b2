"""If this fails, a broken scene crashes the render, renders a silent black image, or
the user is not told clearly what is wrong (no camera, no light,
NaN coordinates, zero scale, invalid light), or an empty view layer does not render the world."""
import bpy
import numpy as np
import pytest

from adaptive_ppm_addon import engine
from measure.cycles import configure_reference_cycles
from conftest import build, read_exr, render_exr, rgba, scenes, set_exr_output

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


def _world_only(scene, color):
    """The scene's world (built with a Background node) set to a constant colour."""
    background = next(n for n in scene.world.node_tree.nodes if n.type == 'BACKGROUND')
    background.inputs["Color"].default_value = tuple(color) + (1.0,)
    background.inputs["Strength"].default_value = 1.0
    return scene


def test_an_empty_view_layer_renders_the_world_as_cycles_does(empty_file, tmp_path, capfd):
    # The whole image sees the background, whose radiance is exact in both engines.
    scene = _world_only(build(scenes.lit_plane('SUN'), 16, 16, **FAST), (0.2, 0.3, 0.45))
    for obj in list(bpy.data.objects):
        if obj.type != 'CAMERA':
            obj.hide_render = True
    image = rgba(render_exr(scene, tmp_path / "world.exr"))
    assert "error" not in engine.last_render_stats
    said = capfd.readouterr().out
    assert "Warning" not in said, f"an intended world-only render is not warned about: {said}"
    configure_reference_cycles(scene, samples=4, seed=1, bounces=4)
    cycles = rgba(render_exr(scene, tmp_path / "cycles_world.exr"))
    np.testing.assert_allclose(image, cycles, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(image[..., :3], np.broadcast_to((0.2, 0.3, 0.45), image[..., :3].shape), rtol=1e-5)


def test_an_empty_view_layer_in_an_animation_renders_each_frame(empty_file, tmp_path):
    # The object appears at frame 2: frame 1 is the world alone, not an error that stops the job.
    scene = _world_only(build(scenes.lit_plane('SUN'), 16, 16, **FAST), (0.1, 0.1, 0.1))
    plane = bpy.data.objects["plane"]
    plane.hide_render = True
    plane.keyframe_insert("hide_render", frame=1)
    plane.hide_render = False
    plane.keyframe_insert("hide_render", frame=2)
    scene.frame_start, scene.frame_end = 1, 2
    set_exr_output(scene, tmp_path / "frame_####.exr")
    bpy.ops.render.render(animation=True, scene=scene.name)
    frames = [rgba(read_exr(tmp_path / f"frame_{n:04d}.exr")) for n in (1, 2)]
    np.testing.assert_allclose(frames[0][..., :3], 0.1, rtol=1e-5)
    assert np.abs(frames[1][..., :3] - 0.1).max() > 0.05, "frame 2 shows the lit plane"


def test_an_object_with_only_nan_vertices_is_named_and_the_world_renders(empty_file, tmp_path):
    scene = _world_only(build(scenes.lit_plane('SUN'), 16, 16, **FAST), (0.2, 0.2, 0.2))
    plane = bpy.data.objects["plane"]
    coordinates = np.full(3 * len(plane.data.vertices), np.nan, dtype=np.float32)
    plane.data.vertices.foreach_set("co", coordinates)
    plane.data.update()
    image = rgba(render_exr(scene, tmp_path / "all_nan.exr"))
    assert _warned("'plane'") and _warned("NaN")
    assert not _warned("othing to render") and "error" not in engine.last_render_stats
    np.testing.assert_allclose(image[..., :3], 0.2, rtol=1e-5)


def test_no_stop_condition(empty_file, tmp_path):
    scene = build(scenes.cornell_box(), 16, 16, **FAST)
    scene.adaptive_ppm.passes = 0
    _render_fails(scene, tmp_path, "set Passes, a Time Limit or a Noise Threshold")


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
