"""If these fail, a world the engine does not evaluate itself (a Sky Texture, a Mix of Backgrounds, any other
world node) renders otherwise than Cycles renders it in the same Blender: the bake Cycles makes of it
(export/world_bake.py, run in a separate Blender) is laid out elsewhere than an Environment Texture reads it,
lights the scene with other light, is baked again when nothing changed (or not when something did), or a
failed bake goes unsaid."""
import math
import signal

import bpy
import numpy as np
import pytest

from conftest import ENGINE_ID, render_exr, rgba, with_export
from scripted_engine import Script, scripted_engine  # noqa: F401 (fixture)
from cycles_blocks import assert_blocks_agree, render_cycles, render_ppm
from measure.program_scenes import link, node
from measure.world_bake import gradient_mix_world, sky_lit_scene, sky_world

from adaptive_ppm_addon import engine
from adaptive_ppm_addon.export import world_bake
from adaptive_ppm_addon.export.world_bake import BAKE_HEIGHT, BAKE_WIDTH, bake_world, world_fingerprint

BAKED_NOTE = f"evaluated by Cycles into a {BAKE_WIDTH}x{BAKE_HEIGHT} environment image (sun discs a texel wide)"


def direction_world():
    """A world whose colour is 0.5 + 0.5 times the direction (Texture Coordinate Generated, through Vector
    Math): a world the engine does not read, whose every texel says where it looks."""
    world = bpy.data.worlds.new("directions")
    world.use_nodes = True
    tree = world.node_tree
    coordinate = node(tree, "ShaderNodeTexCoord")
    half = node(tree, "ShaderNodeVectorMath", operation='MULTIPLY_ADD')
    half.inputs[1].default_value = half.inputs[2].default_value = (0.5, 0.5, 0.5)
    link(tree, coordinate.outputs["Generated"], half.inputs[0])
    link(tree, half.outputs[0], tree.nodes["Background"].inputs["Color"])
    return world


def texel_directions():
    """(BAKE_HEIGHT, BAKE_WIDTH, 3) unit directions an equirectangular Environment Texture reads at the bake's
    texel centres (its centre column +X, u growing towards -Y, row 0 at the bottom: -Z)."""
    v, u = np.meshgrid((np.arange(BAKE_HEIGHT) + 0.5) / BAKE_HEIGHT, (np.arange(BAKE_WIDTH) + 0.5) / BAKE_WIDTH,
                       indexing="ij")
    longitude, latitude = (0.5 - u) * 2 * math.pi, (v - 0.5) * math.pi
    return np.stack([np.cos(latitude) * np.cos(longitude), np.cos(latitude) * np.sin(longitude),
                     np.sin(latitude)], axis=-1)


# A texel is the mean of 16 samples over its longitude-latitude rectangle, a colour linear in the direction to
# second order there: its centre's value, off by the colour's change (0.5 per radian) over the samples' mean
# offset from the centre. Stratified, that offset has a spread of about 0.02 of a texel, so 0.1 of a texel
# (5 spreads) bounds it; a bake half a texel off would be 5 times that.
LAYOUT_TOLERANCE = 0.5 * 0.1 * math.pi / BAKE_HEIGHT


def test_the_bake_is_laid_out_as_an_environment_texture_reads_it(empty_file):
    rgb = bake_world(direction_world()).pixels.rgb.reshape(BAKE_HEIGHT, BAKE_WIDTH, 3)
    error = np.abs(rgb - (0.5 + 0.5 * texel_directions())).max()
    assert error < LAYOUT_TOLERANCE, error


def test_a_world_is_baked_as_it_lights_the_scene(empty_file, monkeypatch):
    # Ray Visibility > Camera off hides the world from cameras, not from the light it brings: the bake (a camera's
    # view) still holds it. A Texture Coordinate's Object (an empty turned 90 degrees about z) keeps its turn
    # in the bake's Blender. A world Volume is left out (the engine renders none): the surface's colour stays.
    monkeypatch.setattr(world_bake, "_bakes", type(world_bake._bakes)())
    world = direction_world()
    world.cycles_visibility.camera = False
    empty = bpy.data.objects.new("turn", None)
    bpy.context.scene.collection.objects.link(empty)
    empty.rotation_euler = (0.0, 0.0, math.pi / 2)
    bpy.context.view_layer.update()
    tree = world.node_tree
    coordinate = next(n for n in tree.nodes if n.type == 'TEX_COORD')
    coordinate.object = empty
    link(tree, coordinate.outputs["Object"], next(n for n in tree.nodes if n.type == 'VECT_MATH').inputs[0])
    volume = node(tree, "ShaderNodeVolumePrincipled")
    volume.inputs["Density"].default_value = 5.0
    link(tree, volume.outputs[0], tree.nodes["World Output"].inputs["Volume"])
    rgb = bake_world(world).pixels.rgb.reshape(BAKE_HEIGHT, BAKE_WIDTH, 3)
    d = texel_directions()
    in_the_empty = np.stack([d[..., 1], -d[..., 0], d[..., 2]], axis=-1)  # the direction turned by -90 degrees
    error = np.abs(rgb - (0.5 + 0.5 * in_the_empty)).max()
    assert error < LAYOUT_TOLERANCE, error
    from adaptive_ppm_addon.export.image import ImageTable
    from adaptive_ppm_addon.export.report import ExportReport
    from adaptive_ppm_addon.export.world import export_world
    report = ExportReport()
    export_world(world, ImageTable(report), report)
    assert report.approximated('World') == {world.name: [BAKED_NOTE, "its Volume not rendered"]}


def test_a_world_the_engine_does_not_read_is_the_background_cycles_renders(empty_file, tmp_path):
    # Seen by the camera alone (no objects, no light transport), the baked world is Cycles' world wherever a
    # pixel looks: through the bake's texels, interpolated as an Environment Texture is. The tolerance is the
    # bake's own error (a texel's mean against its centre, as above) plus 5 standard errors of Cycles' pixel
    # noise from its two seeds.
    from mathutils import Vector
    scene = bpy.context.scene
    scene.render.engine = ENGINE_ID
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 48, 32, 100
    camera = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    camera.data.lens = 12.0
    camera.rotation_euler = Vector((0.3, 1.0, 0.4)).to_track_quat('-Z', 'Y').to_euler()
    scene.collection.objects.link(camera)
    scene.camera = camera
    scene.world = gradient_mix_world()
    scene.adaptive_ppm.passes, scene.adaptive_ppm.threads = 4, 0
    ours, exported = with_export(lambda: rgba(render_exr(scene, tmp_path / "ours.exr"))[..., :3])
    assert exported.report.approximated('World') == {"gradient mix": [BAKED_NOTE]}
    cycles = render_cycles(scene, tmp_path, 16)
    noise = np.abs(cycles[0] - cycles[1]) / math.sqrt(2)
    tolerance = 0.5 * math.sqrt(0.5) * math.pi / BAKE_HEIGHT * cycles.mean(axis=0).max() + 5 * noise / math.sqrt(2)
    excess = np.abs(ours - cycles.mean(axis=0)) - tolerance
    assert (excess <= 0).mean() > 0.99, excess.max()


@pytest.mark.parametrize("sky_type", [e.identifier for e in
                                      bpy.types.ShaderNodeTexSky.bl_rna.properties["sky_type"].enum_items])
def test_a_sky_lights_a_scene_as_in_cycles(tmp_path, sky_type):
    # Each Sky Texture type of this Blender, its sun 30 degrees up, the only light of a red cube and a rough
    # glossy sphere over a floor: its sun's shadow, the sky in it and the glossy reflections agree with Cycles'
    # by issue 22's block rule. The sun disc of the scattering types is a texel or two of the bake holding
    # nearly all of the light: its power must survive the bake.
    scene = sky_lit_scene(lambda: sky_world(sky_type, 30.0), 64)
    ours = render_ppm(scene, tmp_path, 3, dict(passes=16, photons_per_pass=50_000, threads=0, max_bounces=8))
    cycles = render_cycles(scene, tmp_path, 128, bounces=8)
    assert_blocks_agree(ours, cycles, sky_type)


def test_a_world_is_baked_once_until_what_it_computes_changes(empty_file, monkeypatch):
    world = sky_world(bpy.types.ShaderNodeTexSky.bl_rna.properties["sky_type"].enum_items[0].identifier, 20.0)
    sky = next(n for n in world.node_tree.nodes if n.type == 'TEX_SKY')
    first = world_fingerprint(world)
    sky.location = (300.0, -40.0)  # where it sits in the editor computes nothing
    assert world_fingerprint(world) == first
    sky.turbidity = 4.5
    assert world_fingerprint(world) != first
    sky.turbidity = 2.2
    assert world_fingerprint(world) == first, "the same settings again"
    background = world.node_tree.nodes["Background"]
    background.inputs["Strength"].default_value = 2.0
    assert world_fingerprint(world) != first
    background.inputs["Strength"].default_value = 1.0 if sky.sky_type in ('PREETHAM', 'HOSEK_WILKIE') else 0.05
    assert world_fingerprint(world) == first
    # A Color Ramp's element (a collection inside a node's setting) and a relink count too.
    ramp = node(world.node_tree, "ShaderNodeValToRGB")
    link(world.node_tree, sky.outputs["Color"], ramp.inputs["Fac"])
    with_ramp = world_fingerprint(world)
    ramp.color_ramp.elements[1].color = (0.5, 0.2, 0.1, 1.0)
    assert world_fingerprint(world) not in (first, with_ramp)
    world.node_tree.links.remove(ramp.inputs["Fac"].links[0])
    link(world.node_tree, ramp.outputs["Color"], background.inputs["Color"])
    assert world_fingerprint(world) not in (first, with_ramp)

    # Which bakes start a separate Blender: the real one, counted.
    monkeypatch.setattr(world_bake, "_bakes", type(world_bake._bakes)())  # none kept from the tests before
    renders = []
    real_render = world_bake._render
    monkeypatch.setattr(world_bake, "_render", lambda *args: renders.append(args) or real_render(*args))
    plain = gradient_mix_world()
    baked = bake_world(plain)
    assert len(renders) == 1
    again = bake_world(plain)
    assert len(renders) == 1 and again.pixels is baked.pixels, "kept from the first bake"
    plain.node_tree.nodes["Background"].inputs["Color"].default_value = (0.9, 0.1, 0.1, 1.0)
    changed = bake_world(plain)
    assert len(renders) == 2 and not np.array_equal(changed.pixels.rgb, baked.pixels.rgb)


def test_a_world_that_cannot_be_baked_is_approximated_and_said(empty_file, tmp_path, failing_world_bake):
    # The bake gets no time to run: the render goes on with the exact reading's approximations (the Sky
    # Texture read as the Background Color's own value), and a warning says why.
    scene = sky_lit_scene(lambda: sky_world('PREETHAM', 30.0), 16)
    scene.adaptive_ppm.passes, scene.adaptive_ppm.threads = 1, 0
    image, exported = with_export(lambda: rgba(render_exr(scene, tmp_path / "fallback.exr")))
    assert np.isfinite(image).all()
    name = scene.world.name
    assert exported.report.approximated('World') == {name: ["Sky Texture replaced by the background colour value"]}
    warnings = [w for w in exported.report.warnings if "could not be baked" in w]
    assert warnings == [f"World '{name}' could not be baked by Cycles, so it is approximated "
                        f"({failing_world_bake})"], exported.report.warnings


def test_an_animated_world_is_baked_at_the_frame_rendered(empty_file, tmp_path):
    # A Background Strength keyed from 1 at frame 1 to 3 at frame 11: the render of frame 11 bakes the world
    # at frame 11 (the bake's Blender evaluates the animation there), three times as bright as frame 1's.
    scene = bpy.context.scene
    world = gradient_mix_world()
    strengths = [n.inputs["Strength"] for n in world.node_tree.nodes if n.type == 'BACKGROUND']
    for frame, value in ((1, 1.0), (11, 3.0)):
        for strength in strengths:
            strength.default_value = value
            strength.keyframe_insert("default_value", frame=frame)
    scene.world = world
    means = {}
    for frame in (1, 11):
        scene.frame_set(frame)
        means[frame] = bake_world(world, frame).pixels.rgb.mean()
    assert means[11] / means[1] == pytest.approx(3.0, rel=1e-3), means


class EscAtOnce(Script):
    """Esc pressed as the render starts: while its world is being baked."""

    def esc(self, render_loop):
        return True


def test_esc_during_the_bake_kills_it_and_ends_the_render(empty_file, tmp_path, scripted_engine, monkeypatch):
    # No bake is kept from before; each Blender the bake starts is recorded, to see how it ended.
    monkeypatch.setattr(world_bake, "_bakes", type(world_bake._bakes)())
    started = []
    real_popen = world_bake.subprocess.Popen
    def popen(*args, **kwargs):
        started.append(real_popen(*args, **kwargs))
        return started[-1]
    monkeypatch.setattr(world_bake.subprocess, "Popen", popen)
    scene = sky_lit_scene(lambda: sky_world('PREETHAM', 30.0), 16)
    scene.adaptive_ppm.passes, scene.adaptive_ppm.threads = 1, 0
    scripted_engine(scene, EscAtOnce())
    render_exr(scene, tmp_path / "cancelled.exr")
    stats = engine.last_render_stats
    assert stats["cancelled"] and stats["passes"] == 0, stats
    assert len(started) == 1 and started[0].returncode == -signal.SIGKILL, [p.returncode for p in started]
    assert not [w for w in stats["export_warnings"] if "bake" in w], stats["export_warnings"]
    assert not world_bake._bakes, "a cancelled bake is not kept"
