"""Directional albedo of Cycles' BSDFs, measured in a white furnace.

A smooth unit sphere under a uniform white world (radiance 1), seen by an
orthographic camera from +Z: a convex surface reflects only the world, so a
pixel at distance rho from the sphere's centre (in radii) shows the BSDF's
directional albedo at mu = sqrt(1 - rho^2). Cycles as in measure/cycles.py
(box filter, no denoising, no clamping). Prints one JSON line per material and
mu, and `engine_albedo` the same quantity from the engine's own sampler.

    .venv/bin/python -m measure.cycles_albedo [--samples 256]
"""
from __future__ import annotations

import argparse
import json
import math
import tempfile
from pathlib import Path

import numpy as np

RES = 96
ORTHO_SCALE = 2.2
MUS = (1.0, 0.7, 0.4)


def glossy(tree, roughness, color):
    node = tree.nodes.new('ShaderNodeBsdfGlossy')
    node.distribution = 'MULTI_GGX'
    node.inputs["Roughness"].default_value = roughness
    node.inputs["Color"].default_value = (*color, 1.0)
    return node


def rough_diffuse(tree, roughness, color):
    node = tree.nodes.new('ShaderNodeBsdfDiffuse')
    node.inputs["Roughness"].default_value = roughness
    node.inputs["Color"].default_value = (*color, 1.0)
    return node


def build_furnace(material_setup):
    import bpy
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    world = bpy.data.worlds.new("white")
    if bpy.app.version < (5, 0, 0):  # always true from 5.0, where reading it is deprecated
        world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (1, 1, 1, 1)
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 1.0
    scene.world = world
    bpy.ops.mesh.primitive_uv_sphere_add(segments=256, ring_count=128, radius=1.0)
    sphere = bpy.context.active_object
    bpy.ops.object.shade_smooth()
    material = bpy.data.materials.new("m")
    if bpy.app.version < (5, 0, 0):
        material.use_nodes = True
    tree = material.node_tree
    for node in list(tree.nodes):
        if node.type != 'OUTPUT_MATERIAL':
            tree.nodes.remove(node)
    shader = material_setup(tree)
    tree.links.new(shader.outputs[0], tree.nodes["Material Output"].inputs["Surface"])
    sphere.data.materials.append(material)
    camera_data = bpy.data.cameras.new("cam")
    camera_data.type = 'ORTHO'
    camera_data.ortho_scale = ORTHO_SCALE
    camera = bpy.data.objects.new("cam", camera_data)
    camera.location = (0, 0, 5)
    scene.collection.objects.link(camera)
    scene.camera = camera
    r = scene.render
    r.resolution_x = r.resolution_y = RES
    r.resolution_percentage = 100
    r.image_settings.file_format = 'OPEN_EXR'
    r.image_settings.color_depth = '32'
    return scene


def metal(tree, roughness, color, tint):
    node = tree.nodes.new('ShaderNodeBsdfPrincipled')
    node.inputs["Base Color"].default_value = (*color, 1.0)
    node.inputs["Metallic"].default_value = 1.0
    node.inputs["Roughness"].default_value = roughness
    node.inputs["Specular Tint"].default_value = (*tint, 1.0)
    return node


def ring_means(image, mus, width=0.02):
    """Mean and standard error of pixels whose mu lies within `width` of each mu."""
    centers = (np.arange(RES) + 0.5) / RES * ORTHO_SCALE - ORTHO_SCALE / 2
    y, x = np.meshgrid(centers, centers, indexing="ij")
    mu = np.sqrt(np.clip(1 - (x * x + y * y), 0, None))
    inside = x * x + y * y < 0.98
    out = []
    for m in mus:
        sel = inside & (np.abs(mu - m) < width if m < 1 else mu > 1 - 0.005)
        pixels = image[sel]
        out.append((pixels.mean(axis=0), pixels.std(axis=0, ddof=1) / math.sqrt(len(pixels))))
    return out


def render_cycles(scene, samples, path):
    import bpy
    from measure.cycles import configure_reference_cycles
    from measure.imageio import read_exr
    configure_reference_cycles(scene, samples, seed=1, bounces=16)
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    return read_exr(path)[..., :3]


def principled(tree, roughness, base):
    node = tree.nodes.new('ShaderNodeBsdfPrincipled')
    node.inputs["Base Color"].default_value = (*base, 1.0)
    node.inputs["Roughness"].default_value = roughness
    node.inputs["IOR"].default_value = 1.5
    return node


def sampled_albedo(lobes, mu, count=200000):
    """The mean sample weight of a BSDF (lobe rows, ppm.records("lobe", ...)) viewed at cosine mu, and its standard error."""
    import adaptive_ppm_native as ppm
    _, weights, _ = ppm.testing.bsdf_sample(lobes, (math.sqrt(1 - mu * mu), 0.0, mu), count, seed=5)
    weights = weights.astype(np.float64)  # numpy sums float32 columns without pairwise summation: ~1e-3 off at 2e5
    return weights.mean(axis=0), weights.std(axis=0) / math.sqrt(count)


def engine_principled_albedo(material, mu, count=200000):
    """The exported material's BSDF albedo at mu, from the engine's own sampler."""
    import adaptive_ppm_native as ppm
    rows = [dict(kind=getattr(ppm, "LOBE_" + lobe.kind), weight=lobe.weight, color=lobe.color, tint=lobe.tint,
                 roughness=lobe.roughness, ior=lobe.ior, layer=lobe.layer) for lobe in material.lobes]
    return sampled_albedo(ppm.records("lobe", rows), mu, count)


def engine_albedo(roughness, color, mu, count=200000, f82_tint=None):
    """The Glossy BSDF's (or, with f82_tint, the Principled metal's) albedo at mu, from the engine's sampler."""
    import adaptive_ppm_native as ppm
    lobe = dict(kind=ppm.LOBE_GLOSSY if f82_tint is None else ppm.LOBE_METAL, color=color, roughness=roughness)
    if f82_tint is not None:
        lobe["tint"] = f82_tint
    return sampled_albedo(ppm.records("lobe", [lobe]), mu, count)[0]


def rounded(v):
    return [round(float(x), 4) for x in np.atleast_1d(v)]


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--samples", type=int, default=256)
    parser.add_argument("--models", nargs="+", default=["glossy", "metal", "principled", "oren_nayar"])
    args = parser.parse_args()
    import bpy  # noqa: F401  (before the native module)
    with tempfile.TemporaryDirectory() as tmp:
        for roughness in (0.05, 0.2, 0.5, 1.0):
            if "metal" not in args.models:
                break
            for tint in ((1.0, 1.0, 1.0), (0.5, 0.8, 1.0)):
                color = (0.95, 0.64, 0.54)  # copper-like F0
                scene = build_furnace(lambda tree: metal(tree, roughness, color, tint))
                image = render_cycles(scene, args.samples, Path(tmp) / "c.exr")
                for m, (mean, error) in zip(MUS, ring_means(image, MUS)):
                    print(json.dumps(dict(model="metal", roughness=roughness, f0=color, tint=tint, mu=m,
                                          cycles=rounded(mean), cycles_error=rounded(error),
                                          engine=rounded(engine_albedo(roughness, color, m, f82_tint=tint)))),
                          flush=True)
        for roughness in (0.05, 0.2, 0.5, 1.0):
            if "principled" not in args.models:
                break
            from adaptive_ppm_addon.export.material import export_material
            for grey in (1.0, 0.5):
                base = (grey, grey, grey)
                scene = build_furnace(lambda tree: principled(tree, roughness, base))
                image = render_cycles(scene, args.samples, Path(tmp) / "c.exr")
                exported = export_material(bpy.data.materials["m"])
                for m, (mean, error) in zip(MUS, ring_means(image, MUS)):
                    ours, ours_error = engine_principled_albedo(exported, m)
                    print(json.dumps(dict(model="principled", roughness=roughness, base=grey, mu=m,
                                          cycles=rounded(mean[0]), cycles_error=rounded(error[0]),
                                          engine=rounded(ours[0]), engine_error=rounded(ours_error[0]))), flush=True)
        # Grey lobes of one kind: the Glossy BSDF and the rough Diffuse BSDF (Oren-Nayar).
        import adaptive_ppm_native as ppm
        for model, node_of, kind in (("glossy", glossy, ppm.LOBE_GLOSSY),
                                     ("oren_nayar", rough_diffuse, ppm.LOBE_DIFFUSE)):
            if model not in args.models:
                continue
            for roughness in (0.05, 0.2, 0.5, 1.0):
                for grey in (1.0, 0.5):
                    color = (grey, grey, grey)
                    scene = build_furnace(lambda tree: node_of(tree, roughness, color))
                    image = render_cycles(scene, args.samples, Path(tmp) / "c.exr")
                    lobes = ppm.records("lobe", [dict(kind=kind, color=color, roughness=roughness)])
                    for m, (mean, error) in zip(MUS, ring_means(image, MUS)):
                        ours, ours_error = sampled_albedo(lobes, m)
                        print(json.dumps(dict(model=model, roughness=roughness, color=grey, mu=m,
                                              cycles=rounded(mean[0]), cycles_error=rounded(error[0]),
                                              engine=rounded(ours[0]), engine_error=rounded(ours_error[0]))),
                              flush=True)

if __name__ == "__main__":
    main()
