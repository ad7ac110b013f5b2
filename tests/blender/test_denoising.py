"""Denoising as Blender users have it (issue 18): the Denoising Albedo and Denoising Normal passes
against Cycles' own in the same process, Render > Sampling > Denoise, and the compositor's
Denoise node reading our passes."""
import math

import bpy
import numpy as np
import pytest

from adaptive_ppm_addon import oidn
from conftest import ENGINE_ID, compositor, engine, render_exr
from measure.cycles import configure_reference_cycles

WIDTH, HEIGHT = 96, 64
BLOCK = 8
# Per 8x8 block and channel, ours and Cycles' must agree within Z standard errors of their
# difference. Pixels are independent in both engines (each has its own jitter stream), so a
# block mean's variance is the sum of its pixels' variances over the pixel count squared, each
# pixel's from two renders with different seeds, (a - b)^2 / 2: an estimate pooled over the
# block's pixels, not one from two numbers. 96 blocks and 6 channels: Z = 5 keeps a false alarm
# below 1e-4. ALLOWANCE is the one model difference: our albedo estimates of layered and rough
# lobes are not Cycles' tables (measured on the rough plastic ball: 1%). A wrong convention
# (world space, an unflipped normal, the world not weighted by the mirror, glass not looked
# through) moves whole regions by 10% or more.
Z = 5.0
ALLOWANCE = 0.02


def _principled(name, **inputs):
    material = bpy.data.materials.new(name)
    material.use_nodes = True
    bsdf = material.node_tree.nodes["Principled BSDF"]
    for key, value in inputs.items():
        bsdf.inputs[key].default_value = value
    return material


def _glass(name):
    material = bpy.data.materials.new(name)
    material.use_nodes = True
    tree = material.node_tree
    tree.nodes.remove(tree.nodes["Principled BSDF"])
    glass = tree.nodes.new("ShaderNodeBsdfGlass")
    glass.inputs["Roughness"].default_value = 0.0
    tree.links.new(glass.outputs[0], tree.nodes["Material Output"].inputs[0])
    return material


def _guide_scene(scene):
    """The default scene with a mirror behind the cube, a glass ball and a rough plastic ball:
    diffuse, glossy, seen in a mirror and behind glass."""
    bpy.ops.mesh.primitive_plane_add(size=6, location=(0, 3, 0), rotation=(math.pi / 2, 0, 0))
    bpy.context.object.data.materials.append(_principled("mirror", Metallic=1.0, Roughness=0.0))
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.7, location=(1.8, -1.5, 0.5))
    bpy.context.object.data.materials.append(_glass("glass"))
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.6, location=(-1.0, -2.0, 0.3))
    bpy.context.object.data.materials.append(
        _principled("rough orange", **{"Base Color": (1.0, 0.5, 0.1, 1.0), "Roughness": 0.5}))
    scene.render.resolution_x, scene.render.resolution_y = WIDTH, HEIGHT
    scene.render.resolution_percentage = 100
    return scene


def _channels(parts, name):
    keys = [k for k in parts if k.endswith(name)]
    assert len(keys) == 1, (name, list(parts))
    (key,) = keys
    channels = parts[key]
    return np.stack([channels[c] for c in sorted(channels)], axis=-1)  # X, Y, Z or B, G, R


def _guides(parts):
    return _channels(parts, "Denoising Albedo"), _channels(parts, "Denoising Normal")


def _cycles_guides(scene, path, seed):
    configure_reference_cycles(scene, 64, seed=seed, bounces=8)
    scene.view_layers[0].cycles.denoising_store_passes = True
    return _guides(render_exr(scene, path, multilayer=True))


def _our_guides(scene, path, seed):
    scene.render.engine = ENGINE_ID
    settings = scene.adaptive_ppm
    settings.passes, settings.photons_per_pass, settings.seed = 1, 1000, seed
    scene.view_layers[0].adaptive_ppm.use_pass_denoising_data = True
    return _guides(render_exr(scene, path, multilayer=True))


def _block_sum(image):
    h, w, c = image.shape
    return image.reshape(h // BLOCK, BLOCK, w // BLOCK, BLOCK, c).sum(axis=(1, 3))


def _mean_and_variance(first, second):
    """Per block: the mean of two renders' block means, and its variance (from the pixels)."""
    pixels = BLOCK * BLOCK
    mean = _block_sum((first + second) / 2) / pixels
    pixel_variance = (first - second) ** 2 / 2
    return mean, _block_sum(pixel_variance) / pixels ** 2 / 2


def test_albedo_and_normal_passes_match_cycles(startup_file, tmp_path):
    scene = _guide_scene(startup_file)
    cycles = [_cycles_guides(scene, tmp_path / f"cycles{seed}.exr", seed) for seed in (1, 2)]
    ours = [_our_guides(scene, tmp_path / f"ours{seed}.exr", seed) for seed in (1, 2)]
    for index, name in enumerate(("albedo", "normal")):
        cycles_mean, cycles_variance = _mean_and_variance(cycles[0][index], cycles[1][index])
        our_mean, our_variance = _mean_and_variance(ours[0][index], ours[1][index])
        difference = np.abs(our_mean - cycles_mean)
        # (A normal's allowance is of its unit length, an albedo's of itself.)
        scale = 1.0 if name == "normal" else np.abs(cycles_mean)
        bad = difference > Z * np.sqrt(cycles_variance + our_variance) + ALLOWANCE * scale
        # One block may differ more, never by a fifth: the glass ball's lower rim, where the
        # refracted cube's edge comes out 15% brighter in our albedo than in Cycles' (0.170 against
        # 0.147 over the block; left open in issue 18's note). Convention errors move many blocks.
        assert bad.any(axis=-1).sum() <= 1 and not (difference > 0.2 * scale + 1e-3).any(), (
            f"{name}: {bad.any(axis=-1).sum()} of {bad.shape[0] * bad.shape[1]} blocks differ from Cycles; "
            f"worst {difference.max():.4f} at block {np.unravel_index(difference.argmax(), bad.shape)}")
    # The scene has all the cases in view: the cube, and the orange ball's albedo differs by channel.
    albedo = cycles[0][0]
    assert albedo.max() > 0.75 and (albedo[..., 2] - albedo[..., 0] > 0.3).any()  # (B, G, R)


def _quick_default_scene(scene):
    """The default scene at 96x64, 2 passes of 5000 photons: (scene, its Adaptive PPM settings)."""
    scene.render.engine = ENGINE_ID
    scene.render.resolution_x, scene.render.resolution_y = 96, 64
    scene.render.resolution_percentage = 100
    settings = scene.adaptive_ppm
    settings.passes, settings.photons_per_pass, settings.seed = 2, 5000, 3
    return scene, settings


def _combined(parts):
    return _channels(parts, "Combined")  # A, B, G, R


def test_denoise_changes_only_combined_and_keeps_the_noisy_image(startup_file, tmp_path):
    scene, settings = _quick_default_scene(startup_file)
    layer = scene.view_layers[0].adaptive_ppm
    layer.use_pass_radius = True
    raw = render_exr(scene, tmp_path / "raw.exr", multilayer=True)
    # nothing of denoising ran
    assert engine.last_render_stats["denoised"] is False and engine.last_render_stats["denoise_guides_traced"] is False
    settings.use_denoising = True
    layer.use_pass_denoising_data = True
    denoised = render_exr(scene, tmp_path / "denoised.exr", multilayer=True)
    assert engine.last_render_stats["denoised"] is True, engine.last_render_stats.get("denoise_message")
    np.testing.assert_array_equal(_channels(denoised, "Noisy Image"), _combined(raw))
    np.testing.assert_array_equal(_channels(denoised, "Radius"), _channels(raw, "Radius"))
    before, after = _combined(raw), _combined(denoised)
    np.testing.assert_array_equal(after[..., 0], before[..., 0])  # alpha kept
    assert (after[..., 1:] != before[..., 1:]).any(axis=-1).mean() > 0.5  # the colour was denoised
    # Off again: the image is the one rendered before, bit for bit.
    settings.use_denoising = False
    layer.use_pass_denoising_data = False
    again = render_exr(scene, tmp_path / "again.exr", multilayer=True)
    np.testing.assert_array_equal(_combined(again), before)


def test_the_image_is_denoised_with_the_prefilter_the_scene_asks_for(startup_file, tmp_path):
    """Render > Sampling > Denoise > Prefilter reaches the filter: each render's Combined is its Noisy
    Image denoised again here with that prefilter (from the guides in the same file), and is farther
    from the same image under the other two prefilters, which all differ."""
    scene, settings = _quick_default_scene(startup_file)
    settings.use_denoising = True
    scene.view_layers[0].adaptive_ppm.use_pass_denoising_data = True

    def rgb(image):  # B, G, R -> R, G, B, rows bottom-up as the engine hands them to the filter
        return np.ascontiguousarray(image[::-1, :, ::-1])

    for prefilter in oidn.PREFILTERS:
        settings.denoising_prefilter = prefilter
        parts = render_exr(scene, tmp_path / f"{prefilter}.exr", multilayer=True)
        assert engine.last_render_stats["denoise_prefilter"] == prefilter
        albedo, normal = _guides(parts)
        noisy = rgb(_channels(parts, "Noisy Image")[..., 1:])
        again = {p: oidn.denoise(noisy, rgb(albedo), np.ascontiguousarray(normal[::-1]), prefilter=p)
                 for p in oidn.PREFILTERS}
        combined = rgb(_combined(parts)[..., 1:])
        distance = {p: float(np.abs(combined - image).max()) for p, image in again.items()}
        others = [distance[p] for p in oidn.PREFILTERS if p != prefilter]
        assert distance[prefilter] < 0.1 * min(others), (prefilter, distance)
    with pytest.raises(ValueError, match="prefilter"):
        oidn.denoise(noisy, prefilter='SMOOTH')


def test_the_guides_take_more_paths_at_edges_only_after_as_many_passes():
    """The add-on's guides: 16 paths a pixel, and where those disagree as many as the render's passes,
    up to denoising.VARYING_FEATURE_SAMPLES (a render of few passes is noisier than its guides)."""
    import adaptive_ppm_native as native
    from adaptive_ppm_addon import denoising
    from adaptive_ppm_native import scenes
    spec = scenes.cornell_box()
    renderer = native.Renderer(spec.native_scene(), spec.native_camera(32, 32),
                               native.Settings(photons_per_pass=1000, threads=0))

    def guides(varying):
        albedo, normal = np.zeros((32, 32, 3), np.float32), np.zeros((32, 32, 3), np.float32)
        renderer.denoising_features(albedo, normal, samples=denoising.FEATURE_SAMPLES, varying_samples=varying,
                                    bottom_up=True)
        return albedo, normal

    for passes, varying in ((3, 0), (40, 40), (denoising.VARYING_FEATURE_SAMPLES + 5,
                                                  denoising.VARYING_FEATURE_SAMPLES)):
        while renderer.passes < passes:
            renderer.run_pass()
        for ours, expected in zip(denoising.features(renderer), guides(varying)):
            np.testing.assert_array_equal(ours, expected)
    assert any((a != b).any() for a, b in zip(guides(40), guides(0)))  # the box has edges that vary


def test_denoised_image_is_closer_to_cycles_than_the_raw_one(startup_file, tmp_path):
    """Two passes of the default cube are noisy; the denoiser, fed our guides, must bring them
    nearer to a converged Cycles image of the same scene (a denoiser given wrong guides blurs
    edges and shifts regions, and loses this)."""
    scene = startup_file
    scene.render.resolution_x, scene.render.resolution_y = 128, 96
    scene.render.resolution_percentage = 100
    configure_reference_cycles(scene, 256, seed=1, bounces=8)
    reference = _combined(render_exr(scene, tmp_path / "cycles.exr", multilayer=True))[..., 1:]
    scene.render.engine = ENGINE_ID
    settings = scene.adaptive_ppm
    settings.passes, settings.photons_per_pass = 2, 20000
    settings.use_denoising = True
    scene.view_layers[0].adaptive_ppm.use_pass_denoising_data = True
    parts = render_exr(scene, tmp_path / "ours.exr", multilayer=True)
    raw, denoised = _channels(parts, "Noisy Image")[..., 1:], _combined(parts)[..., 1:]
    raw_error = np.sqrt(((raw - reference) ** 2).mean())
    denoised_error = np.sqrt(((denoised - reference) ** 2).mean())
    assert denoised_error < 0.7 * raw_error, (raw_error, denoised_error)


def _compositor_with_denoise(scene):
    """Render Layers -> Denoise (Image, Albedo, Normal from our passes) -> the compositor's output,
    as a Cycles user sets it up. Returns the Render Layers node."""
    tree, output = compositor(scene, "Denoise our passes")
    layers = tree.nodes.new("CompositorNodeRLayers")
    denoise = tree.nodes.new("CompositorNodeDenoise")
    tree.links.new(layers.outputs["Image"], denoise.inputs["Image"])
    tree.links.new(layers.outputs["Denoising Albedo"], denoise.inputs["Albedo"])
    tree.links.new(layers.outputs["Denoising Normal"], denoise.inputs["Normal"])
    tree.links.new(denoise.outputs["Image"], output.inputs[0])
    return layers


def test_compositor_denoise_node_reads_our_passes(startup_file, tmp_path):
    scene, settings = _quick_default_scene(startup_file)
    raw = _combined(render_exr(scene, tmp_path / "raw.exr", multilayer=True))
    scene.view_layers[0].adaptive_ppm.use_pass_denoising_data = True
    layers = _compositor_with_denoise(scene)
    assert layers.outputs["Denoising Albedo"].enabled and layers.outputs["Denoising Normal"].enabled
    composited = _channels(render_exr(scene, tmp_path / "composited.exr", multilayer=True), "Composite.Combined")
    assert (composited[..., 1:] != raw[..., 1:]).any(axis=-1).mean() > 0.5
    # The node read our guides: without them its image is another.
    tree = layers.id_data
    for link in [link for link in tree.links if link.to_socket.name in ("Albedo", "Normal")]:
        tree.links.remove(link)
    unguided = _channels(render_exr(scene, tmp_path / "unguided.exr", multilayer=True), "Composite.Combined")
    assert (unguided[..., 1:] != composited[..., 1:]).any(axis=-1).mean() > 0.5


def test_denoise_with_a_transparent_film_leaves_the_background_empty(startup_file, tmp_path):
    # Premultiplied RGBA: a pixel of alpha 0 has no colour, and the filter must not bleed any into it.
    scene, settings = _quick_default_scene(startup_file)
    scene.render.film_transparent = True
    settings.use_denoising = True
    image = _combined(render_exr(scene, tmp_path / "transparent.exr", multilayer=True))  # A, B, G, R
    assert engine.last_render_stats["denoised"] is True
    background = image[..., 0] == 0
    assert background.mean() > 0.5 and (image[background][:, 1:] == 0).all()
    assert (image[~background][:, 1:] > 0).any()
