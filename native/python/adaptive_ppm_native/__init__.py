"""Adaptive progressive photon mapping on Embree.

The C++ engine lives in ``_core``. This package normalises the caller's arrays
and records (checked_array, records) before they reach it, so that any wrong
input is a ValueError naming the array, or the record table and field.
Test-only entry points are in ``adaptive_ppm_native.testing``.
"""
from __future__ import annotations

import numpy as np

from . import _core
from ._core import (  # noqa: F401  (re-exported API)
    AREA,
    BUMP_STEPS,
    CAMERA_PROJECTIONS,
    CAMERA_SENSOR_FITS,
    CLIP,
    CLOSEST,
    CUBIC,
    DIFFUSE,
    DISK,
    ELLIPSE,
    EXTEND,
    GLASS,
    GLOSSY,
    LINEAR,
    LOBE_DIFFUSE,
    LOBE_GLASS,
    LOBE_GLOSSY,
    LOBE_METAL,
    LOBE_MIX,
    LOBE_SPECULAR,
    LOBE_TEXTURED,
    MAX_LOBES,
    MAX_PROGRAM_NODES,
    METAL,
    MIRROR,
    NODE_INPUTS,
    NODE_MODES,
    NODE_OPS,
    NODE_SETTINGS,
    NOISE_COLOR,
    OBJECT_ATTRIBUTES,
    MAX_PASSES,
    PHOTON_BATCH,
    POINT,
    RAY_CAMERA,
    RAY_DIFFUSE,
    RAY_GLOSSY,
    RAY_SHADOW,
    RAY_TRANSMISSION,
    RECTANGLE,
    REPEAT,
    SPOT,
    SQUARE,
    SUN,
    VORONOI_LEGACY_HASH,
    Renderer,
    object_random_id,
    Settings,
    state_bytes_per_pixel,
    tile_buffer_bytes,
)
from . import testing  # noqa: F401
from .checked_array import checked_array
from .records import RECORD_KINDS, record_dtype, record_fields, record_table, records  # noqa: F401

__all__ = [
    "Scene", "Camera", "Settings", "Renderer", "state_bytes_per_pixel", "tile_buffer_bytes", "PHOTON_BATCH", "MAX_PASSES",
    "records", "record_dtype", "record_fields", "RECORD_KINDS", "testing",
    "MAX_LOBES", "OBJECT_ATTRIBUTES", "NODE_OPS", "NODE_MODES", "NODE_INPUTS", "NODE_SETTINGS", "BUMP_STEPS", "NOISE_COLOR", "VORONOI_LEGACY_HASH", "object_random_id",
    "MAX_PROGRAM_NODES", "LOBE_TEXTURED", "LOBE_MIX", "CAMERA_PROJECTIONS", "CAMERA_SENSOR_FITS",
    "RAY_CAMERA", "RAY_DIFFUSE", "RAY_GLOSSY", "RAY_TRANSMISSION", "RAY_SHADOW",
    "DIFFUSE", "MIRROR", "GLASS", "GLOSSY", "METAL", "POINT", "SPOT", "AREA", "SUN",
    "LOBE_DIFFUSE", "LOBE_GLOSSY", "LOBE_METAL", "LOBE_SPECULAR", "LOBE_GLASS",
    "SQUARE", "RECTANGLE", "DISK", "ELLIPSE", "CLOSEST", "LINEAR", "CUBIC", "REPEAT", "EXTEND", "CLIP",
]


class Scene(_core.Scene):
    """A validated scene with its Embree acceleration structure.

    Geometry is arrays: positions (v, 3), triangles (t, 3) vertex indices, triangle_material (t,),
    and optionally corner_normals (t, 3, 3), corner_uvs (t, 3, 2), corner_colors (t, 3, 4: a
    color attribute's RGBA per corner) and corner_tangents (t, 3, 4: the
    render UV map's world-space tangent and bitangent sign, for tangent-space normal maps). Everything
    else is records
    (records(kind, rows), or rows of dicts; record_fields(kind) lists the fields):
    materials, lobes (when given, they replace each material's one-lobe fields, even when empty),
    lights, textures, images with image_pixels (each image's (height, width, 3) pixels in turn,
    row 0 at the bottom), world (one record), and optionally objects with triangle_object (t,), the
    object row of each triangle (for the Object Index pass and shader programs' object coordinates),
    and nodes: the shader-node programs that textures with image -1 name (NODE_OPS, NODE_MODES)."""

    def __init__(self, *, positions, triangles, triangle_material, corner_normals=None, corner_uvs=None,
                 materials, lobes=None, lights=(), textures=(), images=(), image_pixels=None, world=None,
                 triangle_object=None, objects=None, nodes=(), corner_tangents=None, corner_colors=None):
        super().__init__(
            positions=checked_array("positions", positions, np.float32, (None, 3)),
            triangles=checked_array("triangles", triangles, np.uint32, (None, 3)),
            triangle_material=checked_array("triangle_material", triangle_material, np.uint32, (None,)),
            corner_normals=None if corner_normals is None else checked_array(
                "corner_normals", corner_normals, np.float32, (None, 3, 3)),
            corner_uvs=None if corner_uvs is None else checked_array(
                "corner_uvs", corner_uvs, np.float32, (None, 3, 2)),
            materials=record_table("material", materials),
            lobes=None if lobes is None else record_table("lobe", lobes),
            lights=record_table("light", lights),
            textures=record_table("texture", textures),
            images=record_table("image", images),
            image_pixels=checked_array("image_pixels", np.zeros((0, 3)) if image_pixels is None else image_pixels,
                                       np.float32, (None, 3)),
            world=record_table("world", [{}] if world is None else world, single=True),
            triangle_object=None if triangle_object is None else checked_array(
                "triangle_object", triangle_object, np.uint32, (None,)),
            objects=None if objects is None else record_table("object", objects),
            nodes=record_table("node", nodes),
            corner_tangents=None if corner_tangents is None else checked_array(
                "corner_tangents", corner_tangents, np.float32, (None, 3, 4)),
            corner_colors=None if corner_colors is None else checked_array(
                "corner_colors", corner_colors, np.float32, (None, 3, 4)),
        )


class Camera(_core.Camera):
    """Blender's camera model: the fields of the camera record (record_fields("camera")) as keywords;
    projection and sensor_fit by name (CAMERA_PROJECTIONS, CAMERA_SENSOR_FITS), crop None for the frame."""

    def __init__(self, *, matrix_world, resolution, **fields):
        fields.update(matrix_world=checked_array("matrix_world", matrix_world, np.float32, (4, 4)),
                      resolution=tuple(int(v) for v in resolution))
        for name, codes in (("projection", CAMERA_PROJECTIONS), ("sensor_fit", CAMERA_SENSOR_FITS)):
            if isinstance(fields.get(name), str):
                if fields[name] not in codes:
                    raise ValueError(f"camera.{name}: expected {', '.join(codes)}, got {fields[name]!r}")
                fields[name] = codes[fields[name]]
        if "crop" in fields and fields["crop"] is None:
            del fields["crop"]
        super().__init__(record_table("camera", [fields], single=True))
