"""Builds the bpy scene of a SceneSpec (runs only inside a bpy process).

Every field is set explicitly, with the conventions of BLENDER-CONVENTIONS.md,
so that Cycles and our engine see the same lights, materials and camera.
"""
from __future__ import annotations

import bpy
import numpy as np
from mathutils import Matrix

from adaptive_ppm_native.scenes import LightSpec, MaterialSpec, SceneSpec  # plain data, no native code


def _rgba(color) -> tuple:
    return (float(color[0]), float(color[1]), float(color[2]), 1.0)


def _material(spec: MaterialSpec):
    """Diffuse BSDF / Glass BSDF / Glossy BSDF (all roughness 0), plus an Emission shader when emissive."""
    mat = bpy.data.materials.new(spec.name)
    mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    nodes.clear()
    out = nodes.new("ShaderNodeOutputMaterial")
    if spec.kind == "DIFFUSE":
        bsdf = nodes.new("ShaderNodeBsdfDiffuse")
        bsdf.inputs["Roughness"].default_value = 0.0
    elif spec.kind == "GLASS":
        bsdf = nodes.new("ShaderNodeBsdfGlass")
        bsdf.inputs["Roughness"].default_value = 0.0
        bsdf.inputs["IOR"].default_value = float(spec.ior)
    else:
        bsdf = nodes.new("ShaderNodeBsdfGlossy")
        bsdf.inputs["Roughness"].default_value = 0.0
    bsdf.inputs["Color"].default_value = _rgba(spec.color)
    shader = bsdf.outputs[0]
    emission = np.asarray(spec.emission, dtype=np.float64)
    if emission.max() > 0.0:
        strength = float(emission.max())
        emit = nodes.new("ShaderNodeEmission")
        emit.inputs["Color"].default_value = _rgba(emission / strength)
        emit.inputs["Strength"].default_value = strength
        add = nodes.new("ShaderNodeAddShader")
        links.new(shader, add.inputs[0])
        links.new(emit.outputs[0], add.inputs[1])
        shader = add.outputs[0]
    links.new(shader, out.inputs["Surface"])
    return mat


def _light(spec: LightSpec):
    data = bpy.data.lights.new(spec.name, spec.kind)
    data.color = tuple(float(c) for c in spec.color)
    data.energy = float(spec.energy)
    data.exposure = 0.0
    data.normalize = bool(spec.normalize)
    if spec.kind in ("POINT", "SPOT"):
        data.shadow_soft_size = float(spec.radius)
    if spec.kind == "SPOT":
        data.spot_size = float(spec.spot_size)
        data.spot_blend = float(spec.spot_blend)
    if spec.kind == "AREA":
        data.shape = spec.shape
        data.size = float(spec.size)
        data.size_y = float(spec.size_y)
    obj = bpy.data.objects.new(spec.name, data)
    obj.matrix_world = Matrix(spec.matrix.tolist())
    return obj


def build(spec: SceneSpec) -> bpy.types.Scene:
    """Replaces the open file by an empty one holding `spec`; returns the scene."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    materials = [_material(m) for m in spec.materials]
    for obj in spec.objects:
        mesh = bpy.data.meshes.new(obj.name)
        mesh.from_pydata(obj.positions.astype(np.float64).tolist(), [], obj.triangles.astype(np.int64).tolist())
        mesh.update()
        if obj.normals is not None:
            mesh.shade_smooth()
        mesh.materials.append(materials[obj.material])
        scene.collection.objects.link(bpy.data.objects.new(obj.name, mesh))
    for light in spec.lights:
        scene.collection.objects.link(_light(light))
    c = spec.camera
    cam = bpy.data.cameras.new("camera")
    cam.type = "PERSP"
    cam.lens = float(c.lens)
    cam.sensor_width = float(c.sensor_width)
    cam.sensor_height = float(c.sensor_height)
    cam.sensor_fit = c.sensor_fit
    cam.clip_start = float(c.clip_start)
    cam.clip_end = float(c.clip_end)
    cam_obj = bpy.data.objects.new("camera", cam)
    cam_obj.matrix_world = Matrix(c.matrix_world.tolist())
    scene.collection.objects.link(cam_obj)
    scene.camera = cam_obj
    world = bpy.data.worlds.new("world")
    world.use_nodes = True
    background = world.node_tree.nodes["Background"]
    background.inputs["Color"].default_value = _rgba(spec.world_color)
    background.inputs["Strength"].default_value = 1.0
    scene.world = world
    return scene
