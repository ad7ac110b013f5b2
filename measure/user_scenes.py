"""The scenes users render, Adaptive PPM against Cycles at equal wall time, in one bpy process:
`.venv/bin/python -m measure.user_scenes [--seconds 5] [--width 480 --height 270] [--scenes ...]`.

Scenes (each built on Blender's factory startup file, as a new user finds it):
- default_diffuse: the default cube, point light and grey world, the cube a plain Diffuse BSDF;
- default_principled: the same with the cube's own Principled BSDF;
- spot_floor: a 40-degree spot 5 m over a 20 m floor, the factory world;
- many_lights: 64 small coloured point lights over a floor around the cube, the factory world;
- hdri: no light, the world an Environment Texture (a procedural sky with a sun, hdri_pixels), the
  default cube (Diffuse) and a Glossy sphere (roughness 0.2) on a floor;
- leaves: the default point light and world, no cube, eight leaves (planes whose RGBA image is cut out
  by a Mix Shader of a Transparent BSDF and a Principled BSDF, as Blender users set up foliage) over a
  floor.
Each in three modes: direct light only (max bounces 0 on both engines), full (Cycles 64 bounces of
every kind, ours 12, the add-on's default) and full_photons (the same, ours with direct light from
photons, the paper's pure photon mapping).

The reference is Cycles at --reference-samples spp, two seeds (their mean; the variance of that mean
is taken out of every RMSE: measure.metrics.rmse_net). Then, in the same process, Cycles with a
time limit of --seconds (sampling until it, adaptive sampling and denoising off) and Adaptive PPM
with the same time limit and its defaults (SAMPLED direct light, 100,000 photons a pass), both on
all cores. Printed per scene and mode: the wall seconds of each render call, passes or samples,
RMSE over the whole image, over the geometry (pixels where the reference is not the world; for
hdri, where a 1-sample Cycles render with a transparent film is opaque) and without the reference's
highlights (metrics.without_highlights: the sun on hdri's sphere),
the fraction of lit pixels that are near-black (below a tenth of the reference; lit: above a
tenth of the reference's 99th percentile), and our photon use (photons with a deposit a visible
point gathered, per photon emitted). The load average is printed before and after. Images go to
--out (EXR, and PNG strips for the README: reference, Cycles, ours, sRGB).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

import bpy  # first: before anything that loads native libraries
import numpy as np

from . import metrics
from .cycles import configure_reference_cycles
from .imageio import read_exr, write_exr
from .machine_load import load_average

SCENES = ("default_diffuse", "default_principled", "spot_floor", "many_lights", "hdri", "leaves")
MODES = ("direct", "full", "full_photons")


def factory_scene():
    bpy.ops.wm.read_factory_settings(use_empty=False)
    import adaptive_ppm_addon
    from adaptive_ppm_addon import engine
    if not getattr(engine.AdaptivePPMRenderEngine, "is_registered", False):
        adaptive_ppm_addon.register()
    return bpy.context.scene


def diffuse_material(obj, color=(0.8, 0.8, 0.8, 1.0)):
    material = bpy.data.materials.new("Diffuse")
    material.use_nodes = True
    tree = material.node_tree
    tree.nodes.clear()
    diffuse = tree.nodes.new("ShaderNodeBsdfDiffuse")
    diffuse.inputs["Color"].default_value = color
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    tree.links.new(diffuse.outputs["BSDF"], output.inputs["Surface"])
    obj.data.materials.clear()
    obj.data.materials.append(material)


def add_floor(size):
    bpy.ops.mesh.primitive_plane_add(size=size, location=(0, 0, -1))
    floor = bpy.context.active_object
    diffuse_material(floor)
    return floor


def hdri_pixels(width=512):
    """(width / 2, width, 3) float RGB, row 0 at the bottom: an equirectangular sky (this machine has no
    HDRI files) with a sun 1.5 degrees in radius at 35 degrees of elevation, 60 degrees from +X towards
    +Y, whose irradiance on a surface facing it (10) is about six times the sky's on the ground (1.7);
    a blue gradient from the horizon up, a dark brown ground below."""
    height = width // 2
    v = (np.arange(height) + 0.5) / height
    u = (np.arange(width) + 0.5) / width
    elevation = (v - 0.5) * math.pi
    azimuth = (0.5 - u) * 2 * math.pi  # Cycles' equirectangular u, from the direction's atan2(y, x)
    up = np.clip(np.sin(elevation), 0, 1)[:, None, None]
    sky = (1 - up) * np.array([0.75, 0.85, 1.0]) + up * np.array([0.2, 0.35, 0.8])
    pixels = np.broadcast_to(sky * 0.55, (height, width, 3)).copy()
    pixels[elevation < 0] = (0.12, 0.10, 0.08)
    sun_elevation, sun_azimuth, sun_radius = math.radians(35), math.radians(60), math.radians(1.5)
    e, a = np.meshgrid(elevation, azimuth, indexing="ij")
    cos_angle = (np.sin(e) * math.sin(sun_elevation)
                 + np.cos(e) * math.cos(sun_elevation) * np.cos(a - sun_azimuth))
    pixels[cos_angle > math.cos(sun_radius)] = np.array([1.0, 0.95, 0.85]) * 10.0 / (math.pi * sun_radius ** 2)
    return pixels


def leaf_material(texels=64):
    """A foliage material: an RGBA image (a green leaf shape, clear around it), its Alpha the factor of a Mix
    Shader of a Transparent BSDF and a Principled BSDF whose Base Color is the image."""
    v, u = (np.mgrid[0:texels, 0:texels] + 0.5) / texels - 0.5
    # a leaf: an ellipse pinched at both tips, with a clear vein gap down the middle
    inside = (u / 0.48) ** 2 + (v / (0.26 * (1.0 - (2 * u) ** 2) + 0.02)) ** 2 < 1.0
    alpha = (inside & (np.abs(v) > 0.012)).astype(np.float32)
    colour = np.stack([0.12 + 0.1 * v, 0.45 + 0.3 * u, 0.08 + 0 * u], axis=-1)
    image = bpy.data.images.new("leaf", texels, texels, alpha=True)
    image.pixels.foreach_set(np.concatenate([colour, alpha[..., None]], axis=2).astype(np.float32).ravel())
    image.pack()
    material = bpy.data.materials.new("Leaf")
    material.use_nodes = True
    tree = material.node_tree
    tree.nodes.clear()
    texture = tree.nodes.new("ShaderNodeTexImage")
    texture.image = image
    principled = tree.nodes.new("ShaderNodeBsdfPrincipled")
    tree.links.new(texture.outputs["Color"], principled.inputs["Base Color"])
    mix = tree.nodes.new("ShaderNodeMixShader")
    tree.links.new(texture.outputs["Alpha"], mix.inputs["Fac"])
    tree.links.new(tree.nodes.new("ShaderNodeBsdfTransparent").outputs[0], mix.inputs[1])
    tree.links.new(principled.outputs[0], mix.inputs[2])
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    tree.links.new(mix.outputs[0], output.inputs["Surface"])
    return material


def hdri_world(scene, pixels):
    """The scene's world: a Background whose Color is an Environment Texture of `pixels` (an image
    in memory, linear float)."""
    height, width = pixels.shape[:2]
    image = bpy.data.images.new("procedural sky", width, height, alpha=False, float_buffer=True)
    image.pixels.foreach_set(np.concatenate([pixels, np.ones((height, width, 1))], axis=2).astype(np.float32).ravel())
    world = scene.world
    tree = world.node_tree
    texture = tree.nodes.new("ShaderNodeTexEnvironment")
    texture.image = image
    tree.links.new(texture.outputs["Color"], tree.nodes["Background"].inputs["Color"])
    tree.nodes["Background"].inputs["Strength"].default_value = 1.0


def build(name):
    scene = factory_scene()
    if name == "default_diffuse":
        diffuse_material(bpy.data.objects["Cube"])
    elif name == "spot_floor":
        bpy.data.objects.remove(bpy.data.objects["Cube"])
        add_floor(20)
        light = bpy.data.objects["Light"]
        light.data.type = "SPOT"
        light.data.spot_size = math.radians(40)
        light.location = (0, 0, 4)
        light.rotation_euler = (0, 0, 0)
    elif name == "many_lights":
        add_floor(20)
        bpy.data.objects.remove(bpy.data.objects["Light"])
        rng = np.random.default_rng(64)
        for i in range(64):
            data = bpy.data.lights.new(f"Point {i}", "POINT")
            data.energy = 40.0
            data.color = tuple(rng.uniform(0.2, 1.0, 3))
            data.shadow_soft_size = 0.05
            light = bpy.data.objects.new(f"Point {i}", data)
            angle, radius = rng.uniform(0, 2 * math.pi), rng.uniform(1.6, 6.0)
            light.location = (radius * math.cos(angle), radius * math.sin(angle), rng.uniform(-0.7, 2.0))
            scene.collection.objects.link(light)
    elif name == "hdri":
        bpy.data.objects.remove(bpy.data.objects["Light"])
        diffuse_material(bpy.data.objects["Cube"])
        add_floor(20)
        bpy.ops.mesh.primitive_uv_sphere_add(radius=0.8, location=(2.2, 1.2, -0.2), segments=64, ring_count=32)
        sphere = bpy.context.active_object
        bpy.ops.object.shade_smooth()
        diffuse_material(sphere)
        tree = sphere.data.materials[0].node_tree
        glossy = tree.nodes.new("ShaderNodeBsdfGlossy")
        glossy.inputs["Roughness"].default_value = 0.2
        tree.links.new(glossy.outputs["BSDF"], tree.nodes["Material Output"].inputs["Surface"])
        hdri_world(scene, hdri_pixels())
    elif name == "leaves":
        bpy.data.objects.remove(bpy.data.objects["Cube"])
        add_floor(20)
        material = leaf_material()
        rng = np.random.default_rng(8)
        for i in range(8):
            bpy.ops.mesh.primitive_plane_add(size=1.6, location=(rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5),
                                                                 rng.uniform(0.0, 1.5)),
                                             rotation=tuple(rng.uniform(-0.6, 0.6, 2)) + (rng.uniform(0, math.pi),))
            bpy.context.active_object.data.materials.append(material)
    elif name != "default_principled":
        raise ValueError(name)
    return scene


def geometry_mask(name, width, height, path):
    """(height, width) bool: where a camera ray meets geometry, from a 1-sample Cycles render with a
    transparent film (its alpha)."""
    scene = build(name)
    set_output(scene, width, height, path)
    configure_reference_cycles(scene, 1, 0, 0)
    scene.render.film_transparent = True
    path = Path(path)
    if path.exists():
        path.unlink()
    bpy.ops.render.render(write_still=True, scene=scene.name)
    return read_exr(path)[:, :, 3] > 0.5


def set_output(scene, width, height, path):
    r = scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = width, height, 100
    r.film_transparent = False
    r.filepath = str(path)
    r.use_file_extension = False
    r.image_settings.file_format = "OPEN_EXR"
    r.image_settings.color_depth = "32"
    r.image_settings.color_mode = "RGBA"


def render(scene, path):
    path = Path(path)
    if path.exists():
        path.unlink()
    start = time.perf_counter()
    bpy.ops.render.render(write_still=True, scene=scene.name)
    seconds = time.perf_counter() - start
    return read_exr(path)[:, :, :3].astype(np.float64), seconds


def cycles(name, mode, width, height, path, samples, seed, time_limit=0.0):
    scene = build(name)
    set_output(scene, width, height, path)
    configure_reference_cycles(scene, samples, seed, 0 if mode == "direct" else 64)
    scene.cycles.time_limit = time_limit
    for obj in scene.objects:  # as our engine: lights are not seen by camera rays
        if obj.type == "LIGHT":
            obj.visible_camera = False
    return render(scene, path)


def ours(name, mode, width, height, path, seconds):
    from adaptive_ppm_addon import engine
    scene = build(name)
    set_output(scene, width, height, path)
    scene.render.engine = engine.ENGINE_ID
    s = scene.adaptive_ppm
    s.passes = 0
    s.time_limit = seconds
    if mode == "direct":
        s.max_bounces = 0
    if mode == "full_photons":
        s.direct_light = "PHOTONS"
    image, wall = render(scene, path)
    return image, wall, dict(engine.last_render_stats)


def to_png(path, images, white):
    import OpenImageIO as oiio
    strip = np.concatenate(images, axis=1) / white
    strip = np.where(strip <= 0.0031308, 12.92 * strip, 1.055 * np.power(np.clip(strip, 0.0031308, None), 1 / 2.4) - 0.055)
    strip = (np.clip(strip, 0, 1) * 255 + 0.5).astype(np.uint8)
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(strip.shape[1], strip.shape[0], 3, "uint8"))
    out.write_image(strip)
    out.close()


def luminance(x):
    return x @ np.array([0.2126, 0.7152, 0.0722])


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", nargs="+", choices=SCENES, default=list(SCENES))
    p.add_argument("--modes", nargs="+", choices=MODES, default=list(MODES))
    p.add_argument("--seconds", type=float, default=5.0)
    p.add_argument("--width", type=int, default=480)
    p.add_argument("--height", type=int, default=270)
    p.add_argument("--reference-samples", type=int, default=1024)
    p.add_argument("--out", type=Path, default=Path("out/user_scenes"))
    a = p.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    print(f"load average before: {load_average()} ({os.cpu_count()} cores)")
    rows = []
    for name in a.scenes:
        for mode in a.modes:
            tag = f"{name}_{mode}"
            refs = []
            reference_tag = f"{name}_{'direct' if mode == 'direct' else 'full'}"  # full_photons: the full reference
            for seed in (0, 1):
                ref_path = a.out / f"{reference_tag}_reference_{a.reference_samples}spp_seed{seed}.exr"
                if ref_path.exists():  # a reference is reused: it depends only on Cycles and the scene
                    refs.append(read_exr(ref_path)[:, :, :3].astype(np.float64))
                else:
                    refs.append(cycles(name, "direct" if mode == "direct" else "full", a.width, a.height, ref_path,
                                       a.reference_samples, seed)[0])
            ref = (refs[0] + refs[1]) / 2
            ref_var = metrics.pair_noise_variance(refs[0], refs[1])
            cy, cy_wall = cycles(name, mode, a.width, a.height, a.out / f"{tag}_cycles.exr", 1 << 20, 7, a.seconds)
            us, us_wall, stats = ours(name, mode, a.width, a.height, a.out / f"{tag}_ours.exr", a.seconds)
            if "error" in stats:
                raise SystemExit(f"{tag}: {stats['error']}")
            whole = np.ones(ref.shape[:2], bool)
            if name == "hdri":
                geometry = geometry_mask(name, a.width, a.height, a.out / f"{name}_mask.exr")
            else:
                world = bpy.context.scene.world.node_tree.nodes["Background"].inputs["Color"].default_value[:3]
                geometry = np.any(np.abs(ref - np.asarray(world)) > 1e-3, axis=2)
            lum = luminance(ref)
            lit = lum > 0.1 * np.percentile(lum[geometry], 99) if geometry.any() else whole
            row = dict(scene=name, mode=mode, cycles_wall=cy_wall, ours_wall=us_wall, passes=stats.get("passes"),
                       photon_use=stats.get("photon_use"))
            calm = metrics.without_highlights(ref)
            for label, image in (("cycles", cy), ("ours", us)):
                row[f"{label}_rmse"] = metrics.rmse_net(image, ref, ref_var, whole)
                row[f"{label}_rmse_geometry"] = metrics.rmse_net(image, ref, ref_var, geometry)
                row[f"{label}_rmse_no_highlights"] = metrics.rmse_net(image, ref, ref_var, calm)
                row[f"{label}_black"] = float(np.mean(luminance(image)[lit] < 0.1 * lum[lit]))
            row["ratio"] = row["ours_rmse"] / row["cycles_rmse"] if row["cycles_rmse"] > 0 else float("nan")
            rows.append(row)
            white = max(np.percentile(lum, 99.5), 1e-6)
            to_png(a.out / f"{tag}.png", [ref, cy, us], white)
            print(f"{tag}: Cycles {cy_wall:.1f} s, ours {us_wall:.1f} s ({row['passes']} passes), "
                  f"RMSE whole Cycles {row['cycles_rmse']:.3g} ours {row['ours_rmse']:.3g} "
                  f"(ours/Cycles {row['ratio']:.2f}), geometry Cycles {row['cycles_rmse_geometry']:.3g} "
                  f"ours {row['ours_rmse_geometry']:.3g}, without the highlights ({int((~calm).sum())} pixels) "
                  f"Cycles {row['cycles_rmse_no_highlights']:.3g} ours {row['ours_rmse_no_highlights']:.3g}, near-black lit pixels Cycles {row['cycles_black']:.2%} "
                  f"ours {row['ours_black']:.2%}, photon use {row['photon_use'] or 0:.1%}", flush=True)
    print(f"load average after: {load_average()}")
    (a.out / "summary.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
