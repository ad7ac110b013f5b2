"""If this fails, a colour reaches the engine otherwise than Cycles reads it in the same Blender: a
Blackbody node's emission, or a byte image in a linear colour space (Linear Rec.709, Rec.2020,
CIE-XYZ, ACEScg, ACES2065-1), or one the export cannot convert (read as sRGB, and said so).

Every image here is emission seen straight by an orthographic camera that the plane fills, with
Cycles' box filter of 1 pixel: a pixel inside a texel sees that texel's value alone, so both
renderers show it without noise (no light is gathered), and they differ by what they read only."""
import bpy
import numpy as np
import pytest

from adaptive_ppm_addon import engine
from conftest import ENGINE_ID, output_only_material, render_exr, rgba, with_export
from measure.cycles import configure_reference_cycles
from test_textures import CHECKER, checker_image, render_cycles, render_ppm, texel_interiors, textured_plane

# Blackbody temperatures, one strip each; the exporter's colour is an approximation (export/color.py).
TEMPERATURES = (1500.0, 2000.0, 3000.0, 4000.0, 5500.0, 6500.0, 8000.0, 10000.0, 12000.0)
STRIP = 4  # pixels per strip across and down


def _emission_strips(colors_of):
    """A row of unit planes, plane i emitting what colors_of(tree, i) links to its Emission's Color, seen
    by an orthographic camera that they fill (STRIP x STRIP pixels each); world black."""
    scene = bpy.context.scene
    scene.render.engine = ENGINE_ID
    count = len(TEMPERATURES)
    scene.render.resolution_x, scene.render.resolution_y = STRIP * count, STRIP
    scene.render.resolution_percentage = 100
    scene.world = None
    for index in range(count):
        bpy.ops.mesh.primitive_plane_add(size=1.0, location=(index + 0.5, 0.5, 0.0))
        material, tree, output = output_only_material(f"strip {index}")
        emission = tree.nodes.new('ShaderNodeEmission')
        tree.links.new(colors_of(tree, index), emission.inputs["Color"])
        tree.links.new(emission.outputs[0], output.inputs[0])
        bpy.context.object.data.materials.append(material)
    camera = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    camera.data.type = 'ORTHO'
    camera.data.ortho_scale = float(count)  # the wider side: all strips, one unit high
    camera.location = (count / 2, 0.5, 3.0)
    scene.collection.objects.link(camera)
    scene.camera = camera
    return scene


def _strip_means(image):
    """(strips, 3) mean of the inner 2 x 2 pixels of each strip (no plane edge near them)."""
    inner = image[1:STRIP - 1, :, :3].reshape(STRIP - 2, len(TEMPERATURES), STRIP, 3)[:, :, 1:STRIP - 1]
    return inner.mean(axis=(0, 2)).astype(np.float64)


def test_blackbody_emission_agrees_with_cycles(empty_file, tmp_path):
    def blackbody(tree, index):
        node = tree.nodes.new('ShaderNodeBlackbody')
        node.inputs["Temperature"].default_value = TEMPERATURES[index]
        return node.outputs["Color"]
    scene = _emission_strips(blackbody)
    settings = scene.adaptive_ppm
    settings.passes, settings.photons_per_pass, settings.threads = 1, 1000, 0
    ours = _strip_means(rgba(render_exr(scene, tmp_path / "ours.exr")))
    try:
        configure_reference_cycles(scene, 4, seed=1, bounces=1)
        cycles = _strip_means(rgba(render_exr(scene, tmp_path / "cycles.exr")))
    finally:
        scene.render.engine = ENGINE_ID
    # Both are exact emission (no noise); they differ by the exporter's approximation alone, whose bound
    # export/color.py documents: Planck integrated against a fit of the CIE 1931 curves (within 1% of the
    # tables), 3% per channel from 2000 K on and 6% at 1500 K where the channel is above 0.05 of the
    # luminance; a channel below that may be off by that bound times 0.05 (absolute).
    bound = np.where(np.array(TEMPERATURES) < 2000.0, 0.06, 0.03)[:, None]
    tolerance = bound * np.maximum(cycles, 0.05)
    report = "\n".join(f"{t:>7.0f} K: cycles {c.round(4)} ours {o.round(4)}"
                       for t, c, o in zip(TEMPERATURES, cycles, ours))
    assert np.all(np.abs(ours - cycles) <= tolerance), report
    # It can fail: from 1500 K to 12000 K the colour moves far more than the tolerance.
    assert np.ptp(cycles[:, 0]) > 10 * tolerance.max(), report


# The linear colour spaces of byte images the export converts with Blender's matrices (export/image.py),
# and the mathutils.Color method that is Blender's conversion of each to scene linear.
LINEAR_SPACES = {
    "Linear Rec.709": "from_rec709_linear_to_scene_linear",
    "Linear Rec.2020": "from_rec2020_linear_to_scene_linear",
    "Linear CIE-XYZ D65": "from_xyz_d65_to_scene_linear",
    "ACEScg": "from_acescg_to_scene_linear",
    "ACES2065-1": "from_aces_to_scene_linear",
}


def _blender_matrix(method):
    import mathutils
    return np.array([tuple(getattr(mathutils.Color(tuple(axis)), method)()) for axis in np.eye(3)]).T


def _checker_render(tmp_path, colorspace):
    image = checker_image(tmp_path, colorspace=colorspace)
    scene = textured_plane(image, interpolation='Closest')
    return scene, image


def _texel_values(pixels, inside):
    texel = texel_interiors(4)[1]
    return pixels[texel[:, None], texel[None, :]][inside]


@pytest.mark.parametrize("colorspace", list(LINEAR_SPACES))
def test_byte_images_in_linear_colour_spaces_agree_with_cycles(empty_file, tmp_path, colorspace):
    scene, _ = _checker_render(tmp_path, colorspace)
    ours = render_ppm(scene, tmp_path, passes=1)
    assert engine.last_render_stats["export_warnings"] == []
    cycles = render_cycles(scene, tmp_path, samples=4)
    inside, _ = texel_interiors(4)
    # The engine has no negative light: a colour outside Rec.709 (negative in a channel after the
    # conversion) is clipped to 0 by the export; Cycles keeps it.
    expected = np.maximum(cycles, 0.0)[inside]
    matrix = _blender_matrix(LINEAR_SPACES[colorspace])
    stored = _texel_values(CHECKER, inside)  # the bytes / 255
    # Cycles keeps a converted byte image in half floats (measured: every value it shows is one), made by
    # cutting the float's mantissa (util/half.h): the input and the output each off by up to 2^-10 relative,
    # the input's error carried through the matrix as |M| x. Ours is float32 (6e-8 relative) throughout.
    tolerance = 2.0 ** -10 * (stored @ np.abs(matrix).T + np.abs(stored @ matrix.T)) + 1e-6
    error = np.abs(ours[inside] - expected)
    worst = np.unravel_index((error - tolerance).argmax(), error.shape)
    assert np.all(error <= tolerance), (colorspace, ours[inside][worst[0]], cycles[inside][worst[0]],
                                        tolerance[worst])
    # It can fail: the conversion moves the colours by far more than that from the bytes read as they are
    # (except Linear Rec.709, the scene's own space: its matrix is the identity).
    if colorspace != "Linear Rec.709":
        assert np.abs(stored - expected).max() > 20 * tolerance.max()


def test_a_colour_space_the_export_cannot_convert_is_read_as_srgb_and_said(empty_file, tmp_path):
    # A byte image tagged with a log encoding the export does not know: it reads the bytes as sRGB (with a
    # note); so the image renders as Cycles renders the same bytes tagged sRGB, exactly (both decode the
    # sRGB curve after the lookup, in float32: 1e-4 as tests/blender/test_textures.py's assert_checker).
    spaces = bpy.types.ColorManagedInputColorspaceSettings.bl_rna.properties["name"].enum_items.keys()
    unknown = next(s for s in ("AgX Log", "Filmic Log", "ACEScct") if s in spaces)
    scene, image = _checker_render(tmp_path, unknown)
    ours, exported = with_export(lambda: render_ppm(scene, tmp_path, passes=1))
    notes = [note for notes in exported.report.approximated('Material').values() for note in notes]
    assert any(f"colour space {unknown} of image '{image.name}' read as sRGB" in note for note in notes), notes
    image.colorspace_settings.name = "sRGB"
    as_srgb = render_cycles(scene, tmp_path, samples=4)
    inside, _ = texel_interiors(4)
    assert np.abs(ours[inside] - as_srgb[inside]).max() <= 1e-4 * as_srgb.max()
    # And Cycles itself reads the log encoding otherwise: the note is needed.
    image.colorspace_settings.name = unknown
    own = render_cycles(scene, tmp_path, samples=4)
    assert np.abs(own[inside] - as_srgb[inside]).max() > 0.05 * as_srgb.max()


def _blender_decoded(pixels):
    """Blender's own sRGB decoding (mathutils, OpenColorIO's sRGB) of each colour of `pixels` (..., 3)."""
    import mathutils
    flat = [tuple(mathutils.Color(tuple(c)).from_srgb_to_scene_linear()) for c in pixels.reshape(-1, 3)]
    return np.array(flat).reshape(pixels.shape)


def test_an_environment_image_is_sent_whole_and_averaged_as_blender_decodes_it(empty_file, tmp_path):
    # The world's Environment Texture goes to the engine as a texture of its image (sRGB bytes, decoded there:
    # test_environment_world compares the result with Cycles), its scale the strength. The world's colour is
    # the image's average radiance (for the scene's warnings): each texel decoded from sRGB as Blender decodes
    # it, weighted by the solid angle of its row (cos of the latitude), times the strength.
    from test_export_scene import _export
    image = checker_image(tmp_path)
    scene = bpy.context.scene
    camera = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    scene.collection.objects.link(camera)
    scene.camera = camera
    world = bpy.data.worlds.new("sky")
    scene.world = world
    if world.node_tree is None:
        world.use_nodes = True
    tree = world.node_tree
    background = next(n for n in tree.nodes if n.type == 'BACKGROUND')
    background.inputs["Strength"].default_value = 2.0
    texture = tree.nodes.new('ShaderNodeTexEnvironment')
    texture.image = image
    tree.links.new(texture.outputs["Color"], background.inputs["Color"])
    exported = _export()
    record = exported.scene_arrays["world"][0]
    textures, images = exported.scene_arrays["textures"], exported.scene_arrays["images"]
    assert record["texture"] >= 0 and record["projection"] == 0
    assert tuple(textures[record["texture"]]["scale"]) == (2.0, 2.0, 2.0)
    assert (images[textures[record["texture"]]["image"]]["width"], images[0]["height"]) == (4, 4)
    assert exported.report.approximated('World') == {}
    latitude = (np.arange(4) + 0.5) / 4 * np.pi - np.pi / 2  # row 0 at the bottom
    weights = np.cos(latitude)[:, None, None]
    expected = 2.0 * (_blender_decoded(CHECKER) * weights).sum(axis=(0, 1)) / (weights.sum() * 4)
    # float32 pixels and sums: 1e-6 relative.
    np.testing.assert_allclose(record["color"], expected, rtol=1e-6)
    # It can fail: the bytes averaged as they are, or without the weights, give other colours.
    assert np.abs(2.0 * CHECKER.mean(axis=(0, 1)) - expected).min() > 0.01
    assert np.abs(2.0 * _blender_decoded(CHECKER).mean(axis=(0, 1)) - expected).max() > 1e-3


def test_each_image_of_an_export_is_its_own(empty_file, tmp_path):
    # Nine one-texel Non-Color images, one per strip, in one export: each strip emits its own image's colour
    # (read as stored: exact but for float32, 1e-6), none another's.
    levels = np.arange(1, len(TEMPERATURES) + 1) * 25  # bytes: exact in the 8-bit image
    colors = np.stack([levels, levels // 2, levels // 4], axis=1) / 255
    images = [checker_image(tmp_path, name=f"one {i}", colorspace="Non-Color", pixels=c[None, None, :])
              for i, c in enumerate(colors)]

    def textured(tree, index):
        node = tree.nodes.new('ShaderNodeTexImage')
        node.image = images[index]
        return node.outputs["Color"]
    scene = _emission_strips(textured)
    settings = scene.adaptive_ppm
    settings.passes, settings.photons_per_pass, settings.threads = 1, 1000, 0
    ours = _strip_means(rgba(render_exr(scene, tmp_path / "ours.exr")))
    np.testing.assert_allclose(ours, colors, rtol=1e-6)
