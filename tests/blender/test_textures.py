"""If these fail, image textures render differently from Cycles: read upside down or shifted,
in the wrong colour space, with the wrong interpolation, extension or Mapping, or a missing
image crashes the render instead of showing magenta with a warning."""
import math

import bpy
import numpy as np
import pytest

from conftest import ENGINE_ID, output_only_material, render_exr, rgba, with_export
from adaptive_ppm_addon import engine
from measure.cycles import configure_reference_cycles

SIZE = 32  # pixels across the plane, which the orthographic camera fills exactly
# A 4 x 4 checker of distinct byte colours, row 0 at the bottom (Blender's convention).
CHECKER = np.array([[[200, 30, 20], [20, 180, 40], [30, 40, 220], [250, 250, 250]],
                    [[90, 10, 160], [240, 200, 10], [10, 10, 10], [120, 120, 120]],
                    [[60, 220, 200], [180, 90, 40], [255, 128, 0], [0, 64, 128]],
                    [[150, 150, 30], [40, 90, 250], [220, 20, 120], [100, 200, 100]]], np.float64) / 255
Z = 5.0  # standard errors of the difference allowed per pixel (32 x 32 x 3 values per comparison)


def srgb_to_linear(c):
    """The sRGB curve, from its definition (IEC 61966-2-1)."""
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def checker_image(tmp_path, name="checker", storage="packed", colorspace="sRGB", pixels=CHECKER):
    """A byte image of `pixels`, packed into the file or saved as an external PNG and loaded."""
    height, width = pixels.shape[:2]
    image = bpy.data.images.new(name, width, height, alpha=False)
    rgba_pixels = np.concatenate([pixels, np.ones((height, width, 1))], axis=2)
    image.pixels.foreach_set(rgba_pixels.astype(np.float32).ravel())
    if storage == "packed":
        image.pack()
    else:
        path = tmp_path / f"{name}.png"
        image.filepath_raw = str(path)
        image.file_format = 'PNG'
        image.save()
        bpy.data.images.remove(image)
        image = bpy.data.images.load(str(path))
    image.colorspace_settings.name = colorspace
    return image


def textured_plane(image, shader="EMISSION", interpolation='Closest', extension='REPEAT', mapping=None,
                   name="textured"):
    """A 2 x 2 plane (UV [0, 1]^2) seen from above by an orthographic camera that it fills, its
    material `shader` with the image on its colour (Emission: strength 1; Diffuse: a sun above)."""
    scene = bpy.context.scene
    scene.render.engine = ENGINE_ID
    scene.render.resolution_x = scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100
    scene.world = None  # black: nothing but the plane and the sun lights anything
    bpy.ops.mesh.primitive_plane_add(size=2.0)
    plane = bpy.context.object
    material = bpy.data.materials.new(name)
    if material.node_tree is None:  # Blender < 5 makes the tree on use_nodes
        material.use_nodes = True
    tree = material.node_tree
    for node in list(tree.nodes):
        if node.type != 'OUTPUT_MATERIAL':
            tree.nodes.remove(node)
    output = next(n for n in tree.nodes if n.type == 'OUTPUT_MATERIAL')
    surface = tree.nodes.new('ShaderNodeEmission' if shader == "EMISSION" else 'ShaderNodeBsdfDiffuse')
    texture = tree.nodes.new('ShaderNodeTexImage')
    texture.image = image
    texture.interpolation = interpolation
    texture.extension = extension
    tree.links.new(texture.outputs["Color"], surface.inputs["Color"])
    tree.links.new(surface.outputs[0], output.inputs["Surface"])
    if mapping is not None:
        node = tree.nodes.new('ShaderNodeMapping')
        node.vector_type = mapping.get("type", 'POINT')
        for socket in ("Location", "Rotation", "Scale"):
            if socket in mapping:
                node.inputs[socket].default_value = mapping[socket]
        coordinates = tree.nodes.new('ShaderNodeTexCoord')
        tree.links.new(coordinates.outputs["UV"], node.inputs["Vector"])
        tree.links.new(node.outputs["Vector"], texture.inputs["Vector"])
    plane.data.materials.append(material)
    camera_data = bpy.data.cameras.new("camera")
    camera_data.type = 'ORTHO'
    camera_data.ortho_scale = 2.0
    camera = bpy.data.objects.new("camera", camera_data)
    camera.location = (0.0, 0.0, 3.0)
    scene.collection.objects.link(camera)
    scene.camera = camera
    if shader == "DIFFUSE":
        sun = bpy.data.lights.new("sun", 'SUN')
        sun.energy = 3.0  # W/m^2 on the plane, which faces it
        sun.angle = 0.0
        sun_object = bpy.data.objects.new("sun", sun)
        scene.collection.objects.link(sun_object)
    return scene


def render_ppm(scene, tmp_path, seed=0, passes=64):
    settings = scene.adaptive_ppm
    settings.passes, settings.photons_per_pass, settings.seed, settings.threads = passes, 2000, seed, 0
    settings.direct_light = 'SAMPLED'
    return rgba(render_exr(scene, tmp_path / f"ppm_{seed}.exr"))[::-1, :, :3].astype(np.float64)  # row 0 at the bottom


def render_cycles(scene, tmp_path, seed=1, samples=64):
    engine_id = scene.render.engine
    try:
        configure_reference_cycles(scene, samples, seed=seed, bounces=4)
        return rgba(render_exr(scene, tmp_path / f"cycles_{seed}.exr"))[::-1, :, :3].astype(np.float64)
    finally:
        scene.render.engine = engine_id


def texel_interiors(texels=4):
    """Mask (SIZE, SIZE) of the pixels inside one texel of an image of `texels` across, and the
    texel (row, column) of each pixel: no texel border crosses them."""
    pixel = (np.arange(SIZE) + 0.5) / SIZE * texels
    inside = (pixel % 1 > 1.0 / (2 * SIZE / texels)) & (pixel % 1 < 1 - 1.0 / (2 * SIZE / texels))
    return inside[:, None] & inside[None, :], np.floor(pixel).astype(int)


def deep_texel_interiors(texels=4):
    """texel_interiors whose 3 x 3 neighbours are inside the texel too: the noise of assert_agrees_with_cycles
    is pooled over them, and a neighbour across a border sees another texel."""
    interiors, _ = texel_interiors(texels)
    return (interiors & np.roll(interiors, 1, 0) & np.roll(interiors, -1, 0) & np.roll(interiors, 1, 1)
            & np.roll(interiors, -1, 1))


def assert_checker(image, expected_texels, tolerance=1e-4):
    mask, texel = texel_interiors(expected_texels.shape[0])
    expected = expected_texels[texel[:, None], texel[None, :]]
    error = np.abs(image - expected)[mask]
    assert error.max() <= tolerance * max(1.0, expected.max()), (
        f"largest error {error.max():.2e}; rendered {image[mask][error.max(axis=1).argmax()]}, "
        f"expected {expected[mask][error.max(axis=1).argmax()]}")


def assert_agrees_with_cycles(scene, tmp_path, passes=64, samples=128, seeds=4, model_tolerance=2e-4, mask=None):
    """Every pixel of the mean of `seeds` renders of each renderer agrees within Z standard
    errors: the noise of each (jitter over a pixel where the texture varies) from the spread of
    its seeds, pooled over the 3 x 3 pixels around (27 degrees of freedom: the texture's
    variation, hence the noise, changes slowly there)."""
    ppm = np.array([render_ppm(scene, tmp_path, seed, passes) for seed in range(seeds)])
    cycles = np.array([render_cycles(scene, tmp_path, seed + 1, samples) for seed in range(seeds)])

    def variance_of_mean(renders):
        v = renders.var(axis=0, ddof=1) / len(renders)
        padded = np.pad(v, ((1, 1), (1, 1), (0, 0)), mode="edge")
        return sum(padded[i:i + SIZE, j:j + SIZE] for i in range(3) for j in range(3)) / 9

    ppm_mean, cycles_mean = ppm.mean(axis=0), cycles.mean(axis=0)
    sigma = np.sqrt(variance_of_mean(ppm) + variance_of_mean(cycles))
    tolerance = Z * sigma + model_tolerance * np.maximum(cycles_mean, 1e-2)
    difference = np.abs(ppm_mean - cycles_mean)
    if mask is not None:  # compare these pixels only
        tolerance = np.where(mask[..., None], tolerance, np.inf)
    worst = np.unravel_index((difference - tolerance).argmax(), difference.shape)
    assert np.all(difference <= tolerance), (
        f"pixel {worst[:2]}: ppm {ppm_mean[worst[:2]].round(4)} cycles {cycles_mean[worst[:2]].round(4)} "
        f"tolerance {tolerance[worst[:2]].round(4)}")
    # It must be able to fail: the noise stays far below the texture's contrast.
    compared = tolerance[np.isfinite(tolerance)]
    assert np.percentile(compared, 95) < 0.05 * (cycles_mean.max() - cycles_mean.min())
    return ppm_mean, cycles_mean


@pytest.mark.parametrize("storage", ["packed", "external"])
@pytest.mark.parametrize("colorspace", ["sRGB", "Non-Color"])
def test_emission_checker_squares_have_their_own_colours(empty_file, tmp_path, storage, colorspace):
    image = checker_image(tmp_path, storage=storage, colorspace=colorspace)
    scene = textured_plane(image)
    ours = render_ppm(scene, tmp_path, passes=4)
    expected = srgb_to_linear(CHECKER) if colorspace == "sRGB" else CHECKER
    # Emission seen directly: no photon noise, and no texel border inside these pixels.
    assert_checker(ours, expected)
    # Read as it is, the texture is nothing to warn about.
    assert engine.last_render_stats["export_warnings"] == []
    assert_checker(render_cycles(scene, tmp_path, samples=4), expected)


@pytest.mark.parametrize("shape", [(4, 1), (1, 4)])
def test_emission_checker_of_one_column_or_one_row_agrees_with_cycles(empty_file, tmp_path, shape):
    # An image one texel wide (or high) is an image, not a missing one: its texels stretch across the
    # plane, as in Cycles. Emission seen directly: exact inside the texels (1e-4 as assert_checker).
    pixels = CHECKER[:shape[0], :shape[1]]
    scene = textured_plane(checker_image(tmp_path, pixels=pixels), interpolation='Closest')
    ours, cycles = render_ppm(scene, tmp_path, passes=1), render_cycles(scene, tmp_path, samples=4)
    assert engine.last_render_stats["export_warnings"] == []
    rows, columns = (texel_interiors(n)[0].diagonal() for n in shape)
    inside = rows[:, None] & columns[None, :]
    np.testing.assert_allclose(ours[inside], cycles[inside], atol=1e-4)
    assert np.ptp(cycles[inside], axis=0).max() > 0.1, "the texels differ"


def test_diffuse_base_color_texture_under_a_sun(empty_file, tmp_path):
    image = checker_image(tmp_path)
    scene = textured_plane(image, shader="DIFFUSE")
    # Lambert under a sun of irradiance E at normal incidence: L = albedo E / pi (only the plane: no
    # indirect light). The sun's direct light is sampled without noise.
    expected = srgb_to_linear(CHECKER) * 3.0 / math.pi
    assert_checker(render_ppm(scene, tmp_path, passes=4), expected, tolerance=1e-3)
    assert_checker(render_cycles(scene, tmp_path, samples=4), expected, tolerance=1e-3)


# uv' = 2 uv - 0.5: the plane shows the image's middle and half a period around it, so that
# Repeat, Extend and Clip differ; texel borders and centres fall on pixel borders.
SHIFTED = {"type": 'POINT', "Location": (-0.5, -0.5, 0.0), "Scale": (2.0, 2.0, 1.0)}


@pytest.mark.parametrize("interpolation", ['Closest', 'Linear', 'Cubic'])
@pytest.mark.parametrize("extension", ['REPEAT', 'EXTEND', 'CLIP'])
def test_interpolation_and_extension_agree_with_cycles(empty_file, tmp_path, interpolation, extension):
    image = checker_image(tmp_path, colorspace="Non-Color")
    scene = textured_plane(image, interpolation=interpolation, extension=extension, mapping=SHIFTED)
    assert_agrees_with_cycles(scene, tmp_path)


def test_linear_blends_srgb_images_as_cycles_does(empty_file, tmp_path):
    # Cycles interpolates 8-bit sRGB images before decoding them; so must we.
    image = checker_image(tmp_path, colorspace="sRGB")
    scene = textured_plane(image, interpolation='Linear', extension='EXTEND', mapping=SHIFTED)
    assert_agrees_with_cycles(scene, tmp_path)


def png_file(tmp_path, name, pixels, bits):
    """An external PNG of `pixels` (rows from the bottom; RGB or RGBA in [0, 1]) at 8 or 16 bits per
    channel, written with OpenImageIO (exact values: no view transform), loaded into Blender as sRGB."""
    import OpenImageIO as oiio
    path = str(tmp_path / f"{name}.png")
    height, width, channels = pixels.shape
    data = np.ascontiguousarray(pixels[::-1])  # files store the top row first
    out = oiio.ImageOutput.create(path)
    spec = oiio.ImageSpec(width, height, channels, oiio.UINT16 if bits == 16 else oiio.UINT8)
    spec.attribute("oiio:UnassociatedAlpha", 1)  # the colours as given (PNG stores straight alpha)
    out.open(path, spec)
    out.write_image(data.astype(np.float32))
    out.close()
    image = bpy.data.images.load(path)
    image.colorspace_settings.name = "sRGB"
    return image


def test_linear_blends_16_bit_srgb_images_as_cycles_does(empty_file, tmp_path):
    # Blender reads a 16-bit PNG as a float image, decoded to linear; Cycles interpolates its encoded values
    # and decodes after, as for 8 bits (the linear blend is 23% brighter between black and white).
    image = png_file(tmp_path, "checker16", CHECKER, 16)
    assert image.is_float
    scene = textured_plane(image, interpolation='Linear', extension='EXTEND', mapping=SHIFTED)
    assert_agrees_with_cycles(scene, tmp_path)


def test_straight_alpha_darkens_the_colour_as_in_cycles(empty_file, tmp_path):
    # An RGBA image whose Alpha output is unused: Cycles multiplies the colour by the alpha, on the encoded
    # values, and keeps the product in bytes, truncated (measured: 12.75 / 255 reads 12 / 255). The alpha falls
    # from 1 to 0.05 across the checker's columns.
    alpha = np.broadcast_to(np.array([255, 153, 51, 13])[None, :, None] / 255, CHECKER.shape[:2] + (1,))
    image = png_file(tmp_path, "decal", np.concatenate([CHECKER, alpha], axis=2), 8)
    scene = textured_plane(image)
    ours = render_ppm(scene, tmp_path, passes=4)
    expected = srgb_to_linear(np.floor(CHECKER * alpha * 255 + 1e-4) / 255)
    assert_checker(ours, expected)
    assert_checker(render_cycles(scene, tmp_path, samples=4), expected)


def exr_file(tmp_path, name, pixels):
    """An external float EXR of premultiplied `pixels` (RGBA, rows from the bottom), loaded (linear)."""
    import OpenImageIO as oiio
    path = str(tmp_path / f"{name}.exr")
    out = oiio.ImageOutput.create(path)
    out.open(path, oiio.ImageSpec(pixels.shape[1], pixels.shape[0], 4, oiio.FLOAT))
    out.write_image(np.ascontiguousarray(pixels[::-1]).astype(np.float32))
    out.close()
    return bpy.data.images.load(path)


ALPHA_COLUMNS = np.array([255, 153, 51, 13]) / 255  # exact in 8 and 16 bits


@pytest.mark.parametrize("alpha_used", [False, True])
@pytest.mark.parametrize("kind", ["16-bit sRGB PNG", "8-bit Non-Color PNG", "premultiplied EXR"])
def test_alpha_of_each_kind_of_image_as_in_cycles(empty_file, tmp_path, kind, alpha_used):
    # Cycles keeps colour images associated: the straight colour times alpha where the Alpha output is
    # unused, the straight colour where it is used (here as the Emission's Strength: Cycles shows the straight
    # colour times each texel's alpha; the engine takes the average alpha, said). Blender's pixels of a float
    # colour image are premultiplied already (to be undone, not done twice); a Non-Color image is never
    # touched; an EXR is stored premultiplied.
    alpha = np.broadcast_to(ALPHA_COLUMNS[None, :, None], CHECKER.shape[:2] + (1,))
    if kind == "premultiplied EXR":
        image = exr_file(tmp_path, "decal", np.concatenate([CHECKER * alpha, alpha], axis=2))
        straight, associated = CHECKER, CHECKER * alpha
    else:
        image = png_file(tmp_path, "decal", np.concatenate([CHECKER, alpha], axis=2), 16 if "16" in kind else 8)
        if kind.endswith("Non-Color PNG"):
            image.colorspace_settings.name = "Non-Color"
            straight = associated = CHECKER
        else:
            straight, associated = srgb_to_linear(CHECKER), srgb_to_linear(CHECKER * alpha)
    scene = textured_plane(image)
    if not alpha_used:
        assert_checker(render_cycles(scene, tmp_path, samples=4), associated)
        assert_checker(render_ppm(scene, tmp_path, passes=4), associated)
        return
    tree, output, texture = _surface_of(scene)
    emission = next(n for n in tree.nodes if n.type == 'EMISSION')
    tree.links.new(texture.outputs["Alpha"], emission.inputs["Strength"])
    assert_checker(render_cycles(scene, tmp_path, samples=4), straight * alpha)
    assert_checker(render_ppm(scene, tmp_path, passes=4), straight * ALPHA_COLUMNS.mean())


def test_texture_mapping_and_rotation_agree_with_cycles(empty_file, tmp_path):
    # Mapping of type Texture is the inverse of Point; a rotation about Z turns the checker.
    image = checker_image(tmp_path, colorspace="Non-Color")
    mapping = {"type": 'TEXTURE', "Location": (0.25, -0.125, 0.0), "Rotation": (0.0, 0.0, math.radians(90.0)),
               "Scale": (0.5, 0.5, 1.0)}
    scene = textured_plane(image, interpolation='Closest', mapping=mapping)
    assert_agrees_with_cycles(scene, tmp_path)


def test_missing_image_renders_magenta_with_one_warning(empty_file, tmp_path):
    image = checker_image(tmp_path, name="lost", storage="external")
    image.filepath = str(tmp_path / "nowhere" / "lost.png")
    image.reload()
    scene = textured_plane(image)
    ours, exported = with_export(lambda: render_ppm(scene, tmp_path, passes=2))
    np.testing.assert_allclose(ours, np.broadcast_to([1.0, 0.0, 1.0], ours.shape), atol=1e-6)
    warnings = [w for w in engine.last_render_stats["export_warnings"] if "lost" in w]
    assert len(warnings) == 1 and "magenta" in warnings[0], engine.last_render_stats["export_warnings"]
    assert exported.report.approximated('Material') == {}, "the warning says it all: no approximation note"
    # Cycles shows a missing image so too.
    cycles = render_cycles(scene, tmp_path, samples=2)
    np.testing.assert_allclose(cycles, np.broadcast_to([1.0, 0.0, 1.0], cycles.shape), atol=1e-4)


def test_materials_sharing_an_image_send_it_once(empty_file, tmp_path):
    image = checker_image(tmp_path)
    scene = textured_plane(image, interpolation='Closest')
    # A second plane whose material reads the same image through a Diffuse BSDF with Linear.
    bpy.ops.mesh.primitive_plane_add(size=2.0, location=(5.0, 0.0, 0.0))
    other = bpy.data.materials.new("other")
    if other.node_tree is None:
        other.use_nodes = True
    tree = other.node_tree
    texture = tree.nodes.new('ShaderNodeTexImage')
    texture.image = image
    tree.links.new(texture.outputs["Color"], tree.nodes["Principled BSDF"].inputs["Base Color"])
    bpy.context.object.data.materials.append(other)
    arrays = with_export(lambda: render_ppm(scene, tmp_path, passes=1))[1].scene_arrays
    assert len(arrays["textures"]) == 2  # two node settings (Closest, Linear) ...
    images = arrays["images"]
    assert [(i["width"], i["height"], i["srgb"]) for i in images] == [(4, 4, 1)]  # ... of one image, sent once
    assert len(arrays["image_pixels"]) == 16
    assert engine.last_render_stats["texture_bytes"] == 16 * 3 * 4


def test_what_is_not_textured_is_said(empty_file, tmp_path):
    # A Specular Tint from an image is its average (a note names it; the metal's Base Color, Roughness and
    # Metallic are textured); a textured mesh without a UV map reads UV (0, 0), as Cycles, and the user is
    # told.
    image = checker_image(tmp_path)
    scene = textured_plane(image)
    plane = bpy.data.objects["Plane"]
    plane.data.uv_layers.remove(plane.data.uv_layers[0])
    bpy.ops.mesh.primitive_plane_add(size=2.0, location=(5.0, 0.0, 0.0))
    metal = bpy.data.materials.new("metal")
    if metal.node_tree is None:
        metal.use_nodes = True
    tree = metal.node_tree
    principled = tree.nodes["Principled BSDF"]
    principled.inputs["Metallic"].default_value = 1.0
    texture = tree.nodes.new('ShaderNodeTexImage')
    texture.image = image
    tree.links.new(texture.outputs["Color"], principled.inputs["Base Color"])
    tree.links.new(texture.outputs["Color"], principled.inputs["Roughness"])
    tree.links.new(texture.outputs["Color"], principled.inputs["Metallic"])
    tree.links.new(texture.outputs["Color"], principled.inputs["Specular Tint"])
    bpy.context.object.data.materials.append(metal)
    ours, exported = with_export(lambda: render_ppm(scene, tmp_path, passes=1))
    notes = exported.report.approximated('Material')["metal"]
    assert len(notes) == 1 and notes[0].startswith("image texture on Specular Tint replaced by its average colour ("), notes
    warnings = engine.last_render_stats["export_warnings"]
    assert any("'Plane' has no UV map" in w for w in warnings), warnings
    # The plane without UVs shows the checker's texel (0, 0), the bottom-left one, everywhere.
    np.testing.assert_allclose(ours, np.broadcast_to(srgb_to_linear(CHECKER[0, 0]), ours.shape), rtol=1e-4)
    np.testing.assert_allclose(render_cycles(scene, tmp_path, samples=4), ours, rtol=1e-4)
    assert exported.scene_arrays["materials"]["color_texture"].tolist().count(-1) >= 1


def _surface_of(scene):
    """The textured plane's material tree, its output node and its Image Texture node."""
    material = bpy.data.materials["textured"]
    tree = material.node_tree
    output = next(n for n in tree.nodes if n.type == 'OUTPUT_MATERIAL')
    texture = next(n for n in tree.nodes if n.type == 'TEX_IMAGE')
    return tree, output, texture


def test_a_mix_shader_factor_from_an_image_mixes_per_point(empty_file, tmp_path):
    # Mix Shader of a red and a blue Diffuse BSDF whose factor is a Non-Color image (its luminance, as
    # Blender converts a colour on a float socket) under a sun: each texel shows (1 - t) red + t blue times
    # E / pi, t = the texel's luminance. The sun is sampled without noise.
    image = checker_image(tmp_path, colorspace="Non-Color")
    scene = textured_plane(image, shader="DIFFUSE")
    tree, output, texture = _surface_of(scene)
    red, blue = tree.nodes.new('ShaderNodeBsdfDiffuse'), tree.nodes.new('ShaderNodeBsdfDiffuse')
    red.inputs["Color"].default_value = (0.8, 0.1, 0.1, 1.0)
    blue.inputs["Color"].default_value = (0.1, 0.2, 0.9, 1.0)
    mix = tree.nodes.new('ShaderNodeMixShader')
    tree.links.new(texture.outputs["Color"], mix.inputs["Fac"])
    tree.links.new(red.outputs[0], mix.inputs[1])
    tree.links.new(blue.outputs[0], mix.inputs[2])
    tree.links.new(mix.outputs[0], output.inputs["Surface"])
    t = np.clip(CHECKER @ np.array([0.2126, 0.7152, 0.0722]), 0, 1)[..., None]
    expected = ((1 - t) * np.array([0.8, 0.1, 0.1]) + t * np.array([0.1, 0.2, 0.9])) * 3.0 / math.pi
    ours = render_ppm(scene, tmp_path, passes=4)
    assert engine.last_render_stats["export_warnings"] == []
    assert_checker(ours, expected, tolerance=1e-3)
    assert_checker(render_cycles(scene, tmp_path, samples=4), expected, tolerance=1e-3)


def test_a_textured_default_material_agrees_with_cycles(empty_file, tmp_path):
    # Blender's default Principled BSDF with an image on its Base Color, under a sun: the base takes the
    # texture per point under the specular layer (the view is the same everywhere: an orthographic camera).
    image = checker_image(tmp_path)
    scene = textured_plane(image, shader="DIFFUSE", interpolation='Linear')
    tree, output, texture = _surface_of(scene)
    principled = tree.nodes.new('ShaderNodeBsdfPrincipled')
    tree.links.new(texture.outputs["Color"], principled.inputs["Base Color"])
    tree.links.new(principled.outputs[0], output.inputs["Surface"])
    assert_agrees_with_cycles(scene, tmp_path)
    assert engine.last_render_stats["export_warnings"] == []


@pytest.mark.parametrize("surface", ["metal", "glossy"])
def test_textured_metal_and_glossy_colours_agree_with_cycles(empty_file, tmp_path, surface):
    # The colour of a Principled metal (its F0, with the F82 tint derived per point) or of a Glossy BSDF from
    # an image, under a sun seen from above (the same view everywhere: an orthographic camera).
    image = checker_image(tmp_path)
    scene = textured_plane(image, shader="DIFFUSE", interpolation='Linear')
    tree, output, texture = _surface_of(scene)
    if surface == "metal":
        node = tree.nodes.new('ShaderNodeBsdfPrincipled')
        node.inputs["Metallic"].default_value = 1.0
        node.inputs["Roughness"].default_value = 0.6
        node.inputs["Specular Tint"].default_value = (0.6, 0.8, 1.0, 1.0)
        tree.links.new(texture.outputs["Color"], node.inputs["Base Color"])
    else:
        node = tree.nodes.new('ShaderNodeBsdfGlossy')
        node.inputs["Roughness"].default_value = 0.6
        tree.links.new(texture.outputs["Color"], node.inputs["Color"])
    tree.links.new(node.outputs[0], output.inputs["Surface"])
    assert_agrees_with_cycles(scene, tmp_path)
    assert engine.last_render_stats["export_warnings"] == []


def test_a_metallic_from_an_image_agrees_with_cycles(empty_file, tmp_path):
    # Metallic per point (a Non-Color image's luminance) mixes the Principled BSDF's metal with its
    # dielectric part, under a sun seen from above: each texel has its own mix of copper and red plastic.
    levels = np.array([[0.0, 0.3, 0.7, 1.0], [1.0, 0.0, 0.3, 0.7], [0.7, 1.0, 0.0, 0.3], [0.3, 0.7, 1.0, 0.0]])
    image = checker_image(tmp_path, colorspace="Non-Color", pixels=np.repeat(levels[..., None], 3, axis=2))
    scene = textured_plane(image, shader="DIFFUSE", interpolation='Closest')
    tree, output, texture = _surface_of(scene)
    principled = tree.nodes.new('ShaderNodeBsdfPrincipled')
    principled.inputs["Base Color"].default_value = (0.95, 0.64, 0.54, 1.0)
    principled.inputs["Roughness"].default_value = 0.5
    tree.links.new(texture.outputs["Color"], principled.inputs["Metallic"])
    tree.links.new(principled.outputs[0], output.inputs["Surface"])
    interiors = deep_texel_interiors(4)
    # As the roughness test below: a sun is sampled without noise; the tables of both renderers differ by 2e-3.
    assert_agrees_with_cycles(scene, tmp_path, model_tolerance=2e-3, mask=interiors)
    assert engine.last_render_stats["export_warnings"] == []


def test_a_roughness_from_an_image_agrees_with_cycles(empty_file, tmp_path):
    # A Glossy BSDF and the default Principled BSDF whose Roughness is a Non-Color image (its luminance per
    # point) under a sun seen from above: the highlight's height at normal incidence is D(n) ~ 1 / (pi alpha^2),
    # so each texel's roughness shows. Roughness 0.25 to 0.85: between the engine's tabulated roughnesses
    # (1/16 apart), where their compensation is interpolated.
    levels = np.array([[0.25, 0.45, 0.65, 0.85], [0.85, 0.25, 0.45, 0.65],
                       [0.65, 0.85, 0.25, 0.45], [0.45, 0.65, 0.85, 0.25]])
    image = checker_image(tmp_path, colorspace="Non-Color", pixels=np.repeat(levels[..., None], 3, axis=2))
    scene = textured_plane(image, shader="DIFFUSE", interpolation='Closest')
    tree, output, texture = _surface_of(scene)
    glossy = tree.nodes.new('ShaderNodeBsdfGlossy')
    principled = tree.nodes.new('ShaderNodeBsdfPrincipled')
    principled.inputs["Base Color"].default_value = (0.7, 0.3, 0.2, 1.0)
    mix = tree.nodes.new('ShaderNodeMixShader')
    mix.inputs["Fac"].default_value = 0.5
    for node in (glossy, principled):
        tree.links.new(texture.outputs["Color"], node.inputs["Roughness"])
    tree.links.new(glossy.outputs[0], mix.inputs[1])
    tree.links.new(principled.outputs[0], mix.inputs[2])
    tree.links.new(mix.outputs[0], output.inputs["Surface"])
    # The highlight of a sun is sampled without noise in both renderers: what is left is how each reads the
    # lobes' energy compensation and the layering (Cycles: 32^2 and 16^3 tables; the engine: its tables at
    # roughness steps of 1/16, interpolated), 2e-3 as on the glossy planes of test_cycles_agreement.
    # Texel interiors only: a pixel across a border of Closest interpolation mixes two roughnesses, whose
    # highlights differ by up to 60 times, and the spread of the seeds there says little.
    interiors = deep_texel_interiors(4)  # ... and not next to one either
    ppm_mean, cycles_mean = assert_agrees_with_cycles(scene, tmp_path, model_tolerance=2e-3, mask=interiors)
    print("largest relative difference", np.max(np.abs(ppm_mean - cycles_mean) / np.maximum(cycles_mean, 1e-2)))
    assert engine.last_render_stats["export_warnings"] == []


def test_a_packed_map_through_separate_color_agrees_with_cycles(empty_file, tmp_path):
    # glTF's metallic-roughness map (Blender's glTF importer builds this): a Non-Color image whose green is the
    # roughness and blue the metallic, each read through Separate Color, on a Principled BSDF under a sun.
    # Each channel must be a texture of its own (not the image's luminance, not the socket's value).
    roughness = np.array([[0.25, 0.45, 0.65, 0.85], [0.85, 0.25, 0.45, 0.65],
                          [0.65, 0.85, 0.25, 0.45], [0.45, 0.65, 0.85, 0.25]])
    metallic = np.array([[1.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 1.0]] * 2)
    packed = np.stack([np.full((4, 4), 0.9), roughness, metallic], axis=2)  # red: an occlusion, unused
    image = checker_image(tmp_path, colorspace="Non-Color", pixels=packed)
    scene = textured_plane(image, shader="DIFFUSE", interpolation='Closest')
    tree, output, texture = _surface_of(scene)
    principled = tree.nodes.new('ShaderNodeBsdfPrincipled')
    principled.inputs["Base Color"].default_value = (0.9, 0.6, 0.3, 1.0)
    separate = tree.nodes.new('ShaderNodeSeparateColor')
    tree.links.new(texture.outputs["Color"], separate.inputs["Color"])
    tree.links.new(separate.outputs["Green"], principled.inputs["Roughness"])
    tree.links.new(separate.outputs["Blue"], principled.inputs["Metallic"])
    tree.links.new(principled.outputs[0], output.inputs["Surface"])
    # As the roughness image above: texel interiors away from borders, the lobes' tables 2e-3.
    interiors = deep_texel_interiors(4)
    assert_agrees_with_cycles(scene, tmp_path, model_tolerance=2e-3, mask=interiors)
    assert engine.last_render_stats["export_warnings"] == []


def test_a_second_texture_of_a_kind_in_one_material_is_averaged_and_said(empty_file, tmp_path):
    # A material holds one colour, one roughness and one mix-factor texture: mixing two shaders that each bring
    # their own keeps the first's per point and gives the second's lobes the image's average, with a note.
    from adaptive_ppm_addon.export.image import ImageTable
    from adaptive_ppm_addon.export.material import export_material
    from adaptive_ppm_addon.export.report import ExportReport
    first, second = checker_image(tmp_path, "first"), checker_image(tmp_path, "second", colorspace="Non-Color")
    material, tree, output = output_only_material("two textures")
    mix = tree.nodes.new('ShaderNodeMixShader')
    mix.inputs["Fac"].default_value = 0.5
    for slot, image in ((1, first), (2, second)):
        glossy = tree.nodes.new('ShaderNodeBsdfGlossy')
        texture = tree.nodes.new('ShaderNodeTexImage')
        texture.image = image
        tree.links.new(texture.outputs["Color"], glossy.inputs["Color"])
        tree.links.new(texture.outputs["Color"], glossy.inputs["Roughness"])
        tree.links.new(glossy.outputs[0], mix.inputs[slot])
    tree.links.new(mix.outputs[0], output.inputs["Surface"])
    images = ImageTable(ExportReport())
    exported = export_material(material, images)
    assert [(lobe.textured, lobe.roughness_textured) for lobe in exported.lobes] == [('COLOR', True), ('NONE', False)]
    assert exported.color_texture.image == images.index(first) == exported.roughness_texture.image
    assert exported.notes == ["two roughness textures mixed: the second replaced by its average",
                              "two image textures mixed: the second replaced by its average colour"], exported.notes


def test_an_image_on_a_value_or_its_alpha_on_a_colour_is_its_average_and_said(empty_file, tmp_path):
    # Where an image cannot be a texture (an Emission's Strength; its Alpha output on a colour), Cycles' value
    # varies over the image; the export takes its average, not the socket's hidden value, and says which.
    from adaptive_ppm_addon.export.material import export_material
    alpha = np.broadcast_to(np.array([255, 153, 51, 13])[None, :, None] / 255, CHECKER.shape[:2] + (1,))
    image = png_file(tmp_path, "mask", np.concatenate([CHECKER, alpha], axis=2), 8)
    scene = textured_plane(image)
    material = bpy.data.materials["textured"]
    tree = material.node_tree
    emission = next(n for n in tree.nodes if n.type == 'EMISSION')
    texture = next(n for n in tree.nodes if n.type == 'TEX_IMAGE')
    tree.links.new(texture.outputs["Color"], emission.inputs["Strength"])
    exported = export_material(material)
    # The colour stays a texture (averaged colour, associated with alpha); the strength is the image's
    # average luminance.
    luminance = float(np.dot(srgb_to_linear(np.floor(CHECKER * alpha * 255 + 1e-4) / 255).mean(axis=(0, 1)),
                             (0.2126, 0.7152, 0.0722)))
    assert exported.emission_texture is not None
    np.testing.assert_allclose(exported.emission_texture.scale, (luminance,) * 3, rtol=1e-5)
    assert exported.notes == [f"image texture on Strength replaced by its average ({luminance:.3g})"], exported.notes
    tree.links.new(texture.outputs["Alpha"], emission.inputs["Color"])
    emission.inputs["Strength"].default_value = 1.0
    tree.links.remove(emission.inputs["Strength"].links[0])
    exported = export_material(material)
    np.testing.assert_allclose(exported.emission, (alpha.mean(),) * 3, rtol=1e-5)
    assert exported.notes == [f"image texture's Alpha on Color replaced by its average ({alpha.mean():.3g})"]
    assert scene.render.engine == ENGINE_ID


def test_a_missing_image_through_separate_color_is_that_channel_of_magenta(empty_file, tmp_path):
    # Cycles' magenta (1, 0, 1) separated: green 0, so a roughness from it is 0 (a mirror-like floor), and the
    # missing file is said once.
    image = checker_image(tmp_path, name="lost", storage="external")
    image.filepath = str(tmp_path / "nowhere" / "lost.png")
    image.reload()
    scene = textured_plane(image, shader="DIFFUSE")
    tree, output, texture = _surface_of(scene)
    principled = tree.nodes.new('ShaderNodeBsdfPrincipled')
    separate = tree.nodes.new('ShaderNodeSeparateColor')
    tree.links.new(texture.outputs["Color"], separate.inputs["Color"])
    tree.links.new(separate.outputs["Green"], principled.inputs["Roughness"])
    tree.links.new(principled.outputs[0], output.inputs["Surface"])
    arrays = with_export(lambda: render_ppm(scene, tmp_path, passes=1))[1].scene_arrays
    np.testing.assert_array_equal(arrays["image_pixels"], [[0.0, 0.0, 0.0]])
    warnings = [w for w in engine.last_render_stats["export_warnings"] if "lost" in w]
    assert len(warnings) == 1 and "magenta" in warnings[0], engine.last_render_stats["export_warnings"]


@pytest.mark.parametrize("source,note", [
    ("uv map", "UV Map node ('other') read as the render UV map"),
    ("render uv map", None),
    ("vector mapping", "Mapping on an image texture's Vector read as the render UV map"),
    ("generated", None)])
def test_what_feeds_a_texture_vector_besides_uv_and_mapping_is_named(empty_file, tmp_path, source, note):
    # Point and Texture Mappings on the UV output or a UV Map node of the render map are read exactly; a UV Map
    # node naming another map, a Mapping of another type, or another coordinate, are read as the render UV map,
    # said once per material. (The UV Map node's type is 'UVMAP': the export once looked for 'UV_MAP' and
    # named even the render map's node.)
    scene = textured_plane(checker_image(tmp_path), mapping=dict(Location=(0.25, 0.0, 0.0)))
    tree = bpy.data.materials["textured"].node_tree
    mapping = next(n for n in tree.nodes if n.type == 'MAPPING')
    coordinates = next(n for n in tree.nodes if n.type == 'TEX_COORD')
    if source in ("uv map", "render uv map"):
        node = tree.nodes.new('ShaderNodeUVMap')
        node.uv_map = "other" if source == "uv map" else ""  # empty: the render UV map, read exactly
        tree.links.new(node.outputs["UV"], mapping.inputs["Vector"])
    elif source == "vector mapping":
        node = tree.nodes.new('ShaderNodeMapping')
        node.vector_type = 'VECTOR'
        tree.links.new(coordinates.outputs["UV"], node.inputs["Vector"])
        tree.links.new(node.outputs["Vector"], mapping.inputs["Vector"])
    else:
        tree.links.new(coordinates.outputs["Generated"], mapping.inputs["Vector"])
        note = "Texture Coordinate on an image texture's Vector read as the render UV map"
    _, exported = with_export(lambda: render_ppm(scene, tmp_path, passes=1))
    assert exported.report.approximated('Material') == ({"textured": [note]} if note else {})
    # The Mapping on top still counts: u' = u + 0.25 (Point: its Location added).
    np.testing.assert_allclose(exported.scene_arrays["textures"][0]["uv_transform"], [[1, 0, 0.25], [0, 1, 0]],
                               atol=1e-6)
