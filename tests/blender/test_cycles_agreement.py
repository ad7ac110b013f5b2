"""If this fails, the exporter or the engine reads a Blender scene differently from Cycles
(a wrong light, camera or material convention): the same scene gives different wall brightness."""
import math

import bpy
import mathutils
import numpy as np
import pytest

from adaptive_ppm_addon import engine as ppm_engine
from conftest import build, patch, render_exr, rgba, scenes
from measure.cycles import configure_reference_cycles
from measure.user_scenes import diffuse_material

# Noise model of the comparison, per patch and colour channel:
#  Cycles (box filter 1 px, no denoising, no clamping): pixels are independent,
#    so the standard error of a patch mean is the pixel spread / sqrt(pixels),
#    the spread taken about a plane fitted to the patch so that the true
#    gradient across it does not count as noise.
#  Adaptive PPM: neighbouring pixels share photons, so the pixel spread says
#    little; instead SEEDS independent renders are made and the relative variance
#    of their patch means is pooled over all patches and channels
#    (SEEDS - 1 degrees of freedom each) for a stable estimate.
# The mean over seeds must agree with Cycles within Z standard errors of the
# difference. With about 15 comparisons per test, Z = 4.5 gives a false alarm
# rate below 1e-4 per test run, while a convention error (a factor pi, 2, 4, a
# missing cosine, the 16% of an ignored specular layer) is many errors away.
SEEDS = 4
Z = 4.5
BOUNCES = 32  # deep enough in both renderers that truncation is far below the noise


def _cycles(scene, samples):
    configure_reference_cycles(scene, samples, seed=1, bounces=BOUNCES)


def _standard_error_of_mean(pixels, half):
    """Standard error (3,) of the mean of independent pixels (n, 3) of a square patch,
    from their residuals about a fitted plane a + b x + c y."""
    offsets = np.arange(-half, half + 1)
    y, x = np.meshgrid(offsets, offsets, indexing="ij")
    design = np.stack([np.ones(x.size), x.ravel(), y.ravel()], axis=1)
    _, residual_sum, _, _ = np.linalg.lstsq(design, pixels, rcond=None)
    degrees_of_freedom = len(pixels) - design.shape[1]
    residual_sum = residual_sum if residual_sum.size else np.zeros(3)
    return np.sqrt(residual_sum / degrees_of_freedom / len(pixels))


def _patch_pixels(scene, image, world_point, half):
    return patch(scene, image, world_point, half)[:, :3]


def _pooled_error(means):
    """Standard error (patches, 3) of the mean over seeds of patch means (seeds, patches, 3), from their relative
    variance pooled over all patches and channels with signal (a stable estimate from few seeds)."""
    mean = means.mean(axis=0)
    lit = mean > 1e-3 * mean.max()
    relative_variance = (means.var(axis=0, ddof=1) / np.maximum(mean.astype(np.float64), 1e-30) ** 2)[lit].mean()
    return mean * math.sqrt(relative_variance / len(means))


def compare_with_cycles(scene, patches, half, cycles_samples, ppm_settings, tmp_path, cycles_seeds=1,
                        model_tolerance=1e-4):
    """Render the scene with Cycles and with SEEDS seeds of Adaptive PPM; assert every patch agrees.
    cycles_seeds > 1: Cycles' error from the spread of that many seeds' patch means (pooled as for Adaptive PPM)
    instead of the pixel spread about a plane, for patches whose true radiance is far from planar (a highlight).
    model_tolerance: the relative difference allowed on top of the noise (float32 rounding by default)."""
    scene.adaptive_ppm.max_bounces = BOUNCES
    for name, value in ppm_settings.items():
        setattr(scene.adaptive_ppm, name, value)
    ppm_means = []
    for seed in range(SEEDS):
        scene.adaptive_ppm.seed = seed
        image = rgba(render_exr(scene, tmp_path / f"ppm_{seed}.exr"))
        ppm_means.append([_patch_pixels(scene, image, p, half).mean(axis=0) for p in patches.values()])
    ppm_means = np.array(ppm_means)  # (seeds, patches, 3)

    engine = scene.render.engine
    cycles_means = []
    try:
        for seed in range(1, cycles_seeds + 1):
            _cycles(scene, cycles_samples)
            scene.cycles.seed = seed
            image = rgba(render_exr(scene, tmp_path / "cycles.exr"))
            cycles_pixels = [_patch_pixels(scene, image, p, half) for p in patches.values()]
            cycles_means.append([p.mean(axis=0) for p in cycles_pixels])
    finally:
        scene.render.engine = engine
    cycles_means = np.array(cycles_means)
    cycles_mean = cycles_means.mean(axis=0)
    if cycles_seeds > 1:
        cycles_error = _pooled_error(cycles_means)
    else:
        cycles_error = np.array([_standard_error_of_mean(p.astype(np.float64), half) for p in cycles_pixels])

    ppm_mean = ppm_means.mean(axis=0)
    lit = ppm_mean > 1e-3 * ppm_mean.max()  # channels with signal (e.g. not green on a red wall)
    ppm_error = _pooled_error(ppm_means)
    # Plus float32 rounding of both engines (1e-4 relative): with sampled direct light a sun or a point light
    # renders without noise in either, and a tolerance of 0 would fail on the last bit.
    tolerance = Z * np.hypot(cycles_error, ppm_error) + model_tolerance * np.abs(cycles_mean)
    # Channels without signal (below 1e-3 of the brightest) have their own, larger relative noise, which the
    # pooled estimate does not describe: they agree if both are that dark.
    tolerance = np.where(lit, tolerance, np.maximum(tolerance, 1e-3 * ppm_mean.max()))

    lines = [f"{name:>12}: cycles {c.round(4)} ppm {m.round(4)} tolerance {t.round(4)}"
             for name, c, m, t in zip(patches, cycles_mean, ppm_mean, tolerance)]
    report = "\n".join(lines)
    print(report)
    assert np.all(np.isfinite(ppm_means)) and np.all(ppm_means >= 0), report
    assert np.all(np.abs(ppm_mean - cycles_mean) <= tolerance), "patch means disagree:\n" + report
    # The test must be able to fail: its tolerance has to be well below the signal.
    assert np.all(tolerance[lit] < 0.1 * ppm_mean[lit]), "noise too large to test anything:\n" + report
    return report


# Points in the middle of each wall of the Cornell box, away from edges, the block and the light.
CORNELL_WALL_PATCHES = {
    "back wall": (0.0, 1.0, 1.35),
    "left wall": (-1.0, -0.2, 1.3),
    "right wall": (1.0, -0.2, 1.3),
    "floor": (-0.35, -0.45, 0.0),
    "ceiling": (0.55, -0.3, 2.0),
}


# The light-transport modes: sampled direct light with indirect light from the photons around each pixel
# or by final gathering, and photons alone.
TRANSPORTS = {"SAMPLED": dict(direct_light='SAMPLED'), "FINAL_GATHER": dict(indirect_light='FINAL_GATHER'),
              "PHOTONS": dict(direct_light='PHOTONS')}


@pytest.mark.parametrize("direct_light", list(TRANSPORTS))
def test_diffuse_cornell_box_walls_agree_with_cycles(empty_file, tmp_path, direct_light):
    spec = scenes.diffuse_variant(scenes.cornell_box(glass_sphere=False))
    scene = build(spec, 64, 64)
    # The red wall as a Principled BSDF with Specular IOR Level 0: exactly Lambert in Cycles too.
    red = bpy.data.materials["red"]
    tree = red.node_tree
    principled = tree.nodes.new('ShaderNodeBsdfPrincipled')
    principled.inputs["Base Color"].default_value = tuple(spec.materials[spec.material_index("red")].color) + (1.0,)
    principled.inputs["Specular IOR Level"].default_value = 0.0
    principled.inputs["Roughness"].default_value = 1.0
    tree.links.new(principled.outputs[0], tree.nodes["Material Output"].inputs["Surface"])
    compare_with_cycles(scene, CORNELL_WALL_PATCHES, half=3, cycles_samples=512,
                        ppm_settings=dict(passes=16, photons_per_pass=60000, threads=0, **TRANSPORTS[direct_light]),
                        tmp_path=tmp_path)


LIGHT_VARIANTS = {
    "point": ("POINT", {}),
    "point exposure, no normalize": ("POINT", {"exposure": 1.0, "normalize": False}),
    "point temperature": ("POINT", {"use_temperature": True, "temperature": 3500.0}),
    # A pure red light of half a watt: a colour channel of 0 and a strength below 1 are a light too.
    "point red, 0.5 W": ("POINT", {"color": (1.0, 0.0, 0.0), "energy": 0.5}),
    # A radius of 0.4 at height 1: soft falloff (Blender's default) and the sphere differ by 16%.
    "point radius, soft falloff": ("POINT", {"shadow_soft_size": 0.4, "use_soft_falloff": True}),
    "point radius, sphere": ("POINT", {"shadow_soft_size": 0.4, "use_soft_falloff": False}),
    "spot": ("SPOT", {}),
    "area square": ("AREA", {}),
    "area ellipse": ("AREA", {"shape": 'ELLIPSE', "size": 0.6, "size_y": 0.3}),
    "area rectangle": ("AREA", {"shape": 'RECTANGLE', "size": 0.6, "size_y": 0.3}),
    "area no normalize": ("AREA", {"normalize": False}),
    "sun": ("SUN", {}),
}


@pytest.mark.parametrize("variant", list(LIGHT_VARIANTS))
def test_each_light_type_agrees_with_cycles(empty_file, tmp_path, variant):
    kind, fields = LIGHT_VARIANTS[variant]
    spec = scenes.lit_plane(kind, energy=3.0 if kind == 'SUN' else 20.0, albedo=0.8)
    scene = build(spec, 32, 32)
    light = bpy.data.lights[0]
    for name, value in fields.items():
        setattr(light, name, value)
    patches = {"centre": (0.0, 0.0, 0.0), "off centre": (0.33, 0.25, 0.0), "corner": (-0.42, -0.42, 0.0)}
    compare_with_cycles(scene, patches, half=2, cycles_samples=256,
                        ppm_settings=dict(passes=8, photons_per_pass=40000, threads=0), tmp_path=tmp_path)


@pytest.mark.parametrize("direct_light", list(TRANSPORTS))
def test_a_light_without_cast_shadow_lights_what_stands_behind_an_occluder(empty_file, tmp_path, direct_light):
    # Cast Shadow off (the light's use_shadow): a 0.3 m square 10 cm below the point light hides most of the
    # plane from it (its shadow reaches 1.5 m from the centre); as in Cycles, the plane is lit as if the square
    # were not there, and the square's top too. The light samples trace no shadow ray; the photons' first
    # flight meets every surface on its line.
    scene = build(scenes.lit_plane('POINT', energy=20.0, albedo=0.8), 32, 32)
    bpy.ops.mesh.primitive_plane_add(size=0.3, location=(0.0, 0.0, 0.9))
    diffuse_material(bpy.context.active_object)
    bpy.data.lights[0].use_shadow = False
    patches = {"plane in the square's shadow": (0.38, 0.25, 0.0), "plane corner": (-0.42, -0.42, 0.0),
               "the square's top": (0.06, 0.06, 0.9)}
    compare_with_cycles(scene, patches, half=1, cycles_samples=256,
                        ppm_settings=dict(passes=8, photons_per_pass=40000, threads=0, **TRANSPORTS[direct_light]),
                        tmp_path=tmp_path)


AREA_WITHOUT_SHADOW = {
    # 0.5 m wide at 1 m: its light samples weigh 99% against the BSDF samples, as in Cycles.
    "small": dict(size=0.5, energy=20.0, occluder=0.6, cycles_mis=True),
    # 3 m wide at 1 m: BSDF samples would weigh a third. Cycles combines them by MIS here too, and those
    # stop at the square: it keeps part of the shadow (3.88 against 5.6-5.8 measured). We take such a light
    # by its light samples alone (nothing in the way, as with photons), so the reference is Cycles with the
    # light's MIS off, which does the same.
    "large": dict(size=3.0, energy=200.0, occluder=3.2, cycles_mis=False),
}


@pytest.mark.parametrize("direct_light", list(TRANSPORTS))
@pytest.mark.parametrize("light", list(AREA_WITHOUT_SHADOW))
def test_an_area_light_without_cast_shadow_lights_what_stands_behind_an_occluder(empty_file, tmp_path, light,
                                                                                 direct_light):
    # An area light, which light samples and BSDF samples both find: a square 5 cm below it hides the whole
    # plane from it; the camera looks at the plane from below the square.
    case = AREA_WITHOUT_SHADOW[light]
    scene = build(scenes.lit_plane('AREA', energy=case["energy"], albedo=0.8), 32, 32)
    area = bpy.data.lights[0]
    area.size = case["size"]
    area.use_shadow = False
    area.cycles.use_multiple_importance_sampling = case["cycles_mis"]
    bpy.ops.mesh.primitive_plane_add(size=case["occluder"], location=(0.0, 0.0, 0.95))
    diffuse_material(bpy.context.active_object)
    camera = scene.camera
    camera.location = (0.0, -1.6, 0.6)
    camera.rotation_euler = (mathutils.Vector((0.0, 0.2, 0.0)) - camera.location).to_track_quat('-Z', 'Y').to_euler()
    patches = {"centre": (0.0, 0.2, 0.0), "right": (0.3, 0.5, 0.0), "left": (-0.3, 0.0, 0.0)}
    compare_with_cycles(scene, patches, half=1, cycles_samples=512,
                        ppm_settings=dict(passes=32, photons_per_pass=60000, threads=0, **TRANSPORTS[direct_light]),
                        tmp_path=tmp_path)


CAMERA_VARIANTS = {
    "orthographic": {"type": 'ORTHO', "ortho_scale": 1.2},
    "shifted": {"shift_x": 0.08, "shift_y": -0.05},
    "vertical fit, wide image": {"sensor_fit": 'VERTICAL', "sensor_height": 30.0},
}


@pytest.mark.parametrize("variant", list(CAMERA_VARIANTS))
def test_camera_projections_agree_with_cycles(empty_file, tmp_path, variant):
    # Under a point light the plane's radiance changes across the view, so a patch placed
    # with Blender's own projection only agrees if both renderers project the same way.
    scene = build(scenes.lit_plane('POINT', energy=20.0, albedo=0.8), 40, 32)
    camera = scene.camera.data
    for name, value in CAMERA_VARIANTS[variant].items():
        setattr(camera, name, value)
    patches = {"centre": (0.0, 0.0, 0.0), "right": (0.3, 0.1, 0.0), "lower left": (-0.25, -0.2, 0.0)}
    compare_with_cycles(scene, patches, half=2, cycles_samples=256,
                        ppm_settings=dict(passes=8, photons_per_pass=40000, threads=0), tmp_path=tmp_path)


def _replace_surface(material, node_type, **inputs):
    """Plugs a new shader node of node_type, with the given input values, into the material's output."""
    tree = material.node_tree
    node = tree.nodes.new(node_type)
    for name, value in inputs.items():
        node.inputs[name].default_value = value
    tree.links.new(node.outputs[0], tree.nodes["Material Output"].inputs["Surface"])
    return node


GLOSSY_LIGHTS = {
    # A delta light: reached by light samples only (at the visible point, and where the camera path continues
    # through a sharp lobe). Its highlight on a lobe of roughness 0.05 is narrower than a pixel: not testable on
    # patches at this resolution, so from 0.2 on.
    "point": ('POINT', {}, (0.2, 0.5, 1.0)),
    # A sphere light (soft falloff off) and an area light: found by light and by BSDF samples, combined by MIS.
    "sphere light": ('POINT', {"shadow_soft_size": 0.25, "use_soft_falloff": False}, (0.05, 0.2, 0.5, 1.0)),
    "area": ('AREA', {}, (0.05, 0.2, 0.5, 1.0)),
}


@pytest.mark.parametrize("light,roughness", [(name, r) for name, (_, _, rs) in GLOSSY_LIGHTS.items() for r in rs])
def test_glossy_plane_agrees_with_cycles(empty_file, tmp_path, light, roughness):
    # A tinted Glossy BSDF (Multiscatter GGX, Blender's default) seen from above under one light. The highlight's
    # brightness and spread follow the lobe's shape, its compensation and the direct-light estimator. Cycles'
    # error from 4 seeds (a highlight is far from planar over a patch). Model tolerance 2e-3: Cycles reads its
    # albedo E from a 32 x 32 table, we integrate it (measure/cycles_albedo.py: they differ by up to 5e-4 in
    # albedo, more in the lobe's value at the peak). 64 passes: at a few passes the engine's sample pattern
    # leaves a common error in every seed on the sharp lobes' tails (measured: -0.7% at 4 passes, +0.2% at 16),
    # which the seeds' spread does not show.
    kind, fields, _ = GLOSSY_LIGHTS[light]
    spec = scenes.lit_plane(kind, energy=20.0, albedo=0.8)
    scene = build(spec, 32, 32)
    for name, value in fields.items():
        setattr(bpy.data.lights[0], name, value)
    _replace_surface(bpy.data.materials["plane"], 'ShaderNodeBsdfGlossy', Roughness=roughness,
                     Color=(0.8, 0.6, 0.4, 1.0))
    patches = {"centre": (0.0, 0.0, 0.0), "off centre": (0.12, 0.1, 0.0), "outer": (0.33, 0.25, 0.0)}
    compare_with_cycles(scene, patches, half=2, cycles_samples=256, cycles_seeds=4, model_tolerance=2e-3,
                        ppm_settings=dict(passes=64, photons_per_pass=5000, threads=0), tmp_path=tmp_path)


@pytest.mark.parametrize("roughness", [0.05, 0.2, 0.5, 1.0])
def test_principled_metal_agrees_with_cycles(empty_file, tmp_path, roughness):
    # The Principled BSDF with Metallic 1 (a copper colour, a blue-ish Specular Tint: the F82-tint Fresnel of
    # Cycles 4.x) under an area light: its Fresnel, compensation and MIS against Cycles. As the glossy plane.
    spec = scenes.lit_plane('AREA', energy=20.0, albedo=0.8)
    scene = build(spec, 32, 32)
    node = _replace_surface(bpy.data.materials["plane"], 'ShaderNodeBsdfPrincipled', Metallic=1.0,
                            Roughness=roughness)
    node.inputs["Base Color"].default_value = (0.95, 0.64, 0.54, 1.0)
    node.inputs["Specular Tint"].default_value = (0.5, 0.8, 1.0, 1.0)
    patches = {"centre": (0.0, 0.0, 0.0), "off centre": (0.12, 0.1, 0.0), "outer": (0.33, 0.25, 0.0)}
    compare_with_cycles(scene, patches, half=2, cycles_samples=256, cycles_seeds=4, model_tolerance=2e-3,
                        ppm_settings=dict(passes=64, photons_per_pass=5000, threads=0), tmp_path=tmp_path)


# The Principled BSDF's dielectric specular layered over its base (every new material in Blender), its
# metallic between 0 and 1, and Mix and Add shaders: on a lit plane against Cycles, as the glossy plane. The
# area light is found by light and BSDF samples (MIS); at roughness 0.05 the specular is continued through by
# the camera path while its base gathers, so both branches of the split BSDF are covered.
PRINCIPLED_CASES = {
    "default material": {},  # bpy.data.materials.new: Blender's own defaults, untouched
    "red, roughness 0.05": {"Base Color": (0.8, 0.2, 0.1, 1.0), "Roughness": 0.05},
    "red, roughness 0.2": {"Base Color": (0.8, 0.2, 0.1, 1.0), "Roughness": 0.2},
    "red, roughness 1, IOR 1.8, level 0.8": {"Base Color": (0.8, 0.2, 0.1, 1.0), "Roughness": 1.0, "IOR": 1.8,
                                             "Specular IOR Level": 0.8},
    "tinted specular": {"Base Color": (0.2, 0.3, 0.8, 1.0), "Roughness": 0.3, "Specular Tint": (1.0, 0.5, 0.2, 1.0)},
    "metallic 0.5": {"Base Color": (0.95, 0.64, 0.54, 1.0), "Metallic": 0.5, "Roughness": 0.35},
    # Blender 4.3+'s Diffuse Roughness: the base is Oren-Nayar under the specular layer.
    "diffuse roughness 1": {"Base Color": (0.8, 0.2, 0.1, 1.0), "Roughness": 0.4, "Diffuse Roughness": 1.0},
}


@pytest.mark.parametrize("case", list(PRINCIPLED_CASES))
def test_principled_dielectric_agrees_with_cycles(empty_file, tmp_path, case):
    spec = scenes.lit_plane('AREA', energy=20.0, albedo=0.8)
    scene = build(spec, 32, 32)
    default = bpy.data.materials.new("default")
    for obj in bpy.data.objects:
        if obj.type == 'MESH':
            obj.data.materials.clear()
            obj.data.materials.append(default)
    node = default.node_tree.nodes["Principled BSDF"]
    for name, value in PRINCIPLED_CASES[case].items():
        node.inputs[name].default_value = value
    patches = {"centre": (0.0, 0.0, 0.0), "off centre": (0.12, 0.1, 0.0), "outer": (0.33, 0.25, 0.0)}
    compare_with_cycles(scene, patches, half=2, cycles_samples=256, cycles_seeds=4, model_tolerance=2e-3,
                        ppm_settings=dict(passes=64, photons_per_pass=5000, threads=0), tmp_path=tmp_path)


@pytest.mark.parametrize("roughness", [0.5, 1.0])
@pytest.mark.parametrize("direct_light", ["SAMPLED", "PHOTONS"])
def test_rough_diffuse_agrees_with_cycles(empty_file, tmp_path, roughness, direct_light):
    # A Diffuse BSDF with Roughness (Cycles' Oren-Nayar; Lambert would be 4% brighter below the light at
    # roughness 1: f / colour 0.305 against 1 / pi) under an area light, its direct light sampled or gathered from photons (the BSDF then
    # evaluated between the view and each photon). Model tolerance 5e-4 relative: engine and Cycles differ by
    # at most 2e-4 in albedo (0.46 or more) in the furnace (measure/results/cycles_albedo_oren_nayar.jsonl).
    spec = scenes.lit_plane('AREA', energy=20.0, albedo=0.8)
    scene = build(spec, 32, 32)
    scene.adaptive_ppm.direct_light = direct_light
    _replace_surface(bpy.data.materials["plane"], 'ShaderNodeBsdfDiffuse', Roughness=roughness,
                     Color=(0.8, 0.6, 0.4, 1.0))
    patches = {"centre": (0.0, 0.0, 0.0), "off centre": (0.12, 0.1, 0.0), "outer": (0.33, 0.25, 0.0)}
    compare_with_cycles(scene, patches, half=2, cycles_samples=256, cycles_seeds=4, model_tolerance=5e-4,
                        ppm_settings=dict(passes=32, photons_per_pass=20000, threads=0), tmp_path=tmp_path)


def _mix_of(tree, kind, factor, first, second):
    mix = tree.nodes.new('ShaderNodeMixShader' if kind == 'MIX' else 'ShaderNodeAddShader')
    offset = 0
    if kind == 'MIX':
        mix.inputs["Fac"].default_value = factor
        offset = 1
    tree.links.new(first.outputs[0], mix.inputs[offset])
    tree.links.new(second.outputs[0], mix.inputs[offset + 1])
    tree.links.new(mix.outputs[0], tree.nodes["Material Output"].inputs["Surface"])


@pytest.mark.parametrize("kind", ['MIX', 'ADD'])
def test_mix_and_add_shaders_agree_with_cycles(empty_file, tmp_path, kind):
    # The back wall: a red Diffuse mixed with a Glossy of roughness 0.25 (Add: each at half strength).
    spec = scenes.lit_plane('AREA', energy=20.0, albedo=0.8)
    scene = build(spec, 32, 32)
    tree = bpy.data.materials["plane"].node_tree
    diffuse = tree.nodes.new('ShaderNodeBsdfDiffuse')
    glossy = tree.nodes.new('ShaderNodeBsdfGlossy')
    glossy.inputs["Roughness"].default_value = 0.25
    half = 0.5 if kind == 'ADD' else 1.0
    diffuse.inputs["Color"].default_value = (0.8 * half, 0.1 * half, 0.1 * half, 1.0)
    glossy.inputs["Color"].default_value = (0.9 * half, 0.9 * half, 0.9 * half, 1.0)
    _mix_of(tree, kind, 0.4, diffuse, glossy)
    patches = {"centre": (0.0, 0.0, 0.0), "off centre": (0.12, 0.1, 0.0), "outer": (0.33, 0.25, 0.0)}
    compare_with_cycles(scene, patches, half=2, cycles_samples=256, cycles_seeds=4, model_tolerance=2e-3,
                        ppm_settings=dict(passes=64, photons_per_pass=5000, threads=0), tmp_path=tmp_path)


def test_default_material_cornell_box_agrees_with_cycles(empty_file, tmp_path):
    # Every wall with Blender's default Principled BSDF in its own colour: the indirect light is gathered from
    # photons with the full BSDF (diffuse base and the specular of roughness 0.5) at each visible point.
    spec = scenes.diffuse_variant(scenes.cornell_box(glass_sphere=False))
    scene = build(spec, 64, 64)
    for material in bpy.data.materials:
        if material.node_tree is None or "Material Output" not in material.node_tree.nodes:
            continue
        output = material.node_tree.nodes["Material Output"]
        source = output.inputs["Surface"].links[0].from_node if output.inputs["Surface"].is_linked else None
        if source is None or source.type != 'BSDF_DIFFUSE':
            continue
        principled = material.node_tree.nodes.new('ShaderNodeBsdfPrincipled')
        principled.inputs["Base Color"].default_value = source.inputs["Color"].default_value
        material.node_tree.links.new(principled.outputs[0], output.inputs["Surface"])
    compare_with_cycles(scene, CORNELL_WALL_PATCHES, half=3, cycles_samples=512, model_tolerance=2e-3,
                        ppm_settings=dict(passes=16, photons_per_pass=60000, threads=0), tmp_path=tmp_path)


@pytest.mark.parametrize("roughness", [0.05, 0.2, 0.5, 1.0])
def test_principled_albedo_matches_cycles_in_a_furnace(empty_file, tmp_path, roughness):
    # A grey Principled BSDF (its default specular layer) on a sphere in a white world: Cycles shows its
    # directional albedo along rings of equal cosine (measure/cycles_albedo.py); the engine's BSDF, exported from
    # the same material, must reflect as much. 4.5 standard errors of both plus 2e-3: Cycles reads the layer's
    # albedo from 16^3 tables, the engine integrates it (measured: they differ by up to 1.5e-3,
    # measure/results/cycles_albedo_principled.jsonl; the ring is 0.04 of cosine wide).
    from measure.cycles_albedo import MUS, build_furnace, engine_principled_albedo, principled, render_cycles
    from adaptive_ppm_addon.export.material import export_material
    scene = build_furnace(lambda tree: principled(tree, roughness, (0.5, 0.5, 0.5)))
    image = render_cycles(scene, 256, tmp_path / "furnace.exr")
    exported = export_material(bpy.data.materials["m"])
    assert not exported.notes
    from measure.cycles_albedo import ring_means
    for mu, (cycles, cycles_error) in zip(MUS, ring_means(image, MUS)):
        ours, ours_error = engine_principled_albedo(exported, mu)
        tolerance = 4.5 * np.hypot(cycles_error, ours_error) + 2e-3
        assert np.all(np.abs(ours - cycles) <= tolerance), (mu, ours, cycles, tolerance)


# The faces of Blender's default cube the default camera sees: two lit by the point light, one in its shadow
# (lit by the grey world and nothing else: the face a light sample chosen by power left black with white dots).
DEFAULT_CUBE_PATCHES = {
    "top (+Z, lit)": (0.1, -0.1, 1.0),
    "front (+X, lit)": (1.0, 0.1, 0.2),
    "side (-Y, in shadow)": (0.2, -1.0, 0.1),
}


@pytest.mark.parametrize("direct_light", list(TRANSPORTS))
def test_blenders_default_scene_agrees_with_cycles(startup_file, tmp_path, direct_light):
    # The scene a new user renders first: the factory startup file (cube, 1000 W point light, grey world 0.05,
    # camera), the cube a plain Diffuse BSDF, at a small size.
    scene = startup_file
    scene.render.engine = 'ADAPTIVE_PPM'
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 96, 54, 100
    diffuse_material(bpy.data.objects["Cube"])  # as measure.user_scenes builds it
    compare_with_cycles(scene, DEFAULT_CUBE_PATCHES, half=3, cycles_samples=512,
                        ppm_settings=dict(passes=16, photons_per_pass=40000, threads=0, **TRANSPORTS[direct_light]),
                        tmp_path=tmp_path)
    # With direct light sampled, the lone cube leaves photons nothing to light: after 2 passes that gather none,
    # the engine traces a 64th of them, says so, and the image above still agrees with Cycles.
    stats = ppm_engine.last_render_stats
    if direct_light == "PHOTONS":
        assert stats["photons_last_pass"] == 40000 and stats["photons_used"] > 0, stats
    else:
        assert stats["photons_used"] == 0 and stats["photons_last_pass"] == 40000 // 64, stats
        assert stats["photons_emitted"] == 2 * 40000 + 14 * (40000 // 64), stats
        assert "| No photons gathered yet (625 a pass) |" in stats["progress_line"], stats["progress_line"]
