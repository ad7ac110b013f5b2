"""If these fail, a shader node that the engine evaluates per point (export/node_program.py,
native/src/shader_program.cpp) computes something else than Cycles' SVM: each node, in each mode, feeds
the colour of an Emission shader on a plane or a sphere that an orthographic camera sees whole, and the
image is compared with Cycles' in the same process (a texture-only comparison: no light but the
emission). Pixels whose Cycles neighbourhood is not smooth (a checker's edge, a ramp's step) are left
out: there the box filter's average over an edge is noisy in both engines; everywhere else a pixel is
a smooth function's mean over the pixel, which both estimate to far below the tolerance."""
import math

import bpy
import numpy as np
import pytest

from conftest import ENGINE_ID, output_only_material, render_exr, rgba, with_export
from cycles_blocks import assert_blocks_agree, render_cycles as render_cycles_seeds, render_ppm as render_ppm_seeds
from measure.cycles import configure_reference_cycles
from measure.program_scenes import (LIT_MATERIALS, cube_and_sphere_scene, generated, link, node, normal_mapped,
                                    socket, wave_normal_image, with_program_materials)
from test_textures import checker_image

SIZE = 48
# A pixel agrees within Z standard errors of the difference, its noise taken from Cycles' two seeds
# (smoothed over the pixel's 3 x 3 neighbours), plus FLOOR relative: float32 arithmetic in two kernels,
# where a smooth pixel's own noise is far smaller.
Z = 5.0
FLOOR = 2e-3
SMOOTH = 0.01      # a pixel is compared where Cycles' second differences around it are at most this (relative)
AGREEING = 0.99    # of the compared pixels


@pytest.fixture(autouse=True)
def fresh_file(empty_file):
    """Every case starts from an empty file: settings an earlier test left on the scene (film, exposure,
    the engine's own) must not reach these comparisons."""
    return empty_file


def program_scene(build, shape='PLANE'):
    """A plane 2 x 2 (UV [0, 1]^2) or a smooth UV sphere of radius 1 whose Emission colour is what
    build(tree, emission) links to it, seen from above by an orthographic camera it fills; no world."""
    scene = bpy.context.scene
    scene.render.engine = ENGINE_ID
    scene.render.resolution_x = scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100
    scene.world = None
    for obj in list(scene.objects):
        bpy.data.objects.remove(obj)
    if shape == 'PLANE':
        bpy.ops.mesh.primitive_plane_add(size=2.0)
    else:
        bpy.ops.mesh.primitive_uv_sphere_add(radius=1.0, segments=64, ring_count=32)
        bpy.ops.object.shade_smooth()
    target = bpy.context.object
    material, tree, output = output_only_material("program")
    emission = tree.nodes.new('ShaderNodeEmission')
    tree.links.new(emission.outputs[0], output.inputs["Surface"])
    build(tree, emission)
    target.data.materials.append(material)
    camera_above(scene, 2.0)
    return scene


def camera_above(scene, width):
    """The scene's camera: orthographic, `width` wide, 3 m above the origin looking down."""
    camera = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    camera.data.type = 'ORTHO'
    camera.data.ortho_scale = width
    camera.location = (0.0, 0.0, 3.0)
    scene.collection.objects.link(camera)
    scene.camera = camera


def render_both(scene, tmp_path, samples=64):
    settings = scene.adaptive_ppm
    settings.passes, settings.photons_per_pass, settings.seed, settings.threads = samples, 1000, 0, 0
    settings.max_bounces = 0
    (ours, exported) = with_export(lambda: rgba(render_exr(scene, tmp_path / "ppm.exr"))[..., :3].astype(np.float64))
    engine_id = scene.render.engine
    cycles = []
    try:
        for seed in (1, 2):
            configure_reference_cycles(scene, samples, seed=seed, bounces=0)
            cycles.append(rgba(render_exr(scene, tmp_path / f"cycles_{seed}.exr"))[..., :3].astype(np.float64))
    finally:
        scene.render.engine = engine_id
    return ours, np.array(cycles), exported


def assert_agrees(ours, cycles_seeds, exported, varies=True):
    """ours (H, W, 3) of one seed, cycles_seeds (2, H, W, 3): at least AGREEING of the smooth pixels agree."""
    cycles = cycles_seeds.mean(axis=0)
    assert "nodes" in exported.scene_arrays, f"no program was compiled: {exported.report.messages()}"
    # Smooth: Cycles' image is nearly linear across the pixel and its neighbours (its second
    # differences are small), so no edge of the texture falls within a pixel of it.
    padded = np.pad(cycles, ((1, 1), (1, 1), (0, 0)), mode='edge')
    centre = padded[1:-1, 1:-1]
    bend = np.maximum(np.abs(centre - 0.5 * (padded[:-2, 1:-1] + padded[2:, 1:-1])),
                      np.abs(centre - 0.5 * (padded[1:-1, :-2] + padded[1:-1, 2:])))
    linear = np.pad((bend <= SMOOTH * (1.0 + np.abs(centre))).all(axis=2), 1, constant_values=False)
    smooth = (linear[1:-1, 1:-1] & linear[:-2, 1:-1] & linear[2:, 1:-1] & linear[1:-1, :-2] & linear[1:-1, 2:])
    assert smooth.mean() > 0.15, f"only {smooth.mean():.0%} of the pixels are smooth enough to compare"
    if varies:  # the comparison could fail: the value changes over the image
        assert np.ptp(cycles[smooth]) > 0.05, "the test image is (nearly) constant"
    # One render's pixel variance, d^2 / 2 of the seeds' difference, averaged over the 3 x 3 neighbours;
    # ours (one render) less the mean of Cycles' two has 1.5 times it.
    variance = np.pad((cycles_seeds[0] - cycles_seeds[1]) ** 2 / 2, ((1, 1), (1, 1), (0, 0)), mode='edge')
    variance = sum(variance[i:i + SIZE, j:j + SIZE] for i in range(3) for j in range(3)) / 9
    error = np.abs(ours - cycles) <= Z * np.sqrt(1.5 * variance) + FLOOR * (1.0 + np.abs(cycles))
    agreeing = error.all(axis=2)[smooth].mean()
    worst = np.unravel_index(np.argmax(np.where(smooth[..., None], np.abs(ours - cycles), 0)), ours.shape)
    assert agreeing >= AGREEING, (f"{agreeing:.1%} of the smooth pixels agree; worst at {worst[:2]}: "
                                  f"ours {ours[worst[:2]]}, Cycles {cycles[worst[:2]]}")


def three_channels(tree, emission, outputs):
    """Combine XYZ of three float outputs into the Emission colour."""
    combine = node(tree, 'ShaderNodeCombineXYZ')
    for socket, out in zip(combine.inputs, outputs):
        link(tree, out, socket)
    link(tree, combine.outputs[0], emission.inputs["Color"])


def separate_generated(tree, scale=1.0, offset=0.0):
    """X, Y, Z outputs of Generated * scale + offset."""
    mapping = node(tree, 'ShaderNodeMapping', vector_type='POINT')
    mapping.inputs["Scale"].default_value = (scale,) * 3
    mapping.inputs["Location"].default_value = (offset,) * 3
    link(tree, generated(tree), mapping.inputs["Vector"])
    separate = node(tree, 'ShaderNodeSeparateXYZ')
    link(tree, mapping.outputs[0], separate.inputs[0])
    return separate.outputs


MATH_OPERATIONS = [op.identifier for op in bpy.types.ShaderNodeMath.bl_rna.properties["operation"].enum_items]


@pytest.mark.parametrize("operations", [MATH_OPERATIONS[i:i + 3] for i in range(0, len(MATH_OPERATIONS), 3)],
                         ids=lambda ops: "-".join(o.lower() for o in ops))
def test_math_operations_match_cycles(operations, tmp_path):
    def build(tree, emission):
        x, y, _ = separate_generated(tree, scale=1.6, offset=0.2)
        outs = []
        for op in operations:
            math_node = node(tree, 'ShaderNodeMath', operation=op)
            link(tree, x, math_node.inputs[0])
            link(tree, y, math_node.inputs[1])
            math_node.inputs[2].default_value = 0.3
            # Keep every channel in the range an emission shows (Cycles and ours both clamp nothing).
            absolute = node(tree, 'ShaderNodeMath', operation='ABSOLUTE')
            link(tree, math_node.outputs[0], absolute.inputs[0])
            outs.append(absolute.outputs[0])
        three_channels(tree, emission, outs)

    ours, cycles, exported = render_both(program_scene(build), tmp_path)
    assert_agrees(ours, cycles, exported, varies=False)


def test_math_clamp_matches_cycles(tmp_path):
    def build(tree, emission):
        x, y, _ = separate_generated(tree, scale=3.0, offset=-1.0)
        math_node = node(tree, 'ShaderNodeMath', operation='MULTIPLY', use_clamp=True)
        link(tree, x, math_node.inputs[0])
        link(tree, y, math_node.inputs[1])
        link(tree, math_node.outputs[0], emission.inputs["Color"])

    assert_agrees(*render_both(program_scene(build), tmp_path))


VECTOR_OPERATIONS = [op.identifier for op in
                     bpy.types.ShaderNodeVectorMath.bl_rna.properties["operation"].enum_items]


@pytest.mark.parametrize("operation", VECTOR_OPERATIONS)
def test_vector_math_operations_match_cycles(operation, tmp_path):
    def build(tree, emission):
        mapping = node(tree, 'ShaderNodeMapping', vector_type='POINT')
        mapping.inputs["Scale"].default_value = (2.0, 1.5, 1.0)
        mapping.inputs["Location"].default_value = (-0.6, 0.3, 0.2)
        link(tree, generated(tree), mapping.inputs["Vector"])
        vector = node(tree, 'ShaderNodeVectorMath', operation=operation)
        link(tree, mapping.outputs[0], vector.inputs[0])
        vector.inputs[1].default_value = (0.7, -0.4, 1.3)
        vector.inputs[2].default_value = (0.2, 0.9, -0.5)
        socket(vector, "Scale").default_value = 0.8
        out = vector.outputs["Value"] if operation in ('DOT_PRODUCT', 'DISTANCE', 'LENGTH') else vector.outputs[0]
        absolute = node(tree, 'ShaderNodeVectorMath', operation='ABSOLUTE')
        link(tree, out, absolute.inputs[0])
        link(tree, absolute.outputs[0], emission.inputs["Color"])

    ours, cycles, exported = render_both(program_scene(build), tmp_path)
    assert_agrees(ours, cycles, exported, varies=False)


BLEND_TYPES = [b.identifier for b in bpy.types.ShaderNodeMix.bl_rna.properties["blend_type"].enum_items]


@pytest.mark.parametrize("blend", BLEND_TYPES)
def test_mix_color_blend_modes_match_cycles(blend, tmp_path):
    def build(tree, emission):
        mix = node(tree, 'ShaderNodeMix', data_type='RGBA', blend_type=blend)
        hue = node(tree, 'ShaderNodeCombineColor', mode='HSV')
        x, y, _ = separate_generated(tree)
        link(tree, x, hue.inputs[0])
        link(tree, y, hue.inputs[1])
        hue.inputs[2].default_value = 0.9
        link(tree, hue.outputs[0], mix.inputs[6])   # A (colour)
        mix.inputs[7].default_value = (0.25, 0.6, 0.85, 1.0)  # B (colour)
        mix.inputs[0].default_value = 0.7           # Factor (float)
        link(tree, mix.outputs[2], emission.inputs["Color"])  # Result (colour)

    assert_agrees(*render_both(program_scene(build), tmp_path))


@pytest.mark.parametrize("data_type", ['FLOAT', 'VECTOR', 'NON_UNIFORM', 'MIX_RGB'])
def test_mix_float_vector_and_legacy_match_cycles(data_type, tmp_path):
    def build(tree, emission):
        x, y, _ = separate_generated(tree, scale=1.4, offset=-0.2)
        if data_type == 'MIX_RGB':
            mix = node(tree, 'ShaderNodeMixRGB', blend_type='OVERLAY', use_clamp=True)
            link(tree, generated(tree), mix.inputs["Color1"])
            mix.inputs["Color2"].default_value = (0.9, 0.2, 0.5, 1.0)
            link(tree, x, mix.inputs["Fac"])
            link(tree, mix.outputs[0], emission.inputs["Color"])
            return
        mix = node(tree, 'ShaderNodeMix', data_type='VECTOR' if data_type == 'NON_UNIFORM' else data_type)
        if data_type == 'NON_UNIFORM':
            mix.factor_mode = 'NON_UNIFORM'
        sockets = {s.identifier: s for s in mix.inputs}
        if data_type == 'FLOAT':
            link(tree, x, sockets["Factor_Float"])
            link(tree, y, sockets["A_Float"])
            sockets["B_Float"].default_value = 0.8
            link(tree, mix.outputs[0], emission.inputs["Color"])
        else:
            link(tree, generated(tree), sockets["Factor_Vector" if data_type == 'NON_UNIFORM' else "Factor_Float"])
            if data_type == 'VECTOR':
                link(tree, x, sockets["Factor_Float"])
            link(tree, generated(tree), sockets["A_Vector"])
            sockets["B_Vector"].default_value = (0.1, 0.9, 0.4)
            link(tree, mix.outputs[1], emission.inputs["Color"])

    assert_agrees(*render_both(program_scene(build), tmp_path))


@pytest.mark.parametrize("interpolation", ['CONSTANT', 'LINEAR', 'EASE', 'B_SPLINE', 'CARDINAL'])
def test_color_ramp_matches_cycles(interpolation, tmp_path):
    def build(tree, emission):
        x, _, _ = separate_generated(tree)
        ramp = node(tree, 'ShaderNodeValToRGB')
        ramp.color_ramp.interpolation = interpolation
        elements = ramp.color_ramp.elements
        elements[0].position, elements[0].color = 0.1, (0.9, 0.1, 0.1, 1.0)
        elements[1].position, elements[1].color = 0.85, (0.1, 0.3, 0.9, 0.2)
        middle = elements.new(0.45)
        middle.color = (0.2, 0.9, 0.3, 0.6)
        link(tree, x, ramp.inputs["Fac"])
        mix = node(tree, 'ShaderNodeMix', data_type='RGBA', blend_type='MULTIPLY')
        mix.inputs[0].default_value = 1.0
        link(tree, ramp.outputs["Color"], mix.inputs[6])
        link(tree, ramp.outputs["Alpha"], mix.inputs[7])  # a float on a colour socket: grey
        link(tree, mix.outputs[2], emission.inputs["Color"])

    assert_agrees(*render_both(program_scene(build), tmp_path))


@pytest.mark.parametrize("scale", [2.0, 3.5])
def test_checker_texture_matches_cycles(scale, tmp_path):
    def build(tree, emission):
        checker = node(tree, 'ShaderNodeTexChecker')
        checker.inputs["Scale"].default_value = scale
        checker.inputs["Color1"].default_value = (0.9, 0.3, 0.1, 1.0)
        checker.inputs["Color2"].default_value = (0.1, 0.2, 0.7, 1.0)
        mix = node(tree, 'ShaderNodeMix', data_type='RGBA', blend_type='ADD')
        link(tree, checker.outputs["Color"], mix.inputs[6])
        link(tree, checker.outputs["Fac"], mix.inputs[7])
        mix.inputs[0].default_value = 0.5
        link(tree, mix.outputs[2], emission.inputs["Color"])

    assert_agrees(*render_both(program_scene(build), tmp_path))


def test_colour_adjustments_match_cycles(tmp_path):
    """Invert, Gamma, Bright/Contrast and Hue/Saturation/Value in a chain."""
    def build(tree, emission):
        x, y, _ = separate_generated(tree)
        hsv = node(tree, 'ShaderNodeCombineColor', mode='HSV')
        link(tree, x, hsv.inputs[0])
        hsv.inputs[1].default_value = 0.7
        link(tree, y, hsv.inputs[2])
        invert = node(tree, 'ShaderNodeInvert')
        invert.inputs["Fac"].default_value = 0.3
        link(tree, hsv.outputs[0], invert.inputs["Color"])
        gamma = node(tree, 'ShaderNodeGamma')
        gamma.inputs["Gamma"].default_value = 1.8
        link(tree, invert.outputs[0], gamma.inputs["Color"])
        contrast = node(tree, 'ShaderNodeBrightContrast')
        contrast.inputs["Bright"].default_value = 0.1
        contrast.inputs["Contrast"].default_value = 0.4
        link(tree, gamma.outputs[0], contrast.inputs["Color"])
        hue = node(tree, 'ShaderNodeHueSaturation')
        hue.inputs["Hue"].default_value = 0.3
        hue.inputs["Saturation"].default_value = 1.4
        hue.inputs["Value"].default_value = 0.9
        link(tree, x, hue.inputs["Fac"])
        link(tree, contrast.outputs[0], hue.inputs["Color"])
        link(tree, hue.outputs[0], emission.inputs["Color"])

    assert_agrees(*render_both(program_scene(build), tmp_path))


def test_separate_color_hsv_clamp_and_map_range_match_cycles(tmp_path):
    def build(tree, emission):
        separate = node(tree, 'ShaderNodeSeparateColor', mode='HSV')
        link(tree, generated(tree), separate.inputs[0])
        clamp = node(tree, 'ShaderNodeClamp', clamp_type='RANGE')
        link(tree, separate.outputs[0], clamp.inputs["Value"])
        clamp.inputs["Min"].default_value, clamp.inputs["Max"].default_value = 0.8, 0.2
        ranges = []
        for kind in ('LINEAR', 'STEPPED', 'SMOOTHSTEP'):
            map_range = node(tree, 'ShaderNodeMapRange', interpolation_type=kind, clamp=kind == 'LINEAR')
            sockets = {s.identifier: s for s in map_range.inputs}
            link(tree, separate.outputs[1 if kind != 'SMOOTHSTEP' else 2], sockets["Value"])
            sockets["From Min"].default_value = 0.2
            socket(map_range, "To Max").default_value = 1.5
            socket(map_range, "Steps").default_value = 4.0
            ranges.append(map_range.outputs[0])
        maximum = node(tree, 'ShaderNodeMath', operation='MAXIMUM')
        link(tree, clamp.outputs[0], maximum.inputs[0])
        link(tree, ranges[0], maximum.inputs[1])
        three_channels(tree, emission, [maximum.outputs[0], ranges[1], ranges[2]])

    assert_agrees(*render_both(program_scene(build), tmp_path))


@pytest.mark.parametrize("vector_type", ['POINT', 'TEXTURE', 'VECTOR', 'NORMAL'])
def test_mapping_types_match_cycles(vector_type, tmp_path):
    def build(tree, emission):
        mapping = node(tree, 'ShaderNodeMapping', vector_type=vector_type)
        mapping.inputs["Rotation"].default_value = (0.3, -0.5, 0.9)
        mapping.inputs["Scale"].default_value = (1.5, 0.7, 1.2)
        if vector_type in ('POINT', 'TEXTURE'):
            mapping.inputs["Location"].default_value = (0.2, -0.1, 0.3)
        link(tree, generated(tree), mapping.inputs["Vector"])
        absolute = node(tree, 'ShaderNodeVectorMath', operation='ABSOLUTE')
        link(tree, mapping.outputs[0], absolute.inputs[0])
        link(tree, absolute.outputs[0], emission.inputs["Color"])

    assert_agrees(*render_both(program_scene(build), tmp_path))


@pytest.mark.parametrize("output", ["Object", "Normal", "Generated", "Reflection"])
def test_texture_coordinates_on_a_sphere_match_cycles(output, tmp_path):
    def build(tree, emission):
        coordinates = node(tree, 'ShaderNodeTexCoord')
        absolute = node(tree, 'ShaderNodeVectorMath', operation='ABSOLUTE')
        link(tree, coordinates.outputs[output], absolute.inputs[0])
        link(tree, absolute.outputs[0], emission.inputs["Color"])

    scene = program_scene(build, shape='SPHERE')
    sphere = next(o for o in scene.objects if o.type == 'MESH')
    sphere.location = (0.1, -0.2, 0.0)
    sphere.rotation_euler = (0.4, 0.2, 0.7)
    sphere.scale = (0.8, 0.8, 0.8)
    assert_agrees(*render_both(scene, tmp_path))


@pytest.mark.parametrize("output", ["Fresnel", "Facing", "IOR", "Incoming"])
def test_view_dependent_nodes_on_a_sphere_match_cycles(output, tmp_path):
    """Fresnel and Layer Weight read the view: on a sphere seen from above they vary from the centre to
    the rim (their Blend and IOR through a linked value, as users drive them)."""
    def build(tree, emission):
        x, _, _ = separate_generated(tree, scale=0.4, offset=0.2)
        if output == "IOR":
            fresnel = node(tree, 'ShaderNodeFresnel')
            add = node(tree, 'ShaderNodeMath', operation='ADD')
            link(tree, x, add.inputs[0])
            add.inputs[1].default_value = 1.3
            link(tree, add.outputs[0], fresnel.inputs["IOR"])
            out = fresnel.outputs[0]
        elif output == "Incoming":
            geometry = node(tree, 'ShaderNodeNewGeometry')
            dot = node(tree, 'ShaderNodeVectorMath', operation='DOT_PRODUCT')
            link(tree, geometry.outputs["Incoming"], dot.inputs[0])
            link(tree, geometry.outputs["Normal"], dot.inputs[1])
            out = dot.outputs["Value"]
        else:
            weight = node(tree, 'ShaderNodeLayerWeight')
            link(tree, x, weight.inputs["Blend"])
            out = weight.outputs[output]
        link(tree, out, emission.inputs["Color"])

    assert_agrees(*render_both(program_scene(build, shape='SPHERE'), tmp_path))


def test_an_image_read_at_generated_coordinates_through_a_ramp_matches_cycles(tmp_path):
    """An Image Texture inside a program: its Vector from Generated through Mapping, its colour through a
    Color Ramp (the image's own fast path reads the UV map only)."""
    image = checker_image(tmp_path, storage="file", colorspace="Non-Color")

    def build(tree, emission):
        mapping = node(tree, 'ShaderNodeMapping', vector_type='POINT')
        mapping.inputs["Rotation"].default_value = (0.0, 0.0, 0.4)
        link(tree, generated(tree), mapping.inputs["Vector"])
        texture = node(tree, 'ShaderNodeTexImage', interpolation='Linear')
        texture.image = image
        link(tree, mapping.outputs[0], texture.inputs["Vector"])
        ramp = node(tree, 'ShaderNodeValToRGB')
        link(tree, texture.outputs["Color"], ramp.inputs["Fac"])
        mix = node(tree, 'ShaderNodeMix', data_type='RGBA', blend_type='MIX')
        link(tree, ramp.outputs["Color"], mix.inputs[6])
        link(tree, texture.outputs["Color"], mix.inputs[7])
        mix.inputs[0].default_value = 0.5
        link(tree, mix.outputs[2], emission.inputs["Color"])

    assert_agrees(*render_both(program_scene(build), tmp_path))


NOISE_TYPES = [t.identifier for t in bpy.types.ShaderNodeTexNoise.bl_rna.properties["noise_type"].enum_items]


@pytest.mark.parametrize("dimensions", ['1D', '2D', '3D', '4D'])
@pytest.mark.parametrize("noise_type", NOISE_TYPES)
def test_noise_texture_matches_cycles(noise_type, dimensions, tmp_path):
    """Cycles' own Perlin noise, hash and fractals: the Fac of every type, fractional detail, distortion; W from
    the point's x (1D reads W alone)."""
    def build(tree, emission):
        noise = node(tree, 'ShaderNodeTexNoise', noise_type=noise_type, noise_dimensions=dimensions)
        noise.inputs["Scale"].default_value = 1.5
        noise.inputs["Detail"].default_value = 1.5
        noise.inputs["Distortion"].default_value = 0.2
        x, _, _ = separate_generated(tree, scale=1.3, offset=0.1)
        link(tree, x, socket(noise, "W"))
        link(tree, noise.outputs["Fac"], emission.inputs["Color"])

    assert_agrees(*render_both(program_scene(build), tmp_path))


@pytest.mark.parametrize("noise_type", ['HYBRID_MULTIFRACTAL', 'RIDGED_MULTIFRACTAL', 'HETERO_TERRAIN'])
def test_noise_texture_with_linked_offset_and_gain_and_colour_in_4d_matches_cycles(noise_type, tmp_path):
    def build(tree, emission):
        noise = node(tree, 'ShaderNodeTexNoise', noise_type=noise_type, noise_dimensions='4D')
        noise.inputs["Scale"].default_value = 1.2
        x, y, _ = separate_generated(tree, scale=0.5, offset=0.3)
        link(tree, x, socket(noise, "Offset"))
        link(tree, y, socket(noise, "Gain"))
        socket(noise, "W").default_value = 0.4
        link(tree, noise.outputs["Color"], emission.inputs["Color"])

    assert_agrees(*render_both(program_scene(build), tmp_path))


def test_noise_texture_colour_through_a_ramp_matches_cycles(tmp_path):
    def build(tree, emission):
        noise = node(tree, 'ShaderNodeTexNoise')
        noise.inputs["Scale"].default_value = 2.0
        noise.inputs["Detail"].default_value = 1.0
        ramp = node(tree, 'ShaderNodeValToRGB')
        ramp.color_ramp.elements[0].color = (0.1, 0.05, 0.4, 1.0)
        link(tree, noise.outputs["Fac"], ramp.inputs["Fac"])
        mix = node(tree, 'ShaderNodeMix', data_type='RGBA', blend_type='MULTIPLY')
        mix.inputs[0].default_value = 1.0
        link(tree, ramp.outputs["Color"], mix.inputs[6])
        link(tree, noise.outputs["Color"], mix.inputs[7])
        link(tree, mix.outputs[2], emission.inputs["Color"])

    assert_agrees(*render_both(program_scene(build), tmp_path))


VORONOI_CASES = [  # (dimensions, feature, metric, output, detail, normalize)
    ('3D', 'F1', 'EUCLIDEAN', "Distance", 1.5, False),
    ('3D', 'F2', 'EUCLIDEAN', "Distance", 1.5, True),
    ('3D', 'SMOOTH_F1', 'EUCLIDEAN', "Distance", 0.0, False),
    ('3D', 'DISTANCE_TO_EDGE', 'EUCLIDEAN', "Distance", 1.5, True),
    ('3D', 'N_SPHERE_RADIUS', 'EUCLIDEAN', "Radius", 0.0, False),
    ('3D', 'F1', 'MANHATTAN', "Distance", 0.0, False),
    ('3D', 'F1', 'CHEBYCHEV', "Distance", 0.0, False),
    ('3D', 'F1', 'MINKOWSKI', "Distance", 0.0, False),
    ('3D', 'F1', 'EUCLIDEAN', "Color", 1.0, True),
    ('3D', 'F2', 'EUCLIDEAN', "Position", 0.0, False),
    ('2D', 'F1', 'EUCLIDEAN', "Color", 0.0, False),
    ('2D', 'SMOOTH_F1', 'MANHATTAN', "Position", 1.0, False),
    ('2D', 'F2', 'MINKOWSKI', "Distance", 0.0, False),
]


@pytest.mark.parametrize("case", VORONOI_CASES, ids=lambda c: "-".join(str(x).lower() for x in c))
def test_voronoi_texture_matches_cycles(case, tmp_path):
    """Cycles' cells (5.0 hashes their integer coordinates), each feature and metric, the fractal octaves and
    their normalization, and the Distance, Color, Position and Radius outputs. Edges between cells are where
    the image is not smooth, and are left out."""
    dimensions, feature, metric, output, detail, normalize = case

    def build(tree, emission):
        voronoi = node(tree, 'ShaderNodeTexVoronoi', voronoi_dimensions=dimensions, feature=feature, distance=metric)
        if hasattr(voronoi, "normalize"):
            voronoi.normalize = normalize
        for identifier, value in (("Scale", 2.0), ("Detail", detail), ("Exponent", 1.5), ("Randomness", 0.8)):
            socket(voronoi, identifier).default_value = value
        link(tree, voronoi.outputs[output], emission.inputs["Color"])

    assert_agrees(*render_both(program_scene(build), tmp_path))


GRADIENT_TYPES = [t.identifier for t in bpy.types.ShaderNodeTexGradient.bl_rna.properties["gradient_type"].enum_items]


@pytest.mark.parametrize("types", [GRADIENT_TYPES[i:i + 3] for i in range(0, len(GRADIENT_TYPES), 3)],
                         ids=lambda types: "-".join(t.lower() for t in types))
def test_gradient_texture_matches_cycles(types, tmp_path):
    """Every type, on Generated mapped to [-1.2, 1.2] (so that the clamped and the spherical parts show), up to
    three in the colour's channels."""
    def build(tree, emission):
        mapping = node(tree, 'ShaderNodeMapping', vector_type='POINT')
        mapping.inputs["Scale"].default_value = (2.4, 2.4, 2.4)
        mapping.inputs["Location"].default_value = (-1.2, -1.2, -1.2)
        link(tree, generated(tree), mapping.inputs["Vector"])
        outs = []
        for kind in types:
            gradient = node(tree, 'ShaderNodeTexGradient', gradient_type=kind)
            link(tree, mapping.outputs[0], gradient.inputs["Vector"])
            outs.append(gradient.outputs["Fac"])
        three_channels(tree, emission, outs)

    assert_agrees(*render_both(program_scene(build), tmp_path))


@pytest.mark.parametrize("dimensions,output", [('1D', "Color"), ('2D', "Color"), ('3D', "Color"), ('4D', "Color"),
                                               ('3D', "Value")])
def test_white_noise_matches_cycles(dimensions, output, tmp_path):
    """A hash of the exact coordinates: fed whole cells (the floor of Generated's x and y times 4, z 0, W from the
    cell's x), so that each cell's value is one hash of the same floats in both engines (a flat plane's Generated
    z is 0.5 give or take float rounding: its floor would differ from point to point)."""
    def build(tree, emission):
        scaled = node(tree, 'ShaderNodeVectorMath', operation='MULTIPLY')
        scaled.inputs[1].default_value = (4.0, 4.0, 0.0)
        link(tree, generated(tree), scaled.inputs[0])
        cells = node(tree, 'ShaderNodeVectorMath', operation='FLOOR')
        link(tree, scaled.outputs[0], cells.inputs[0])
        x = node(tree, 'ShaderNodeSeparateXYZ')
        link(tree, cells.outputs[0], x.inputs[0])
        noise = node(tree, 'ShaderNodeTexWhiteNoise', noise_dimensions=dimensions)
        link(tree, cells.outputs[0], socket(noise, "Vector"))
        link(tree, x.outputs["X"], socket(noise, "W"))
        link(tree, noise.outputs[output], emission.inputs["Color"])

    assert_agrees(*render_both(program_scene(build), tmp_path))


@pytest.mark.parametrize("wave", [('BANDS', 'X', 'SIN', 0.0), ('BANDS', 'DIAGONAL', 'SAW', 2.0),
                                  ('RINGS', 'SPHERICAL', 'TRI', 1.0), ('RINGS', 'Z', 'SIN', 0.5)],
                         ids=lambda w: "-".join(str(x).lower() for x in w))
def test_wave_texture_matches_cycles(wave, tmp_path):
    """Bands and rings in their directions, each profile, and the distortion by fBM noise of fractional detail."""
    wave_type, direction, profile, distortion = wave

    def build(tree, emission):
        texture = node(tree, 'ShaderNodeTexWave', wave_type=wave_type, wave_profile=profile)
        if wave_type == 'BANDS':
            texture.bands_direction = direction
        else:
            texture.rings_direction = direction
        texture.inputs["Scale"].default_value = 0.6
        texture.inputs["Distortion"].default_value = distortion
        texture.inputs["Detail"].default_value = 2.5
        texture.inputs["Phase Offset"].default_value = 0.7
        link(tree, texture.outputs["Fac"], emission.inputs["Color"])

    assert_agrees(*render_both(program_scene(build), tmp_path))


@pytest.mark.parametrize("depth,output", [(0, "Color"), (2, "Color"), (10, "Color"), (4, "Fac")])
def test_magic_texture_matches_cycles(depth, output, tmp_path):
    def build(tree, emission):
        texture = node(tree, 'ShaderNodeTexMagic', turbulence_depth=depth)
        texture.inputs["Scale"].default_value = 0.4
        texture.inputs["Distortion"].default_value = 1.0
        link(tree, texture.outputs[output], emission.inputs["Color"])

    assert_agrees(*render_both(program_scene(build), tmp_path))


@pytest.mark.parametrize("rotation_type", [t.identifier for t in
                                           bpy.types.ShaderNodeVectorRotate.bl_rna.properties["rotation_type"].enum_items])
@pytest.mark.parametrize("invert", [False, True])
def test_vector_rotate_matches_cycles(rotation_type, invert, tmp_path):
    """Every rotation type about a centre, inverted or not; the rotated Generated's absolute value."""
    def build(tree, emission):
        rotate = node(tree, 'ShaderNodeVectorRotate', rotation_type=rotation_type, invert=invert)
        link(tree, generated(tree), rotate.inputs["Vector"])
        socket(rotate, "Center").default_value = (0.3, 0.2, 0.1)
        socket(rotate, "Axis").default_value = (0.3, -0.5, 1.0)
        socket(rotate, "Angle").default_value = 0.7
        socket(rotate, "Rotation").default_value = (0.4, -0.3, 0.9)
        absolute = node(tree, 'ShaderNodeVectorMath', operation='ABSOLUTE')
        link(tree, rotate.outputs[0], absolute.inputs[0])
        link(tree, absolute.outputs[0], emission.inputs["Color"])

    assert_agrees(*render_both(program_scene(build), tmp_path))


BRICK_CASES = {  # output, offset, squash, mortar size, brick width, row height
    "colour": ("Color", 0.5, 1.0, 0.02, 0.45, 0.3),
    "colour, offset 0.3, squashed rows": ("Color", 0.3, 0.6, 0.02, 0.45, 0.3),
    "mortar (Fac), wide and smooth": ("Fac", 0.5, 1.0, 0.15, 1.0, 0.6),
}


@pytest.mark.parametrize("case", BRICK_CASES)
def test_brick_texture_matches_cycles(case, tmp_path):
    """Cycles' bricks: the rows' offset and squash, each brick's tint from its integer hash and the Bias, the
    mortar's smooth edge, the two colours and the mortar's."""
    output, offset, squash, mortar, width, height = BRICK_CASES[case]

    def build(tree, emission):
        brick = node(tree, 'ShaderNodeTexBrick', offset=offset, squash=squash, offset_frequency=2, squash_frequency=3)
        for name, value in (("Scale", 1.0), ("Mortar Size", mortar), ("Mortar Smooth", 1.0), ("Bias", -0.1),
                            ("Brick Width", width), ("Row Height", height)):
            brick.inputs[name].default_value = value
        brick.inputs["Color1"].default_value = (0.8, 0.3, 0.1, 1.0)
        brick.inputs["Color2"].default_value = (0.3, 0.5, 0.8, 1.0)
        brick.inputs["Mortar"].default_value = (0.05, 0.05, 0.05, 1.0)
        link(tree, brick.outputs[output], emission.inputs["Color"])

    assert_agrees(*render_both(program_scene(build), tmp_path))


@pytest.mark.parametrize("outputs", [("Random", "Object Index", "Alpha"), ("Location", "Color")])
def test_object_info_matches_cycles(outputs, tmp_path):
    """Four planes of one material, each its own pass index, colour, place (and so random id): Object Info's
    outputs, the index and the location scaled into range."""
    def build(tree, emission):
        info = node(tree, 'ShaderNodeObjectInfo')
        if outputs[0] == "Location":
            half = node(tree, 'ShaderNodeVectorMath', operation='MULTIPLY_ADD')
            half.inputs[1].default_value, half.inputs[2].default_value = (0.4, 0.4, 0.4), (0.5, 0.5, 0.5)
            link(tree, info.outputs["Location"], half.inputs[0])
            mix = node(tree, 'ShaderNodeMix', data_type='RGBA', blend_type='MIX')
            mix.inputs[0].default_value = 0.5
            link(tree, half.outputs[0], mix.inputs[6])
            link(tree, info.outputs["Color"], mix.inputs[7])
            link(tree, mix.outputs[2], emission.inputs["Color"])
            return
        scaled = node(tree, 'ShaderNodeMath', operation='MULTIPLY')
        scaled.inputs[1].default_value = 0.1
        link(tree, info.outputs["Object Index"], scaled.inputs[0])
        three_channels(tree, emission, [info.outputs["Random"], scaled.outputs[0], info.outputs["Alpha"]])

    scene = program_scene(build)
    first = next(o for o in scene.objects if o.type == 'MESH')
    first.scale = (0.45, 0.45, 1.0)
    for k, (x, y) in enumerate(((-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5))):
        plane = first if k == 0 else first.copy()
        if k:
            scene.collection.objects.link(plane)
        plane.name = f"plane {k}"
        plane.location = (x, y, 0.0)
        plane.pass_index = 2 + 3 * k
        plane.color = (0.2 + 0.2 * k, 0.9 - 0.2 * k, 0.4, 0.3 + 0.15 * k)
    assert_agrees(*render_both(scene, tmp_path))


@pytest.mark.parametrize("kind,domain,output,named", [('FLOAT_COLOR', 'CORNER', "Color", False),
                                                      ('BYTE_COLOR', 'POINT', "Color", True),
                                                      ('FLOAT_COLOR', 'POINT', "Alpha", False)])
def test_color_attribute_matches_cycles(kind, domain, output, named, tmp_path):
    """A subdivided plane's color attribute (float or byte, on its corners or its points), read by the Color
    Attribute node by its name or as the render one: interpolated over each triangle as Cycles does."""
    def build(tree, emission):
        attribute = node(tree, 'ShaderNodeVertexColor')
        attribute.layer_name = "paint" if named else ""
        link(tree, attribute.outputs[output], emission.inputs["Color"])

    scene = program_scene(build)
    plane = next(o for o in scene.objects if o.type == 'MESH')
    plane.data.color_attributes.new("decoy", 'FLOAT_COLOR', 'POINT')  # not the one asked for
    bpy.context.view_layer.objects.active = plane
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.subdivide(number_cuts=3)
    bpy.ops.object.mode_set(mode='OBJECT')
    mesh = plane.data
    paint = mesh.color_attributes.new("paint", kind, domain)
    mesh.color_attributes.render_color_index = list(mesh.color_attributes).index(paint)
    if domain == 'CORNER':
        places = [mesh.vertices[loop.vertex_index].co for loop in mesh.loops]
    else:
        places = [v.co for v in mesh.vertices]
    for value, co in zip(paint.data, places):
        value.color = (0.5 + 0.4 * co.x, 0.5 + 0.3 * co.y, 0.2 + 0.1 * co.x * co.y, 0.6 + 0.3 * co.y)
    assert_agrees(*render_both(scene, tmp_path))


@pytest.mark.parametrize("kind,domain,output", [('FLOAT', 'FACE', "Color"), ('FLOAT_VECTOR', 'POINT', "Vector"),
                                                ('FLOAT_VECTOR', 'CORNER', "Fac"), ('INT', 'POINT', "Fac"),
                                                ('FLOAT', 'EDGE', "Color"), ('BYTE_COLOR', 'CORNER', "Color"),
                                                ('FLOAT_COLOR', 'POINT', "Alpha"), ('UV', 'CORNER', "Vector"),
                                                ('UV', 'CORNER', "Fac")])
def test_attribute_node_matches_cycles(kind, domain, output, tmp_path):
    """The Attribute node (Geometry type) reading a subdivided plane's attribute by name: a float on its faces
    or edges, a vector on points or corners, an integer, a byte colour, a colour's alpha, a UV map; Color,
    Vector, Fac (the mean of the components, a UV map's first) and Alpha as Cycles converts them."""
    def build(tree, emission):
        attribute = node(tree, 'ShaderNodeAttribute', attribute_type='GEOMETRY')
        attribute.attribute_name = "shade"
        out = attribute.outputs[output]
        if kind == 'INT':  # integers 0 to 3 over the plane: a tenth of them
            scaled = node(tree, 'ShaderNodeMath', operation='MULTIPLY')
            scaled.inputs[1].default_value = 0.2
            link(tree, out, scaled.inputs[0])
            out = scaled.outputs[0]
        link(tree, out, emission.inputs["Color"])

    scene = program_scene(build)
    plane = next(o for o in scene.objects if o.type == 'MESH')
    bpy.context.view_layer.objects.active = plane
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.subdivide(number_cuts=3)
    bpy.ops.object.mode_set(mode='OBJECT')
    mesh = plane.data
    if kind == 'UV':
        mesh.uv_layers.new(name="shade", do_init=True)  # not the render map: read by its name
        for loop in mesh.uv_layers["shade"].data:
            loop.uv = (0.2 + 0.6 * loop.uv[0] ** 2, 0.1 + 0.5 * loop.uv[1])
        assert_agrees(*render_both(scene, tmp_path))
        return
    values = mesh.attributes.new("shade", kind, domain)
    places = {'POINT': [v.co for v in mesh.vertices],
              'CORNER': [mesh.vertices[loop.vertex_index].co for loop in mesh.loops],
              'FACE': [f.center for f in mesh.polygons],
              'EDGE': [(mesh.vertices[e.vertices[0]].co + mesh.vertices[e.vertices[1]].co) / 2 for e in mesh.edges]}[domain]
    for value, co in zip(values.data, places):
        if kind == 'FLOAT':
            value.value = 0.5 + 0.4 * co.x * co.y
        elif kind == 'INT':
            value.value = int(2.0 + 1.9 * co.x)
        elif kind == 'FLOAT_VECTOR':
            value.vector = (0.5 + 0.4 * co.x, 0.5 + 0.3 * co.y, 0.2 + 0.1 * co.x * co.y)
        else:
            value.color = (0.3 + 0.3 * co.x, 0.5, 0.7 - 0.2 * co.y, 0.6 + 0.3 * co.y)
    assert_agrees(*render_both(scene, tmp_path))


def test_object_info_material_index_matches_cycles(tmp_path):
    """Object Info's Material Index is the material's Pass Index, in both engines."""
    def build(tree, emission):
        info = node(tree, 'ShaderNodeObjectInfo')
        scaled = node(tree, 'ShaderNodeMath', operation='MULTIPLY')
        scaled.inputs[1].default_value = 0.1
        link(tree, info.outputs["Material Index"], scaled.inputs[0])
        x, _, _ = separate_generated(tree)
        three_channels(tree, emission, [scaled.outputs[0], x, scaled.outputs[0]])

    scene = program_scene(build)
    next(o for o in scene.objects if o.type == 'MESH').active_material.pass_index = 7
    ours, cycles, exported = render_both(scene, tmp_path)
    assert abs(cycles[..., 0].mean() - 0.7) < 0.01  # the index reaches Cycles' image: the comparison can fail
    assert_agrees(ours, cycles, exported)


def shaped_curve(curve, points):
    """`curve` of a CurveMapping given `points` ((x, y), ...: the first two move, the rest are added)."""
    for k, (x, y) in enumerate(points):
        if k < len(curve.points):
            curve.points[k].location = (x, y)
        else:
            curve.points.new(x, y)


@pytest.mark.parametrize("kind", ['RGB', 'VECTOR', 'FLOAT'])
@pytest.mark.parametrize("extend", ['EXTRAPOLATED', 'HORIZONTAL'])
def test_curves_match_cycles(kind, extend, tmp_path):
    """RGB Curves (the combined curve, then each channel's), Vector Curves and Float Curve, on values from -0.2 to
    1.4 (past the curves' x range, where Extend decides), with a factor below 1."""
    def build(tree, emission):
        mapping = node(tree, 'ShaderNodeMapping', vector_type='POINT')
        mapping.inputs["Scale"].default_value = (1.6, 1.6, 1.6)
        mapping.inputs["Location"].default_value = (-0.2, -0.2, -0.2)
        link(tree, generated(tree), mapping.inputs["Vector"])
        idname = {'RGB': 'ShaderNodeRGBCurve', 'VECTOR': 'ShaderNodeVectorCurve', 'FLOAT': 'ShaderNodeFloatCurve'}
        curves = node(tree, idname[kind])
        curves.mapping.extend = extend
        shapes = [[(0.0, 0.1), (1.0, 0.8), (0.4, 0.7)], [(0.0, 0.3), (1.0, 0.2), (0.6, 0.9)],
                  [(0.1, 0.0), (0.9, 1.0), (0.5, 0.2)], [(0.0, 0.0), (1.0, 0.9), (0.3, 0.5)]]
        for curve, points in zip(curves.mapping.curves, shapes):
            shaped_curve(curve, points)
        curves.mapping.update()
        socket(curves, "Fac" if kind != 'FLOAT' else "Factor").default_value = 0.85
        if kind == 'FLOAT':
            x, y, _ = (node(tree, 'ShaderNodeSeparateXYZ').outputs, None, None)
            link(tree, mapping.outputs[0], x[0].node.inputs[0])
            link(tree, x["X"], socket(curves, "Value"))
            three_channels(tree, emission, [curves.outputs[0], x["Y"], x["Z"]])
        else:
            link(tree, mapping.outputs[0], curves.inputs[1])
            link(tree, curves.outputs[0], emission.inputs["Color"])

    assert_agrees(*render_both(program_scene(build), tmp_path))


# -- programs in lit scenes: the lobes read them per point in every transport -------------------------

@pytest.mark.parametrize("material", LIT_MATERIALS)
def test_a_program_lights_as_in_cycles(empty_file, tmp_path, material):
    """The floor and the sphere of a sunlit scene take a material whose colour, roughness or Mix factor
    is a program: camera paths, light samples and photons read it alike, and the image agrees with
    Cycles' by blocks within 3% plus the noise."""
    from adaptive_ppm_addon import engine

    scene = with_program_materials(cube_and_sphere_scene(), material)
    settings = dict(passes=32, photons_per_pass=100000, threads=0, max_bounces=8, direct_light='SAMPLED')
    ours, exported = with_export(lambda: render_ppm_seeds(scene, tmp_path, 4, settings))
    assert "nodes" in exported.scene_arrays
    assert engine.last_render_stats["export_warnings"] == []
    cycles = render_cycles_seeds(scene, tmp_path, samples=256, bounces=8)
    assert_blocks_agree(ours, cycles, what=material)


# -- Normal Map: the shading normal of every lobe ----------------------------------------------------

def normal_map_scene(build, shape, flipped=False):
    """A floor 4 m wide, or a smooth sphere on it, lit by a low sun so that the normal map's ridges show;
    `flipped`: the floor turned over, so that the camera and the sun see its back."""
    from measure.program_scenes import sun_and_camera
    scene = bpy.context.scene
    scene.render.engine = ENGINE_ID
    scene.render.resolution_x = scene.render.resolution_y = 96
    scene.render.resolution_percentage = 100
    world = bpy.data.worlds.new("dim")
    world.color = (0.05, 0.05, 0.05)
    scene.world = world
    bpy.ops.mesh.primitive_plane_add(size=4.0)
    floor = bpy.context.object
    if flipped:
        floor.rotation_euler = (math.pi, 0.0, 0.0)
    targets = [floor]
    if shape == 'SPHERE':
        bpy.ops.mesh.primitive_uv_sphere_add(radius=0.8, location=(0.0, 0.3, 0.9), segments=48, ring_count=24)
        bpy.ops.object.shade_smooth()
        targets = [bpy.context.object]
        from measure.user_scenes import diffuse_material
        diffuse_material(floor)
    for obj in targets:
        material, tree, output = output_only_material(f"normal mapped {obj.name}")
        build(tree, output.inputs["Surface"])
        obj.data.materials.append(material)
    sun_and_camera(scene, (0.0, -60.0, 20.0), (0.0, -2.2, 3.4), 35.0)
    return scene


def assert_shading_normal_agrees(scene, tmp_path, case):
    """A scene whose material's Normal is a program renders without a warning, by issue 22's block rule against
    Cycles; returns our export."""
    from adaptive_ppm_addon import engine
    settings = dict(passes=32, photons_per_pass=100000, threads=0, max_bounces=8, direct_light='SAMPLED')
    ours, exported = with_export(lambda: render_ppm_seeds(scene, tmp_path, 4, settings))
    assert engine.last_render_stats["export_warnings"] == []
    assert (exported.scene_arrays["materials"]["normal_texture"] >= 0).any()
    cycles = render_cycles_seeds(scene, tmp_path, samples=256, bounces=8)
    assert_blocks_agree(ours, cycles, what=case)
    return exported


def assert_strength_zero_is_the_plain_material(make_build, tmp_path):
    """The material make_build() builds in a fresh file (its Normal a program of Strength 0) renders the image
    of a plain Diffuse, to float rounding: the mesh's own normal exactly."""
    def plain(tree, surface):
        link(tree, node(tree, 'ShaderNodeBsdfDiffuse').outputs[0], surface)

    renders = []
    for make in (make_build, lambda: plain):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        scene = normal_map_scene(make(), 'PLANE')
        scene.adaptive_ppm.passes, scene.adaptive_ppm.seed, scene.adaptive_ppm.threads = 4, 0, 1
        renders.append(rgba(render_exr(scene, tmp_path / "zero.exr"))[..., :3])
    np.testing.assert_allclose(renders[0], renders[1], rtol=1e-5, atol=1e-6)


NORMAL_MAP_CASES = {
    "diffuse plane": dict(shape='PLANE'),
    "diffuse plane, strength 0.5": dict(shape='PLANE', strength=0.5),
    "glossy plane": dict(shape='PLANE', shader='ShaderNodeBsdfGlossy'),
    "diffuse plane seen from its back": dict(shape='PLANE', flipped=True),
    "diffuse plane scaled 4x (its map no stronger)": dict(shape='PLANE', scale=(4.0, 4.0, 4.0)),
    "diffuse plane scaled 4x in x and y (its map flatter)": dict(shape='PLANE', scale=(4.0, 4.0, 1.0)),
    "tangent space on a mirrored plane": dict(shape='PLANE', scale=(-1.0, 1.0, 1.0)),
    "object space on a mirrored plane": dict(shape='PLANE', space='OBJECT', scale=(-1.0, 1.0, 1.0)),
    "diffuse sphere": dict(shape='SPHERE'),
    "object space on a sphere": dict(shape='SPHERE', space='OBJECT'),
}


@pytest.mark.parametrize("case", NORMAL_MAP_CASES)
def test_a_normal_map_shades_as_in_cycles(empty_file, tmp_path, case):
    options = dict(NORMAL_MAP_CASES[case])
    shape, flipped, scale = options.pop("shape"), options.pop("flipped", False), options.pop("scale", None)
    scene = normal_map_scene(normal_mapped(wave_normal_image(tmp_path), **options), shape, flipped)
    if scale is not None:  # the floor, 4 m wide, keeps its size in the world
        floor = next(o for o in scene.objects if o.type == 'MESH')
        floor.scale = scale
        floor.data.transform(np.diag([1.0 / abs(c) for c in scale] + [1.0]))
    exported = assert_shading_normal_agrees(scene, tmp_path, case)
    if options.get("space", 'TANGENT') == 'TANGENT':
        assert "corner_tangents" in exported.scene_arrays


def test_a_normal_map_of_strength_zero_is_no_normal_map(empty_file, tmp_path):
    """Strength 0 gives the mesh's own normal exactly: the image equals the one without the map."""
    assert_strength_zero_is_the_plain_material(lambda: normal_mapped(wave_normal_image(tmp_path), strength=0.0),
                                               tmp_path)


@pytest.mark.parametrize("space", ['TANGENT', 'OBJECT', 'WORLD', 'BLENDER_OBJECT', 'BLENDER_WORLD'])
def test_the_normal_map_node_gives_cycles_normal_on_a_sphere(space, tmp_path):
    """The Normal Map node's output itself (its absolute value as the emission), on a turned sphere."""
    image = wave_normal_image(tmp_path)

    def build(tree, emission):
        texture = node(tree, 'ShaderNodeTexImage', interpolation='Linear')
        texture.image = image
        normal_map = node(tree, 'ShaderNodeNormalMap', space=space)
        link(tree, texture.outputs["Color"], normal_map.inputs["Color"])
        absolute = node(tree, 'ShaderNodeVectorMath', operation='ABSOLUTE')
        link(tree, normal_map.outputs[0], absolute.inputs[0])
        link(tree, absolute.outputs[0], emission.inputs["Color"])

    scene = program_scene(build, shape='SPHERE')
    sphere = next(o for o in scene.objects if o.type == 'MESH')
    sphere.rotation_euler = (0.4, 0.2, 0.7)
    assert_agrees(*render_both(scene, tmp_path))


# -- Bump: the Height's surface gradient tilts the normal ------------------------------------------------

def height_of(tree, kind, waves=4):
    """A Height for a Bump: a Noise Texture's factor, a Wave Texture's (bands in x), or an image's (`waves`
    ridges along v, read at the UV map: the Bump's steps move the UV too)."""
    if kind == 'noise':
        noise = node(tree, 'ShaderNodeTexNoise')
        noise.inputs["Scale"].default_value = 3.0
        noise.inputs["Detail"].default_value = 2.0
        return noise.outputs["Fac"]
    if kind == 'wave':
        wave = node(tree, 'ShaderNodeTexWave')
        wave.inputs["Scale"].default_value = 0.8
        return wave.outputs["Fac"]
    size = 64
    u = (np.arange(size) + 0.5) / size
    rows = np.broadcast_to((0.5 + 0.5 * np.sin(2 * np.pi * waves * u))[None, :, None], (size, size, 3))
    image = bpy.data.images.new("ridges", size, size, alpha=False, float_buffer=True)
    image.pixels.foreach_set(np.concatenate([rows, np.ones((size, size, 1))], axis=2).astype(np.float32).ravel())
    texture = node(tree, 'ShaderNodeTexImage', interpolation='Cubic')  # Linear's slope would jump at each texel
    texture.image = image
    return texture.outputs["Color"]


def bumped(height, strength=1.0, distance=0.1, invert=False, shader='ShaderNodeBsdfDiffuse', chained=None):
    """A material builder: `shader` whose Normal is a Bump of height_of(`height`); `chained`: the Bump's own
    Normal from a Bump of that height (distance 0.05)."""
    def build(tree, surface):
        bsdf = node(tree, shader)
        if shader == 'ShaderNodeBsdfGlossy':
            bsdf.inputs["Roughness"].default_value = 0.3
        bump = node(tree, 'ShaderNodeBump', invert=invert)
        bump.inputs["Strength"].default_value = strength
        bump.inputs["Distance"].default_value = distance
        link(tree, height_of(tree, height), bump.inputs["Height"])
        if chained is not None:
            first = node(tree, 'ShaderNodeBump')
            first.inputs["Distance"].default_value = 0.05
            link(tree, height_of(tree, chained), first.inputs["Height"])
            link(tree, first.outputs["Normal"], bump.inputs["Normal"])
        link(tree, bump.outputs["Normal"], bsdf.inputs["Normal"])
        link(tree, bsdf.outputs[0], surface)
    return build


@pytest.mark.parametrize("height,invert,back", [('wave', False, False), ('noise', True, False),
                                               ('image', False, False), ('wave', False, True)])
def test_the_bump_node_gives_cycles_normal(height, invert, back, tmp_path):
    """The Bump node's output itself (0.5 + 0.5 times it as the emission) on the plane, or on the plane turned
    over and seen from its back (where Cycles tilts the flipped normal the other way): Cycles' finite
    differences over a tenth of a pixel and ours over 1e-4 m both give the Height's gradient where it is
    smooth."""
    def build(tree, emission):
        bump = node(tree, 'ShaderNodeBump', invert=invert)
        bump.inputs["Distance"].default_value = 0.1
        bump.inputs["Strength"].default_value = 0.8
        link(tree, height_of(tree, height, waves=1), bump.inputs["Height"])  # slopes smooth across pixels
        half = node(tree, 'ShaderNodeVectorMath', operation='MULTIPLY_ADD')
        half.inputs[1].default_value = half.inputs[2].default_value = (0.5, 0.5, 0.5)
        link(tree, bump.outputs[0], half.inputs[0])
        link(tree, half.outputs[0], emission.inputs["Color"])

    scene = program_scene(build)
    if back:
        next(o for o in scene.objects if o.type == 'MESH').rotation_euler = (math.pi, 0.0, 0.0)
    assert_agrees(*render_both(scene, tmp_path))


BUMP_CASES = {
    "noise on a diffuse plane": dict(height='noise'),
    "wave on a glossy plane, inverted": dict(height='wave', invert=True, shader='ShaderNodeBsdfGlossy'),
    "an image's ridges at the UV map": dict(height='image'),
    "noise on a diffuse sphere": dict(height='noise', shape='SPHERE'),
    "noise of strength 0.5 seen from the back": dict(height='noise', strength=0.5, flipped=True),
    "a wave bump chained after a noise bump": dict(height='wave', chained='noise'),
}


def assert_case_shades_as_in_cycles(make_build, options, tmp_path, case):
    """The scene of a case (the builder's options, and 'shape' and 'flipped' for normal_map_scene) agrees
    with Cycles (assert_shading_normal_agrees)."""
    options = dict(options)
    shape, flipped = options.pop("shape", 'PLANE'), options.pop("flipped", False)
    assert_shading_normal_agrees(normal_map_scene(make_build(**options), shape, flipped), tmp_path, case)


@pytest.mark.parametrize("case", BUMP_CASES)
def test_a_bump_shades_as_in_cycles(empty_file, tmp_path, case):
    assert_case_shades_as_in_cycles(bumped, BUMP_CASES[case], tmp_path, case)


def test_a_bump_of_strength_zero_is_no_bump(empty_file, tmp_path):
    """Strength 0 gives the mesh's own normal exactly: the image equals the one without the Bump."""
    assert_strength_zero_is_the_plain_material(lambda: bumped('noise', strength=0.0), tmp_path)


# -- Vector Transform between the world and the object ------------------------------------------------------

VECTOR_TRANSFORM_CASES = [  # (type, from, to, the Geometry or Texture Coordinate output transformed)
    ('POINT', 'WORLD', 'OBJECT', "Position"), ('VECTOR', 'WORLD', 'OBJECT', "Incoming"),
    ('NORMAL', 'WORLD', 'OBJECT', "Normal"), ('POINT', 'OBJECT', 'WORLD', "Object"),
    ('VECTOR', 'OBJECT', 'WORLD', "Object"), ('NORMAL', 'OBJECT', 'WORLD', "Object"),
    ('VECTOR', 'WORLD', 'WORLD', "Incoming"),
]


@pytest.mark.parametrize("kind,source,target,what", VECTOR_TRANSFORM_CASES)
def test_the_vector_transform_node_gives_cycles_vector(kind, source, target, what, tmp_path):
    """The node's output (a quarter of it plus one half, as the emission) on a sphere turned, moved and scaled
    1.4 x 0.7 x 0.6, so that every part of the object's transform shows: its translation (points), its linear
    part (vectors, exactly A or its inverse), the inverse transpose at unit length (normals)."""
    def build(tree, emission):
        if what == "Object":
            coordinate = node(tree, 'ShaderNodeTexCoord').outputs["Object"]
        else:
            coordinate = node(tree, 'ShaderNodeNewGeometry').outputs[what]
        transform = node(tree, 'ShaderNodeVectorTransform', vector_type=kind, convert_from=source,
                         convert_to=target)
        link(tree, coordinate, transform.inputs["Vector"])
        quarter = node(tree, 'ShaderNodeVectorMath', operation='MULTIPLY_ADD')
        quarter.inputs[1].default_value = (0.25, 0.25, 0.25)
        quarter.inputs[2].default_value = (0.5, 0.5, 0.5)
        link(tree, transform.outputs[0], quarter.inputs[0])
        link(tree, quarter.outputs[0], emission.inputs["Color"])

    scene = program_scene(build, shape='SPHERE')
    sphere = next(o for o in scene.objects if o.type == 'MESH')
    sphere.rotation_euler = (0.4, 0.2, 0.7)
    sphere.scale = (1.4, 0.7, 0.6)
    sphere.location = (0.1, -0.2, 0.3)
    assert_agrees(*render_both(scene, tmp_path))


def test_a_vector_transform_to_camera_space_is_named(empty_file):
    from adaptive_ppm_addon.export.material import export_material
    material, tree, output = output_only_material("camera space")
    diffuse = node(tree, 'ShaderNodeBsdfDiffuse')
    link(tree, diffuse.outputs[0], output.inputs["Surface"])
    transform = node(tree, 'ShaderNodeVectorTransform', convert_from='WORLD', convert_to='CAMERA')
    link(tree, node(tree, 'ShaderNodeNewGeometry').outputs["Position"], transform.inputs["Vector"])
    link(tree, transform.outputs[0], diffuse.inputs["Color"])
    exported = export_material(material)
    assert any("Vector Transform to or from camera space" in note for note in exported.notes), exported.notes


# -- Light Path's Is Camera Ray: the camera's own ray sees one thing, every other ray another ---------------

def assert_lit_scene_agrees(scene, tmp_path, case):
    """The scene renders without a warning and agrees with Cycles by 8 x 8 blocks (issue 22's rule)."""
    from adaptive_ppm_addon import engine
    settings = dict(passes=32, photons_per_pass=100000, threads=0, max_bounces=8, direct_light='SAMPLED')
    ours, _ = with_export(lambda: render_ppm_seeds(scene, tmp_path, 4, settings))
    assert engine.last_render_stats["export_warnings"] == []
    cycles = render_cycles_seeds(scene, tmp_path, samples=256, bounces=8)
    assert_blocks_agree(ours, cycles, what=case)


def camera_ray_mix(tree, surface, seen, elsewhere, emission=None):
    """A Diffuse whose colour is `seen` on the camera's own ray and `elsewhere` on every other; or (emission:
    a strength) an Emission of that strength whose colour is `seen` and `elsewhere` so."""
    path = node(tree, 'ShaderNodeLightPath')
    mix = node(tree, 'ShaderNodeMix', data_type='RGBA')
    link(tree, path.outputs["Is Camera Ray"], mix.inputs["Factor"])
    mix.inputs[6].default_value, mix.inputs[7].default_value = elsewhere, seen
    shader = node(tree, 'ShaderNodeBsdfDiffuse' if emission is None else 'ShaderNodeEmission')
    if emission is not None:
        shader.inputs["Strength"].default_value = emission
    link(tree, mix.outputs[2], shader.inputs["Color"])
    link(tree, shader.outputs[0], surface)


def test_a_floor_seen_red_that_bounces_green_light_as_in_cycles(empty_file, tmp_path):
    """The camera sees the floor red; the sphere over it, lit from below by the floor's bounce, turns green."""
    from measure.user_scenes import diffuse_material
    scene = normal_map_scene(lambda tree, surface: None, 'SPHERE')
    floor, sphere = (next(o for o in scene.objects if o.name.startswith(n)) for n in ("Plane", "Sphere"))
    material, tree, output = output_only_material("red to the camera")
    camera_ray_mix(tree, output.inputs["Surface"], seen=(0.8, 0.1, 0.1, 1.0), elsewhere=(0.1, 0.8, 0.1, 1.0))
    floor.data.materials.clear()
    floor.data.materials.append(material)
    diffuse_material(sphere, (0.9, 0.9, 0.9, 1.0))
    assert_lit_scene_agrees(scene, tmp_path, "a floor red to the camera, green to the rest")


def test_an_emitter_hidden_from_the_camera_by_its_shader_lights_as_in_cycles(empty_file, tmp_path):
    """A panel over the floor emits on every ray but the camera's: the camera sees it black, the floor and the
    sphere are lit by it alone (no sun)."""
    scene = normal_map_scene(lambda tree, surface: None, 'SPHERE')
    for light in [o for o in scene.objects if o.type == 'LIGHT']:
        bpy.data.objects.remove(light)
    bpy.ops.mesh.primitive_plane_add(size=1.5, location=(0.8, 0.8, 1.8), rotation=(0.4, -0.3, 0.0))
    panel = bpy.context.object
    material, tree, output = output_only_material("hidden panel")
    camera_ray_mix(tree, output.inputs["Surface"], seen=(0.0, 0.0, 0.0, 1.0), elsewhere=(1.0, 1.0, 1.0, 1.0),
                   emission=6.0)
    panel.data.materials.append(material)
    assert_lit_scene_agrees(scene, tmp_path, "an emitter black to the camera")


# -- Texture Coordinate's Object output of another object ---------------------------------------------------

@pytest.mark.parametrize("scale", [(0.6, 1.3, 0.9), (-0.7, 0.8, 1.1)])
def test_object_coordinates_of_another_object_as_in_cycles(scale, tmp_path):
    """The Object output with the node's Object set to an empty (moved, turned, scaled, once mirrored): the
    point in the empty's frame, its fraction as the emission; Generated stays the shaded object's own."""
    def build(tree, emission):
        coordinates = node(tree, 'ShaderNodeTexCoord')
        coordinates.object = empty
        fraction = node(tree, 'ShaderNodeVectorMath', operation='FRACTION')
        link(tree, coordinates.outputs["Object"], fraction.inputs[0])
        mix = node(tree, 'ShaderNodeMix', data_type='RGBA')
        mix.inputs["Factor"].default_value = 0.5
        link(tree, fraction.outputs[0], mix.inputs[6])
        link(tree, coordinates.outputs["Generated"], mix.inputs[7])
        link(tree, mix.outputs[2], emission.inputs["Color"])

    empty = bpy.data.objects.new("frame", None)
    empty.location = (0.3, -0.2, 0.5)
    empty.rotation_euler = (0.2, -0.4, 0.9)
    empty.scale = scale
    scene = program_scene(build)
    scene.collection.objects.link(empty)
    assert_agrees(*render_both(scene, tmp_path))


def test_object_coordinates_of_a_sheared_object_are_named(empty_file):
    from adaptive_ppm_addon.export.material import export_material
    parent = bpy.data.objects.new("parent", None)
    parent.scale = (2.0, 0.5, 1.0)
    child = bpy.data.objects.new("child", None)
    child.parent = parent
    child.rotation_euler = (0.0, 0.0, 0.7)  # rotated inside a non-uniform scale: sheared
    for obj in (parent, child):
        bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.update()
    material, tree, output = output_only_material("sheared frame")
    diffuse = node(tree, 'ShaderNodeBsdfDiffuse')
    link(tree, diffuse.outputs[0], output.inputs["Surface"])
    coordinates = node(tree, 'ShaderNodeTexCoord')
    coordinates.object = child
    link(tree, coordinates.outputs["Object"], diffuse.inputs["Color"])
    exported = export_material(material)
    assert any("'child' (its transform is sheared)" in note for note in exported.notes), exported.notes


# -- Wireframe: the triangles' edges, in world units ----------------------------------------------------

@pytest.mark.parametrize("size", [0.3, 0.4])
def test_the_wireframe_node_gives_cycles_edges(size, tmp_path):
    """Its Fac as the emission on a plane cut into 3 x 3 quads (18 triangles, their diagonals Blender's),
    turned and scaled 1.2 x 0.8 so that the width is measured in the world: the lines' insides and the faces'
    agree with Cycles (their anti-aliased borders are not smooth pixels, which assert_agrees leaves out), and so
    does the lines' area."""
    import bmesh

    def build(tree, emission):
        wireframe = node(tree, 'ShaderNodeWireframe', use_pixel_size=False)
        wireframe.inputs["Size"].default_value = size
        link(tree, wireframe.outputs["Fac"], emission.inputs["Color"])

    scene = program_scene(build)
    plane = next(o for o in scene.objects if o.type == 'MESH')
    mesh = bmesh.new()
    mesh.from_mesh(plane.data)
    bmesh.ops.subdivide_edges(mesh, edges=mesh.edges[:], cuts=2, use_grid_fill=True)
    mesh.to_mesh(plane.data)
    mesh.free()
    plane.rotation_euler = (0.0, 0.0, 0.3)
    plane.scale = (1.2, 0.8, 1.0)
    ours, cycles, exported = render_both(scene, tmp_path)
    assert_agrees(ours, cycles, exported)
    # The lines' area, their borders included: the image's mean, within 5 times the two Cycles seeds' spread
    # (pixel sampling) and 1% (the line's width is measured to far better than that).
    spread = abs(cycles[0].mean() - cycles[1].mean())
    assert abs(ours.mean() - cycles.mean()) <= 5 * spread + 0.01 * cycles.mean(), (ours.mean(), cycles.mean())


def test_a_wireframe_in_pixel_size_is_named(empty_file):
    from adaptive_ppm_addon.export.material import export_material
    material, tree, output = output_only_material("pixel wires")
    emission = node(tree, 'ShaderNodeEmission')
    link(tree, emission.outputs[0], output.inputs["Surface"])
    link(tree, node(tree, 'ShaderNodeWireframe', use_pixel_size=True).outputs["Fac"], emission.inputs["Color"])
    exported = export_material(material)
    assert any("Wireframe in pixel size" in note for note in exported.notes), exported.notes


# -- Displacement: Cycles' default method, Bump Only, bumps the shading normal ---------------------------

@pytest.mark.parametrize("space,scale", [('OBJECT', (1.0, 1.0, 1.0)), ('OBJECT', (2.0, 0.7, 1.3)),
                                         ('WORLD', (2.0, 0.7, 1.3))])
def test_the_displacement_node_gives_cycles_vector(space, scale, tmp_path):
    """The Displacement node's output itself (0.5 + 0.5 times it as the emission) on a turned sphere: along the
    normal, in object space grown by the object's scale in the normal's direction, in world space not."""
    def build(tree, emission):
        displacement = node(tree, 'ShaderNodeDisplacement', space=space)
        displacement.inputs["Midlevel"].default_value = 0.3
        displacement.inputs["Scale"].default_value = 0.4
        link(tree, height_of(tree, 'noise'), displacement.inputs["Height"])
        half = node(tree, 'ShaderNodeVectorMath', operation='MULTIPLY_ADD')
        half.inputs[1].default_value = half.inputs[2].default_value = (0.5, 0.5, 0.5)
        link(tree, displacement.outputs[0], half.inputs[0])
        link(tree, half.outputs[0], emission.inputs["Color"])

    scene = program_scene(build, shape='SPHERE')
    sphere = next(o for o in scene.objects if o.type == 'MESH')
    sphere.rotation_euler = (0.4, 0.2, 0.7)
    sphere.scale = scale
    assert_agrees(*render_both(scene, tmp_path))


def displaced(height, space='OBJECT', shader='ShaderNodeBsdfDiffuse', node_between=True, facing=False):
    """A material builder: `shader` on the Surface and height_of(`height`) on the Displacement, through a
    Displacement node in `space` (midlevel 0.5, scale 0.3: as a Bump of distance 0.3), or (not node_between)
    times 0.3 straight onto the vector socket (each component the height: its dot with the normal). facing:
    the shader's colour is Layer Weight's Facing, which reads the displaced normal in Cycles."""
    def build(tree, surface):
        bsdf = node(tree, shader)
        if shader == 'ShaderNodeBsdfGlossy':
            bsdf.inputs["Roughness"].default_value = 0.3
        if facing:
            weight = node(tree, 'ShaderNodeLayerWeight')
            weight.inputs["Blend"].default_value = 0.3
            link(tree, weight.outputs["Facing"], bsdf.inputs["Color"])
        value = height_of(tree, height)
        if node_between:
            displacement = node(tree, 'ShaderNodeDisplacement', space=space)
            displacement.inputs["Scale"].default_value = 0.3
            link(tree, value, displacement.inputs["Height"])
            value = displacement.outputs[0]
        else:
            scaled = node(tree, 'ShaderNodeMath', operation='MULTIPLY')
            scaled.inputs[1].default_value = 0.3
            link(tree, value, scaled.inputs[0])
            value = scaled.outputs[0]
        link(tree, value, surface.node.inputs["Displacement"])
        link(tree, bsdf.outputs[0], surface)
    return build


DISPLACEMENT_CASES = {
    "noise in object space on a diffuse plane": dict(height='noise'),
    "wave in world space on a glossy plane": dict(height='wave', space='WORLD', shader='ShaderNodeBsdfGlossy'),
    "noise straight on the socket": dict(height='noise', node_between=False),
    "noise on a diffuse sphere": dict(height='noise', shape='SPHERE'),
    "noise seen from the back": dict(height='noise', flipped=True),
    "noise under a colour by Layer Weight's Facing": dict(height='noise', facing=True),
}


@pytest.mark.parametrize("case", DISPLACEMENT_CASES)
def test_a_displacement_shades_as_in_cycles(empty_file, tmp_path, case):
    assert_case_shades_as_in_cycles(displaced, DISPLACEMENT_CASES[case], tmp_path, case)


def displacement_material(method, bsdf_normal=False):
    """A Diffuse material with a noise Displacement by `method`; bsdf_normal: a Bump on the BSDF's Normal too."""
    material, tree, output = output_only_material(f"displaced {method}")
    diffuse = node(tree, 'ShaderNodeBsdfDiffuse')
    link(tree, diffuse.outputs[0], output.inputs["Surface"])
    displacement = node(tree, 'ShaderNodeDisplacement')
    link(tree, height_of(tree, 'noise'), displacement.inputs["Height"])
    link(tree, displacement.outputs[0], output.inputs["Displacement"])
    material.displacement_method = method
    if bsdf_normal:
        bump = node(tree, 'ShaderNodeBump')
        link(tree, height_of(tree, 'wave'), bump.inputs["Height"])
        link(tree, bump.outputs[0], diffuse.inputs["Normal"])
    return material


def program_ops(program):
    return [n.op for n in program.nodes]


def test_bump_only_displacement_is_the_shading_normal_without_a_note(empty_file):
    from adaptive_ppm_addon.export.material import export_material
    exported = export_material(displacement_material('BUMP'))
    assert exported.notes == []
    ops = program_ops(exported.normal_texture)
    assert ops[-1] == 'BUMP' and ops.count('DISPLACEMENT') == 3 and ops.count('NOISE') == 3, ops


def test_true_displacement_is_said_and_bump_mapped(empty_file):
    from adaptive_ppm_addon.export.material import export_material
    for method in ('DISPLACEMENT', 'BOTH'):
        exported = export_material(displacement_material(method))
        assert any("true displacement not done" in note for note in exported.notes), exported.notes
        assert program_ops(exported.normal_texture)[-1] == 'BUMP'


def test_a_bsdf_normal_wins_over_the_displacement_and_that_is_said(empty_file):
    from adaptive_ppm_addon.export.material import export_material
    exported = export_material(displacement_material('BUMP', bsdf_normal=True))
    assert any("displacement ignored" in note for note in exported.notes), exported.notes
    ops = program_ops(exported.normal_texture)
    assert 'WAVE' in ops and 'DISPLACEMENT' not in ops, ops


def test_a_program_that_overflows_reads_as_zero_not_nan(tmp_path):
    """Exponent of a large value gives inf in Cycles' maths too; the engine reads a non-finite value as 0,
    so that no NaN or infinity reaches the image, a colour or the photons."""
    def build(tree, emission):
        x, _, _ = separate_generated(tree, scale=200.0)
        exponent = node(tree, 'ShaderNodeMath', operation='EXPONENT')
        link(tree, x, exponent.inputs[0])
        link(tree, exponent.outputs[0], emission.inputs["Color"])

    scene = program_scene(build)
    settings = scene.adaptive_ppm
    settings.passes, settings.threads, settings.max_bounces = 2, 1, 0
    image = rgba(render_exr(scene, tmp_path / "overflow.exr"))
    assert np.isfinite(image).all()
    assert (image[..., 0] == 0.0).mean() > 0.3  # where exp overflows: 0, not inf


def test_a_node_tree_longer_than_a_program_falls_back_and_is_named(empty_file):
    from adaptive_ppm_addon.export.material import export_material
    from adaptive_ppm_addon.native_module import import_native
    material, tree, output = output_only_material("long")
    diffuse = node(tree, 'ShaderNodeBsdfDiffuse')
    link(tree, diffuse.outputs[0], output.inputs["Surface"])
    previous = node(tree, 'ShaderNodeTexCoord').outputs["Generated"]
    for _ in range(import_native().MAX_PROGRAM_NODES + 1):
        add = node(tree, 'ShaderNodeVectorMath', operation='ADD')
        link(tree, previous, add.inputs[0])
        previous = add.outputs[0]
    link(tree, previous, diffuse.inputs["Color"])
    exported = export_material(material)
    assert exported.color_texture is None
    assert any("more than" in note for note in exported.notes), exported.notes
