"""If these fail, alpha cutouts render differently from Cycles: a leaf texture through a Mix with a
Transparent BSDF, or a Principled BSDF's Alpha, shows or shadows its rectangle (the alpha averaged or
ignored), or a volume-only object renders as an opaque black box."""
import math

import bpy
import numpy as np
import pytest

from conftest import ENGINE_ID, output_only_material, render_exr, rgba, with_export
from cycles_blocks import assert_blocks_agree, render_cycles, render_ppm
from adaptive_ppm_addon import engine
from adaptive_ppm_addon.native_module import import_native
from measure.program_scenes import sun_and_camera
from measure.user_scenes import diffuse_material

SIZE = 96  # 12 x 12 blocks of 8 pixels
LEAF_TEXELS = 32
SUN = 3.0  # W/m^2


def leaf_image():
    """An RGBA image (packed): a green leaf, opaque inside an ellipse with a hole, clear outside."""
    v, u = (np.mgrid[0:LEAF_TEXELS, 0:LEAF_TEXELS] + 0.5) / LEAF_TEXELS - 0.5
    inside = (u / 0.45) ** 2 + (v / 0.3) ** 2 < 1.0
    hole = u ** 2 + v ** 2 < 0.12 ** 2
    alpha = (inside & ~hole).astype(np.float64)
    colour = np.broadcast_to([0.15, 0.55, 0.1], alpha.shape + (3,))
    image = bpy.data.images.new("leaf", LEAF_TEXELS, LEAF_TEXELS, alpha=True)
    image.pixels.foreach_set(np.concatenate([colour, alpha[..., None]], axis=2).astype(np.float32).ravel())
    image.pack()
    return image


def leaf_scene(surface):
    """A diffuse floor (its edges out of view: photons blur them), a 1.6 m leaf 0.8 m above it, a sun from
    the side: its shadow falls beside it.
    surface(tree, output, texture) links the leaf's material."""
    scene = bpy.context.scene
    scene.render.engine = ENGINE_ID
    scene.render.resolution_x = scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100
    scene.world = None
    bpy.ops.mesh.primitive_plane_add(size=16.0)
    diffuse_material(bpy.context.object)
    bpy.ops.mesh.primitive_plane_add(size=1.6, location=(-0.3, 0.0, 0.8))
    material, tree, output = output_only_material("leaf")
    texture = tree.nodes.new('ShaderNodeTexImage')
    texture.image = leaf_image()
    surface(tree, output, texture)
    bpy.context.object.data.materials.append(material)
    sun_and_camera(scene, (0.0, -40.0, 0.0), (0.3, -3.6, 3.6), 45.0, SUN)  # light towards +x and down
    return scene


def principled(tree, texture):
    node = tree.nodes.new('ShaderNodeBsdfPrincipled')
    tree.links.new(texture.outputs["Color"], node.inputs["Base Color"])
    return node


def transparent_mix(tree, output, texture):
    """Blender's leaf set-up: Mix Shader, factor the image's Alpha, Transparent BSDF first."""
    mix = tree.nodes.new('ShaderNodeMixShader')
    tree.links.new(texture.outputs["Alpha"], mix.inputs["Fac"])
    tree.links.new(tree.nodes.new('ShaderNodeBsdfTransparent').outputs[0], mix.inputs[1])
    tree.links.new(principled(tree, texture).outputs[0], mix.inputs[2])
    tree.links.new(mix.outputs[0], output.inputs["Surface"])


def principled_alpha(tree, output, texture):
    node = principled(tree, texture)
    tree.links.new(texture.outputs["Alpha"], node.inputs["Alpha"])
    tree.links.new(node.outputs[0], output.inputs["Surface"])


def constant_alpha(tree, output, texture):
    node = principled(tree, texture)
    node.inputs["Alpha"].default_value = 0.4
    tree.links.new(node.outputs[0], output.inputs["Surface"])


SURFACES = {"Mix with a Transparent BSDF": transparent_mix, "Principled Alpha from the image": principled_alpha,
            "Principled Alpha 0.4": constant_alpha}
CASES = [(surface, "SAMPLED") for surface in SURFACES] + [("Mix with a Transparent BSDF", "PHOTONS")]


@pytest.mark.parametrize("surface, direct_light", CASES)
def test_a_leaf_cutout_and_its_shadow_agree_with_cycles(empty_file, tmp_path, surface, direct_light):
    scene = leaf_scene(SURFACES[surface])
    settings = dict(passes=16, photons_per_pass=50000, threads=0, max_bounces=8, direct_light=direct_light)
    ours, exported = with_export(lambda: render_ppm(scene, tmp_path, 4, settings))
    assert engine.last_render_stats["export_warnings"] == []
    leaf = exported.material_names.index("leaf")
    materials = exported.scene_arrays["materials"]
    if surface == "Principled Alpha 0.4":
        assert materials["opacity"][leaf] == pytest.approx(0.4) and materials["opacity_texture"][leaf] == -1
    else:
        assert materials["opacity"][leaf] == 1.0 and materials["opacity_texture"][leaf] >= 0
    assert_blocks_agree(ours, render_cycles(scene, tmp_path, samples=256, bounces=8), what=surface)


def _export_leaf(tmp_path, surface):
    scene = leaf_scene(surface)
    scene.adaptive_ppm.passes = 1
    _, exported = with_export(lambda: rgba(render_exr(scene, tmp_path / "one.exr")))
    leaf = exported.material_names.index("leaf")
    lobes = exported.scene_arrays["lobes"]
    return exported, exported.scene_arrays["materials"][leaf], lobes[lobes["material"] == leaf]


def test_a_cutout_inside_a_mix_is_its_exact_sum_and_said(empty_file, tmp_path):
    # Principled with Alpha 0.4, mixed half and half with a Diffuse BSDF: Cycles' closures are 0.5 * 0.4 of
    # the Principled's, 0.5 * 0.6 of a Transparent BSDF and 0.5 of the Diffuse. The engine cuts whole
    # materials only, so a nested cutout is that sum: a Transparent lobe (glass of IOR 1) of weight 0.3.
    def nested(tree, output, texture):
        node = principled(tree, texture)
        node.inputs["Alpha"].default_value = 0.4
        mix = tree.nodes.new('ShaderNodeMixShader')
        mix.inputs["Fac"].default_value = 0.5
        tree.links.new(node.outputs[0], mix.inputs[1])
        tree.links.new(tree.nodes.new('ShaderNodeBsdfDiffuse').outputs[0], mix.inputs[2])
        tree.links.new(mix.outputs[0], output.inputs["Surface"])

    native = import_native()
    _, material, lobes = _export_leaf(tmp_path, nested)
    assert material["opacity"] == 1.0 and material["opacity_texture"] == -1
    transparent = lobes[(lobes["kind"] == native.LOBE_GLASS) & (lobes["ior"] == 1.0)]
    np.testing.assert_allclose(transparent["weight"], [[0.3, 0.3, 0.3]], rtol=1e-6)
    # the Principled's diffuse base at 0.5 * 0.4, the Diffuse BSDF at 0.5
    diffuse_weights = sorted(lobes["weight"][lobes["kind"] == native.LOBE_DIFFUSE][:, 0].tolist())
    np.testing.assert_allclose(diffuse_weights, [0.2, 0.5], rtol=1e-6)


def test_an_alpha_texture_that_cannot_cut_is_named(empty_file, tmp_path):
    # The Transparent BSDF second under an image factor (1 - the image would be the opacity): rendered as
    # the Mix's exact sum, whose Transparent lobe stops shadow rays; the warning says so.
    def reversed_mix(tree, output, texture):
        mix = tree.nodes.new('ShaderNodeMixShader')
        tree.links.new(texture.outputs["Alpha"], mix.inputs["Fac"])
        tree.links.new(principled(tree, texture).outputs[0], mix.inputs[1])
        tree.links.new(tree.nodes.new('ShaderNodeBsdfTransparent').outputs[0], mix.inputs[2])
        tree.links.new(mix.outputs[0], output.inputs["Surface"])

    exported, material, _ = _export_leaf(tmp_path, reversed_mix)
    assert material["opacity"] == 1.0 and material["opacity_texture"] == -1
    notes = exported.report.approximated('Material')["leaf"]
    assert any("shadows through it are not cut out" in n for n in notes), notes


def glowing_cutout(textured):
    """A surface(): Emission of Strength 2 (white, or the image's colour when textured) mixed at 0.25 with a
    Transparent BSDF (first)."""
    def surface(tree, output, texture):
        mix = tree.nodes.new('ShaderNodeMixShader')
        mix.inputs["Fac"].default_value = 0.25
        emission = tree.nodes.new('ShaderNodeEmission')
        emission.inputs["Strength"].default_value = 2.0
        if textured:
            tree.links.new(texture.outputs["Color"], emission.inputs["Color"])
        else:
            emission.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
        tree.links.new(tree.nodes.new('ShaderNodeBsdfTransparent').outputs[0], mix.inputs[1])
        tree.links.new(emission.outputs[0], mix.inputs[2])
        tree.links.new(mix.outputs[0], output.inputs["Surface"])
    return surface


def test_an_emitting_cutout_is_its_exact_sum(empty_file, tmp_path):
    # Light samples see an emitter whole, so its emission is not cut at random: Emission 2 mixed at 0.25 with
    # a Transparent BSDF emits 0.5, beside a Transparent lobe of 0.75.
    native = import_native()
    _, material, lobes = _export_leaf(tmp_path, glowing_cutout(textured=False))
    assert material["opacity"] == 1.0
    np.testing.assert_allclose(material["emission"], [0.5, 0.5, 0.5], rtol=1e-6)
    assert lobes["kind"].tolist() == [native.LOBE_GLASS] and lobes["ior"][0] == 1.0
    np.testing.assert_allclose(lobes["weight"][0], [0.75] * 3, rtol=1e-6)


def test_a_volume_only_object_is_left_out_and_said_once(empty_file, tmp_path):
    # A cube with a Principled Volume and no surface, over a floor under a sun straight down: Cycles renders
    # its volume; without volumes it must be nothing, not an opaque black box. With sampled direct light the
    # floor is noise-free: rho E / pi everywhere, the cube's shadow included.
    scene = bpy.context.scene
    scene.render.engine = ENGINE_ID
    scene.render.resolution_x = scene.render.resolution_y = 32
    scene.world = None
    bpy.ops.mesh.primitive_plane_add(size=8.0)
    diffuse_material(bpy.context.object)
    for location in ((0.0, 0.0, 1.0), (2.5, 0.0, 1.0)):  # two cubes of one material: one warning
        bpy.ops.mesh.primitive_cube_add(size=1.0, location=location)
        if location[0] == 0.0:
            fog, tree, output = output_only_material("fog")
            volume = tree.nodes.new('ShaderNodeVolumePrincipled')
            tree.links.new(volume.outputs[0], output.inputs["Volume"])
        bpy.context.object.data.materials.append(fog)
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", 'SUN'))
    sun.data.energy, sun.data.angle = SUN, 0.0
    scene.collection.objects.link(sun)
    camera_data = bpy.data.cameras.new("camera")
    camera_data.type, camera_data.ortho_scale = 'ORTHO', 6.0
    camera = bpy.data.objects.new("camera", camera_data)
    camera.location = (1.0, 0.0, 5.0)
    scene.collection.objects.link(camera)
    scene.camera = camera
    settings = scene.adaptive_ppm
    settings.passes, settings.direct_light, settings.max_bounces = 2, 'SAMPLED', 0
    image, exported = with_export(lambda: rgba(render_exr(scene, tmp_path / "fog.exr")))
    np.testing.assert_allclose(image[..., :3], 0.8 * SUN / math.pi, rtol=1e-4)
    notes = exported.report.approximated('Material')["fog"]
    assert notes == ["volume ignored: the object is left out (transparent)"], notes
    warnings = engine.last_render_stats["export_warnings"]
    assert sum("left out (transparent)" in w for w in warnings) == 1, warnings


def test_an_emitting_cutout_with_an_image_emits_its_share_of_the_image(empty_file, tmp_path):
    # The engine reads an emission texture instead of the emission: the sum's weight must scale it too.
    exported, material, _ = _export_leaf(tmp_path, glowing_cutout(textured=True))
    texture = exported.scene_arrays["textures"][material["emission_texture"]]
    np.testing.assert_allclose(texture["scale"], [0.5, 0.5, 0.5], rtol=1e-6)  # 0.25 of Strength 2


def test_a_cutout_under_an_image_factor_keeps_its_transparent_lobe_on_its_side(empty_file, tmp_path):
    # Mix Shader by an image: a Principled BSDF with Alpha 0.4 first (weight 1 - t), a Diffuse second (t).
    # The cutout is summed first, so its Transparent lobe (0.6) is weighed by 1 - t with its Principled.
    def mixed(tree, output, texture):
        node = principled(tree, texture)
        node.inputs["Alpha"].default_value = 0.4
        mix = tree.nodes.new('ShaderNodeMixShader')
        tree.links.new(texture.outputs["Color"], mix.inputs["Fac"])
        tree.links.new(node.outputs[0], mix.inputs[1])
        tree.links.new(tree.nodes.new('ShaderNodeBsdfDiffuse').outputs[0], mix.inputs[2])
        tree.links.new(mix.outputs[0], output.inputs["Surface"])

    native = import_native()
    _, material, lobes = _export_leaf(tmp_path, mixed)
    assert material["opacity"] == 1.0 and material["mix_texture"] >= 0
    transparent = lobes[(lobes["kind"] == native.LOBE_GLASS) & (lobes["ior"] == 1.0)]
    assert transparent["mix"].tolist() == [native.LOBE_MIX["ONE_MINUS_FACTOR"]]
    np.testing.assert_allclose(transparent["weight"], [[0.6, 0.6, 0.6]], rtol=1e-6)
    assert lobes["mix"].tolist().count(native.LOBE_MIX["FACTOR"]) == 1  # the Diffuse BSDF alone
