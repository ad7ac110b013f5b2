"""The materials of an ordinary room against Cycles, block by block:
`python -m measure.materials_room [--passes 64] [--cycles-samples 1024]`.

A small closed room as a new user builds it: a floor with a checker Image
Texture (packed, sRGB), a sphere with Blender's default material untouched,
a rough copper cube (Principled, Metallic 1, Roughness 0.3), a back wall that
mixes a red Diffuse with a Glossy of roughness 0.25, grey walls and ceiling
(the default material in grey), an area light under the ceiling. Both engines
render it at 128x128 in this process: ours with `--seeds` seeds, Cycles with
two (box filter, no denoising, as measure.cycles). The image is cut into 8x8
blocks; a block agrees when its mean differs from Cycles' by at most 3% plus
three standard errors of the difference (from the seeds' spread). Prints the
share of agreeing blocks overall and per material, and the approximation
notes the export made; writes measure/results/128/materials_room.json.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

SIZE = 128
BLOCK = 8


def _material(name, build):
    import bpy
    material = bpy.data.materials.new(name)
    if build is not None:
        build(material.node_tree)
    return material


def _surface(tree, node):
    tree.links.new(node.outputs[0], tree.nodes["Material Output"].inputs["Surface"])


def _checker_image():
    import bpy
    n, squares = 64, 8
    y, x = np.mgrid[0:n, 0:n]
    even = ((x * squares // n + y * squares // n) % 2 == 0)[..., None]
    rgb = np.where(even, np.array([0.9, 0.85, 0.7]), np.array([0.15, 0.2, 0.35]))
    image = bpy.data.images.new("checker", n, n, alpha=False)
    image.pixels.foreach_set(np.concatenate([rgb, np.ones((n, n, 1))], axis=2).astype(np.float32).ravel())
    image.pack()
    return image


def build_room(size=SIZE):
    """The room in a fresh bpy scene, rendering at size x size."""
    import bpy
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene

    def add(obj_op, name, material, **kwargs):
        obj_op(**kwargs)
        obj = bpy.context.active_object
        obj.name = name
        obj.data.materials.append(material)
        return obj

    def floor_material(tree):
        principled = tree.nodes["Principled BSDF"]
        texture = tree.nodes.new('ShaderNodeTexImage')
        texture.image = _checker_image()
        texture.interpolation = 'Closest'
        tree.links.new(texture.outputs["Color"], principled.inputs["Base Color"])

    def copper(tree):
        principled = tree.nodes["Principled BSDF"]
        principled.inputs["Base Color"].default_value = (0.95, 0.64, 0.54, 1.0)
        principled.inputs["Metallic"].default_value = 1.0
        principled.inputs["Roughness"].default_value = 0.3

    def mixed_wall(tree):
        mix = tree.nodes.new('ShaderNodeMixShader')
        mix.inputs["Fac"].default_value = 0.5
        diffuse = tree.nodes.new('ShaderNodeBsdfDiffuse')
        diffuse.inputs["Color"].default_value = (0.7, 0.08, 0.06, 1.0)
        glossy = tree.nodes.new('ShaderNodeBsdfGlossy')
        glossy.inputs["Roughness"].default_value = 0.25
        tree.links.new(diffuse.outputs[0], mix.inputs[1])
        tree.links.new(glossy.outputs[0], mix.inputs[2])
        _surface(tree, mix)

    def grey(tree):
        tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.6, 0.6, 0.6, 1.0)

    materials = {"floor": _material("floor", floor_material), "default": _material("default", None),
                 "copper": _material("copper", copper), "back wall": _material("back wall", mixed_wall),
                 "walls": _material("walls", grey)}
    plane = bpy.ops.mesh.primitive_plane_add
    add(plane, "floor", materials["floor"], size=4.0)
    bpy.ops.object.mode_set(mode='OBJECT')
    add(plane, "back wall", materials["back wall"], size=4.0, location=(0, 2, 2), rotation=(math.pi / 2, 0, 0))
    add(plane, "left wall", materials["walls"], size=4.0, location=(-2, 0, 2), rotation=(0, math.pi / 2, 0))
    add(plane, "right wall", materials["walls"], size=4.0, location=(2, 0, 2), rotation=(0, -math.pi / 2, 0))
    add(plane, "ceiling", materials["walls"], size=4.0, location=(0, 0, 4), rotation=(math.pi, 0, 0))
    sphere = add(bpy.ops.mesh.primitive_uv_sphere_add, "sphere", materials["default"], radius=0.6,
                 location=(-0.7, 0.3, 0.6), segments=64, ring_count=32)
    bpy.ops.object.shade_smooth()
    add(bpy.ops.mesh.primitive_cube_add, "cube", materials["copper"], size=0.9, location=(0.8, 0.5, 0.45),
        rotation=(0, 0, 0.5))
    light = bpy.data.lights.new("light", 'AREA')
    light.energy = 300.0
    light.size = 1.0
    light_object = bpy.data.objects.new("light", light)
    light_object.location = (0, 0, 3.9)
    scene.collection.objects.link(light_object)
    camera = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    camera.location = (0, -5.5, 2.0)
    camera.rotation_euler = (math.radians(85), 0, 0)
    camera.data.lens = 30
    scene.collection.objects.link(camera)
    scene.camera = camera
    scene.world = None
    assert sphere.name
    r = scene.render
    r.resolution_x = r.resolution_y = size
    r.resolution_percentage = 100
    r.image_settings.file_format = 'OPEN_EXR'
    r.image_settings.color_depth = '32'
    r.use_file_extension = False
    return scene


def _render(scene, path):
    import bpy
    from measure.imageio import read_exr
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    return read_exr(path)[..., :3].astype(np.float64)


def _object_index(scene, size=SIZE):
    """Per pixel, the name of the object the centre ray hits first (None: nothing)."""
    import bpy
    from mathutils import Vector
    from bpy_extras.object_utils import world_to_camera_view  # noqa: F401  (bpy_extras is part of bpy)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    camera = scene.camera
    frame = [camera.matrix_world @ v for v in camera.data.view_frame(scene=scene)]
    origin = camera.matrix_world.translation
    names = np.empty((size, size), dtype=object)
    # view_frame corners: top right, bottom right, bottom left, top left.
    top_left, top_right, bottom_left = frame[3], frame[0], frame[2]
    for row in range(size):
        for column in range(size):
            u, v = (column + 0.5) / size, (row + 0.5) / size
            target = top_left + (top_right - top_left) * u + (bottom_left - top_left) * v
            hit, _, _, _, obj, _ = scene.ray_cast(depsgraph, origin, Vector(target - origin).normalized())
            names[row, column] = obj.name if hit else None
    return names


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--passes", type=int, default=64)
    parser.add_argument("--photons", type=int, default=50000)
    parser.add_argument("--cycles-samples", type=int, default=1024)
    parser.add_argument("--out", type=Path, default=Path("measure/results/128/materials_room.json"))
    args = parser.parse_args(argv)
    import bpy  # noqa: F401  (bpy before the add-on and the native module)
    import adaptive_ppm_addon
    from adaptive_ppm_addon import engine
    from measure.cycles import configure_reference_cycles
    adaptive_ppm_addon.register()
    scene = build_room()
    with tempfile.TemporaryDirectory() as tmp:
        ours = []
        scene.render.engine = 'ADAPTIVE_PPM'
        settings = scene.adaptive_ppm
        settings.passes, settings.photons_per_pass, settings.max_bounces = args.passes, args.photons, 32
        engine.keep_last_export = True
        for seed in range(args.seeds):
            settings.seed = seed
            ours.append(_render(scene, Path(tmp) / f"ours{seed}.exr"))
        notes = engine.last_export.report.approximated('Material')
        engine.keep_last_export = False
        cycles = []
        for seed in (1, 2):
            configure_reference_cycles(scene, args.cycles_samples, seed=seed, bounces=32)
            cycles.append(_render(scene, Path(tmp) / f"cycles{seed}.exr"))
            scene.render.engine = 'ADAPTIVE_PPM'
    names = _object_index(scene)
    ours, cycles = np.array(ours), np.array(cycles)

    def blocks(images):  # (n, H, W, 3) -> (n, H/8, W/8, 3) block means
        n = len(images)
        return images.reshape(n, SIZE // BLOCK, BLOCK, SIZE // BLOCK, BLOCK, 3).mean(axis=(2, 4))
    ob, cb = blocks(ours), blocks(cycles)
    o_mean, c_mean = ob.mean(axis=0), cb.mean(axis=0)
    o_se, c_se = ob.std(axis=0, ddof=1) / math.sqrt(len(ob)), cb.std(axis=0, ddof=1) / math.sqrt(len(cb))
    tolerance = 0.03 * np.abs(c_mean) + 3 * np.hypot(o_se, c_se)
    agree = np.all(np.abs(o_mean - c_mean) <= tolerance, axis=-1)
    # A block's material: the object most of its pixels see.
    owner = {}
    for by in range(SIZE // BLOCK):
        for bx in range(SIZE // BLOCK):
            seen = [n for n in names[by * BLOCK:(by + 1) * BLOCK, bx * BLOCK:(bx + 1) * BLOCK].ravel() if n]
            owner[(by, bx)] = max(set(seen), key=seen.count) if seen else "(nothing)"
    per_object = {}
    for key, name in owner.items():
        per_object.setdefault(name, []).append(bool(agree[key]))
    relative = np.abs(o_mean - c_mean).sum(axis=-1) / np.maximum(c_mean.sum(axis=-1), 1e-6)
    result = dict(
        size=SIZE, block=BLOCK, seeds=args.seeds, passes=args.passes, photons_per_pass=args.photons,
        cycles_samples=args.cycles_samples, cycles_seeds=2,
        blocks_agreeing=round(float(agree.mean()), 4), blocks=int(agree.size),
        per_object={k: dict(blocks=len(v), agreeing=round(sum(v) / len(v), 3)) for k, v in sorted(per_object.items())},
        median_relative_difference=round(float(np.median(relative)), 4),
        approximated=notes, load_average=[round(x, 2) for x in os.getloadavg()],
    )
    print(json.dumps(result, indent=1))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
