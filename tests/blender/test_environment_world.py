"""If this fails, a world lit by an Environment Texture renders otherwise than Cycles renders it in
the same Blender: the background the camera sees (the image read in the wrong place, colour space,
projection or Mapping), or the light an HDRI with a sun brings to diffuse and glossy surfaces."""
import math

import bpy
import numpy as np
import pytest

from conftest import ENGINE_ID, build, patch, render_exr, rgba, scenes, with_export
from measure.cycles import configure_reference_cycles
from test_cycles_agreement import _replace_surface, compare_with_cycles
from test_textures import CHECKER, checker_image, srgb_to_linear


def float_image(name, pixels):
    """A float image (linear) of `pixels` ((h, w, 3), row 0 at the bottom), in memory."""
    height, width = pixels.shape[:2]
    image = bpy.data.images.new(name, width, height, alpha=False, float_buffer=True)
    rgba_pixels = np.concatenate([pixels, np.ones((height, width, 1))], axis=2)
    image.pixels.foreach_set(rgba_pixels.astype(np.float32).ravel())
    return image


def environment_world(image, strength=1.0, projection='EQUIRECTANGULAR', interpolation='Linear', mapping=None):
    """The scene's world: a Background whose Color is an Environment Texture of `image`; mapping: a
    Mapping node's (type, rotation) on a Texture Coordinate's Generated output before it."""
    world = bpy.data.worlds.new("environment")
    bpy.context.scene.world = world
    if world.node_tree is None:
        world.use_nodes = True
    tree = world.node_tree
    background = next(n for n in tree.nodes if n.type == 'BACKGROUND')
    background.inputs["Strength"].default_value = strength
    texture = tree.nodes.new('ShaderNodeTexEnvironment')
    texture.image = image
    texture.projection = projection
    texture.interpolation = interpolation
    tree.links.new(texture.outputs["Color"], background.inputs["Color"])
    if mapping is not None:
        kind, rotation = mapping
        node = tree.nodes.new('ShaderNodeMapping')
        node.vector_type = kind
        node.inputs["Rotation"].default_value = rotation
        coordinates = tree.nodes.new('ShaderNodeTexCoord')
        tree.links.new(coordinates.outputs["Generated"], node.inputs["Vector"])
        tree.links.new(node.outputs["Vector"], texture.inputs["Vector"])
    return world


def _background_camera(scene, lens=12.0, direction=(0.3, 1.0, 0.2)):
    """A wide camera at the origin of an empty scene: all it sees is the world."""
    from mathutils import Vector
    camera = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    camera.data.lens = lens
    camera.rotation_euler = Vector(direction).to_track_quat('-Z', 'Y').to_euler()
    scene.collection.objects.link(camera)
    scene.camera = camera


def _render_pair(scene, tmp_path, passes=64, samples=64):
    """(ours, Cycles) of the current scene, RGB (H, W, 3), row 0 at the top."""
    settings = scene.adaptive_ppm
    settings.passes, settings.photons_per_pass, settings.threads = passes, 1000, 0
    ours = rgba(render_exr(scene, tmp_path / "ppm.exr"))[..., :3].astype(np.float64)
    try:
        configure_reference_cycles(scene, samples, seed=1, bounces=4)
        cycles = rgba(render_exr(scene, tmp_path / "cycles.exr"))[..., :3].astype(np.float64)
    finally:
        scene.render.engine = ENGINE_ID
    return ours, cycles


def _smooth_sky():
    """A 32 x 16 environment whose texels vary smoothly (Linear interpolation of it is nearly planar
    across a pixel, so a pixel's average is its centre's value in both renderers)."""
    v, u = np.meshgrid((np.arange(16) + 0.5) / 16, (np.arange(32) + 0.5) / 32, indexing="ij")
    return np.stack([0.5 + 0.4 * np.sin(2 * math.pi * u), 0.3 + 0.25 * np.cos(math.pi * v),
                     0.2 + 0.15 * np.sin(2 * math.pi * (u + v))], axis=-1)


@pytest.mark.parametrize("case", ["equirectangular", "mirror ball", "mapping point", "mapping vector"])
def test_the_background_the_camera_sees_is_cycles_environment(empty_file, tmp_path, case):
    # Nothing but the world: each pixel is the environment along its rays, without light transport, so the
    # two renderers differ only by where and how they read the image (and by the average over each pixel of a
    # smooth function, stratified in both: well below 1e-3 relative).
    scene = bpy.context.scene
    scene.render.engine = ENGINE_ID
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 48, 32, 100
    # (The mirror ball seen towards -Y, its centre: +Y is its rim, where every direction behind meets.)
    _background_camera(scene, direction=(0.2, -1.0, 0.3) if case == "mirror ball" else (0.3, 1.0, 0.2))
    image = float_image("sky", _smooth_sky())
    kwargs = {"equirectangular": {}, "mirror ball": dict(projection='MIRROR_BALL'),
              "mapping point": dict(mapping=('POINT', (0.2, -0.3, 1.1))),
              "mapping vector": dict(mapping=('VECTOR', (0.0, 0.4, -0.7)))}[case]
    environment_world(image, strength=1.7, **kwargs)
    ours, exported = with_export(lambda: _render_pair(scene, tmp_path))
    ours, cycles = ours
    assert exported.report.approximated('World') == {}, "the Environment Texture is read exactly, not averaged"
    assert exported.scene_arrays["world"]["texture"][0] >= 0
    relative = np.abs(ours - cycles) / np.maximum(cycles, 1e-3)
    assert np.percentile(relative, 99) < 3e-3 and relative.max() < 0.03, (np.percentile(relative, 99), relative.max())
    # It can fail: the image turned by a quarter, or read without the strength, differs by far more.
    assert np.abs(np.roll(cycles, 12, axis=1) - cycles).mean() > 0.03 * cycles.mean()


def test_an_srgb_environment_is_decoded_as_cycles_decodes_it(empty_file, tmp_path):
    # A byte image in sRGB seen straight: Closest texels away from their borders, exact in both.
    scene = bpy.context.scene
    scene.render.engine = ENGINE_ID
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 48, 32, 100
    _background_camera(scene, lens=8.0, direction=(0.0, 1.0, 0.0))
    environment_world(checker_image(tmp_path), interpolation='Closest')
    ours, cycles = _render_pair(scene, tmp_path, passes=16, samples=16)
    # Both renderers jitter their 16 camera samples alike here, so even the pixels a texel border crosses
    # agree, all but a few (where a border falls between the two renderers' sample positions) to float rounding.
    close = np.abs(ours - cycles).max(axis=-1) <= 1e-4 * cycles.max()
    assert close.mean() > 0.9, close.mean()
    # Most pixels are a texel's colour decoded from sRGB (not the stored bytes, which differ by far more).
    texels = srgb_to_linear(CHECKER).reshape(-1, 3)
    nearest = np.abs(ours[..., None, :] - texels).max(axis=-1).min(axis=-1)
    assert (nearest < 1e-4).mean() > 0.5, (nearest < 1e-4).mean()
    assert np.abs(CHECKER.reshape(-1, 3) - texels).max() > 0.1


def _hdri():
    """A 64 x 32 sky: a blue gradient above, a dark ground below the horizon and a sun of 3 x 2 texels at
    about 40 degrees of elevation bringing most of the light."""
    sky = np.zeros((32, 64, 3))
    elevation = ((np.arange(32) + 0.5) / 32 - 0.5) * math.pi
    above = elevation > 0
    sky[above] = np.array([0.25, 0.35, 0.6]) * (0.6 + 0.4 * np.sin(elevation[above]))[:, None, None]
    sky[~above] = (0.05, 0.04, 0.03)
    sky[23:25, 20:23] = (60.0, 55.0, 45.0)
    return sky


# The sun's centre: texel row 24 of 32 (45 degrees up), column 21.5 of 64 (59 degrees from +X towards +Y).
HDRI_PATCHES = {  # on the floor: in the box's shadow, lit on either side; the box's sunlit top, a shaded side
    "shadow": (-0.3, -0.45, 0.0), "lit left": (-0.65, 0.35, 0.0), "lit right": (0.55, -0.5, 0.0),
    "box top": (0.0, 0.0, 0.5), "box side": (0.0, -0.25, 0.25)}


def _hdri_scene():
    materials = [scenes.MaterialSpec("floor", "DIFFUSE", (0.8, 0.8, 0.8)),
                 scenes.MaterialSpec("box", "DIFFUSE", (0.7, 0.5, 0.3))]
    objects = [scenes.quad("floor", (0.0, 0.0, 0.0), (1.5, 0.0, 0.0), (0.0, 1.5, 0.0), 0),
               scenes.box("box", (0.0, 0.0, 0.25), (0.5, 0.5, 0.5), 1)]
    camera = scenes.CameraSpec(scenes.look_at((-1.6, -2.4, 2.2), (0.0, 0.0, 0.1)), lens=40.0, sensor_width=36.0)
    scene = build(scenes.SceneSpec("hdri", objects, materials, [], camera), 96, 96)
    environment_world(float_image("hdri", _hdri()), strength=1.0)
    return scene


@pytest.mark.parametrize("direct_light", ["SAMPLED", "PHOTONS"])
def test_an_hdri_with_a_sun_lights_diffuse_surfaces_as_in_cycles(empty_file, tmp_path, direct_light):
    # The sun's shadow, the sky's light in it and the light the floor and the box pass to each other: light
    # samples by the map and BSDF samples (SAMPLED), or world photons by the map (PHOTONS).
    scene = _hdri_scene()
    compare_with_cycles(scene, HDRI_PATCHES, half=3, cycles_samples=1024,
                        ppm_settings=dict(passes=64, photons_per_pass=20000, threads=0, direct_light=direct_light),
                        tmp_path=tmp_path)


def test_an_hdri_with_a_sun_on_a_glossy_floor_agrees_with_cycles(empty_file, tmp_path):
    # A rough Glossy floor: its light samples (by the map) and BSDF samples combined by MIS at the visible point.
    # Model tolerance 2e-3, as test_glossy_plane_agrees_with_cycles: Cycles reads the Glossy BSDF's albedo
    # from a 32 x 32 table, we integrate it (measure/cycles_albedo.py: up to 5e-4 in albedo, more at the peak).
    scene = _hdri_scene()
    _replace_surface(bpy.data.materials["floor"], 'ShaderNodeBsdfGlossy', Roughness=0.4, Color=(0.8, 0.8, 0.8, 1.0))
    compare_with_cycles(scene, HDRI_PATCHES, half=3, cycles_samples=1024, cycles_seeds=4, model_tolerance=2e-3,
                        ppm_settings=dict(passes=64, photons_per_pass=20000, threads=0), tmp_path=tmp_path)


def test_film_transparent_hides_the_environment_but_keeps_its_light(empty_file, tmp_path):
    scene = _hdri_scene()
    scene.render.film_transparent = True
    settings = scene.adaptive_ppm
    settings.passes, settings.photons_per_pass, settings.threads = 4, 5000, 0
    image = rgba(render_exr(scene, tmp_path / "transparent.exr"))
    corner = image[:3, :3]  # sky only
    assert (corner[..., 3] == 0).all() and (corner[..., :3] == 0).all()
    assert patch(scene, image, HDRI_PATCHES["lit left"], 1)[:, :3].mean() > 0.1


def test_a_missing_environment_image_renders_magenta_with_one_warning(empty_file, tmp_path):
    scene = bpy.context.scene
    scene.render.engine = ENGINE_ID
    scene.render.resolution_x = scene.render.resolution_y = 8
    _background_camera(scene)
    image = checker_image(tmp_path, name="lost sky", storage="external")
    image.filepath = str(tmp_path / "nowhere" / "lost sky.png")
    image.reload()
    environment_world(image)
    ours, cycles = _render_pair(scene, tmp_path, passes=1, samples=2)
    np.testing.assert_allclose(ours, np.broadcast_to([1.0, 0.0, 1.0], ours.shape), atol=1e-6)
    np.testing.assert_allclose(cycles, np.broadcast_to([1.0, 0.0, 1.0], cycles.shape), atol=1e-4)


def test_an_environment_texture_inside_a_node_group_is_read_through_it(empty_file, tmp_path):
    # A group holding the Environment Texture (and a Mapping), its Color out to the Background.
    scene = bpy.context.scene
    scene.render.engine = ENGINE_ID
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 48, 32, 100
    _background_camera(scene)
    world = environment_world(float_image("sky", _smooth_sky()))
    tree = world.node_tree
    group = bpy.data.node_groups.new("sky group", 'ShaderNodeTree')
    if hasattr(group, "interface"):  # Blender 4+
        group.interface.new_socket("Color", in_out='OUTPUT', socket_type='NodeSocketColor')
    else:
        group.outputs.new('NodeSocketColor', "Color")
    inner = group.nodes.new('ShaderNodeTexEnvironment')
    inner.image = bpy.data.images["sky"]
    mapping = group.nodes.new('ShaderNodeMapping')
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, 0.9)
    coordinates = group.nodes.new('ShaderNodeTexCoord')
    group.links.new(coordinates.outputs["Generated"], mapping.inputs["Vector"])
    group.links.new(mapping.outputs["Vector"], inner.inputs["Vector"])
    output = group.nodes.new('NodeGroupOutput')
    group.links.new(inner.outputs["Color"], output.inputs[0])
    node = tree.nodes.new('ShaderNodeGroup')
    node.node_tree = group
    background = next(n for n in tree.nodes if n.type == 'BACKGROUND')
    tree.links.new(node.outputs[0], background.inputs["Color"])
    (ours, cycles), exported = with_export(lambda: _render_pair(scene, tmp_path))
    assert exported.report.approximated('World') == {}
    assert exported.scene_arrays["world"]["texture"][0] >= 0
    relative = np.abs(ours - cycles) / np.maximum(cycles, 1e-3)
    assert np.percentile(relative, 99) < 3e-3, np.percentile(relative, 99)


def test_pixels_that_are_not_finite_are_read_as_black_and_said(empty_file, tmp_path):
    # An EXR may hold NaN or infinite texels; the engine refuses them, so the export reads them as black and
    # names the image (the render goes on).
    sky = _smooth_sky()
    sky[3, 4] = (np.nan, 0.2, 0.2)
    sky[8, 9] = (np.inf, np.inf, np.inf)
    scene = bpy.context.scene
    scene.render.engine = ENGINE_ID
    scene.render.resolution_x = scene.render.resolution_y = 8
    _background_camera(scene)
    environment_world(float_image("broken sky", sky))
    scene.adaptive_ppm.passes, scene.adaptive_ppm.threads = 1, 0
    image, exported = with_export(lambda: rgba(render_exr(scene, tmp_path / "broken.exr")))
    assert np.isfinite(image).all() and image[..., :3].mean() > 0.1
    notes = exported.report.approximated('World')["environment"]
    assert notes == ["2 pixels of image 'broken sky' that are not finite (NaN or infinite) read as black"], notes


def test_a_world_hidden_from_camera_rays_is_black_behind_and_still_lights(empty_file, tmp_path):
    # World > Ray Visibility > Camera off: camera rays that miss see black with alpha 1, as Cycles renders it,
    # and the world still lights the floor.
    scene = _hdri_scene()
    scene.world.cycles_visibility.camera = False
    settings = scene.adaptive_ppm
    settings.passes, settings.photons_per_pass, settings.threads = 4, 5000, 0
    ours = rgba(render_exr(scene, tmp_path / "hidden.exr"))
    try:
        configure_reference_cycles(scene, 16, seed=1, bounces=4)
        cycles = rgba(render_exr(scene, tmp_path / "hidden_cycles.exr"))
    finally:
        scene.render.engine = ENGINE_ID
    for image in (ours, cycles):
        corner = image[:3, :3]  # sky only
        assert (corner[..., :3] == 0).all() and (corner[..., 3] == 1).all(), corner
        assert patch(scene, image, HDRI_PATCHES["lit left"], 1)[:, :3].mean() > 0.1
    scene.world.cycles_visibility.camera = True  # it can fail: seen, the sky is not black
    seen = rgba(render_exr(scene, tmp_path / "seen.exr"))
    assert seen[:3, :3, :3].min() > 0.02  # (the dark ground of _hdri: 0.05, 0.04, 0.03)


@pytest.mark.parametrize("source,note", [
    ("Normal", "Texture Coordinate Normal on the environment read as Generated"),
    ("vector math", "Vector Math on the environment's Vector read as the direction")])
def test_a_vector_the_engine_does_not_read_is_named(empty_file, tmp_path, failing_world_bake, source, note):
    # What feeds the environment's Vector besides Mapping nodes on Generated or Object coordinates is baked by
    # Cycles (test_world_bake.py); where the bake fails, it is read as the direction itself, and said once; the
    # Mapping on top of it still counts.
    from test_export_scene import _export
    scene = bpy.context.scene
    _background_camera(scene)
    world = environment_world(float_image("sky", _smooth_sky()), mapping=('POINT', (0.0, 0.0, 0.5)))
    tree = world.node_tree
    mapping = next(n for n in tree.nodes if n.type == 'MAPPING')
    coordinates = next(n for n in tree.nodes if n.type == 'TEX_COORD')
    if source == "Normal":
        tree.links.new(coordinates.outputs["Normal"], mapping.inputs["Vector"])
    else:
        math_node = tree.nodes.new('ShaderNodeVectorMath')
        tree.links.new(coordinates.outputs["Generated"], math_node.inputs[0])
        tree.links.new(math_node.outputs["Vector"], mapping.inputs["Vector"])
    exported = _export()
    assert exported.report.approximated('World') == {"environment": [note]}
    transform = np.array(exported.scene_arrays["world"]["vector_transform"][0])
    turn = np.array([[math.cos(0.5), -math.sin(0.5), 0.0], [math.sin(0.5), math.cos(0.5), 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(transform[:, :3], turn, atol=1e-6)
