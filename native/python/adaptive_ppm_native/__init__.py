"""Adaptive progressive photon mapping on Embree.

The C++ engine lives in ``_core``. This package normalises the caller's arrays
(dtype, shape, contiguity: no copy when they already match) before they reach
it, so that any wrong input is a ValueError naming the array.
"""
from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from . import _core
from ._core import (  # noqa: F401  (re-exported API)
    AREA,
    DIFFUSE,
    DISK,
    ELLIPSE,
    GLASS,
    GLOSSY,
    METAL,
    MIRROR,
    POINT,
    RECTANGLE,
    SPOT,
    SQUARE,
    SUN,
    Renderer,
    Settings,
    encode_decode_direction,
    estimate_gradient,
    fresnel_dielectric,
    glossy_evaluate,
    glossy_sample,
    sample_cosine_hemisphere,
    state_bytes_per_pixel,
)

__all__ = [
    "Scene", "Camera", "Settings", "Renderer", "estimate_gradient", "sample_cosine_hemisphere",
    "sample_glass", "fresnel_dielectric", "glossy_evaluate", "glossy_sample", "encode_decode_direction",
    "state_bytes_per_pixel",
    "DIFFUSE", "MIRROR", "GLASS", "GLOSSY", "METAL", "POINT", "SPOT", "AREA", "SUN",
    "SQUARE", "RECTANGLE", "DISK", "ELLIPSE",
]


def _array(name: str, value, dtype, shape: Sequence[Optional[int]]) -> np.ndarray:
    """value as a C-contiguous array of dtype and shape (None = any length)."""
    try:
        array = np.asarray(value)
    except Exception as error:  # e.g. ragged lists
        raise ValueError(f"{name}: not an array ({error})") from None
    kind = np.dtype(dtype).kind
    if array.size and kind in "ui" and array.dtype.kind not in "ui":
        raise ValueError(f"{name}: expected integers, got {array.dtype}")
    if array.size and kind == "f" and array.dtype.kind not in "fiu":
        raise ValueError(f"{name}: expected numbers, got {array.dtype}")
    if kind in "ui" and array.dtype.kind == "i" and array.size and array.min() < 0:
        if np.dtype(dtype).kind == "u":
            first = int(np.argwhere(array.reshape(len(array), -1) < 0)[0][0]) if array.ndim else 0
            raise ValueError(f"{name}: index {first} is negative")
    if len(shape) != array.ndim or any(s is not None and s != n for s, n in zip(shape, array.shape)):
        expected = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
        raise ValueError(f"{name}: expected shape {expected}, got {array.shape}")
    return np.ascontiguousarray(array, dtype=dtype)


class Scene(_core.Scene):
    """A validated scene with its Embree acceleration structure (see _core.pyi for the arrays)."""

    def __init__(self, *, positions, triangles, triangle_material, corner_normals=None, material_kind,
                 material_color, material_ior=None, material_emission=None, light_kind=None, light_matrix=None,
                 light_strength=None, light_normalize=None, light_radius=None, light_soft_falloff=None, light_spot_size=None,
                 light_spot_blend=None, light_area_shape=None, light_area_size=None, light_sun_angle=None,
                 world_color=None, material_roughness=None, material_specular_tint=None):
        material_kind = _array("material_kind", material_kind, np.int32, (None,))
        k = len(material_kind)
        light_kind = _array("light_kind", [] if light_kind is None else light_kind, np.int32, (None,))
        n_lights = len(light_kind)

        def per_light(name, value, default, dtype, trailing=()):
            if value is None:
                value = np.broadcast_to(np.asarray(default, dtype=dtype), (n_lights, *trailing))
            return _array(name, value, dtype, (n_lights, *trailing))

        identity = np.eye(4, dtype=np.float32)
        super().__init__(
            positions=_array("positions", positions, np.float32, (None, 3)),
            triangles=_array("triangles", triangles, np.uint32, (None, 3)),
            triangle_material=_array("triangle_material", triangle_material, np.uint32, (None,)),
            corner_normals=None if corner_normals is None else _array("corner_normals", corner_normals, np.float32,
                                                                      (None, 3, 3)),
            material_kind=material_kind,
            material_color=_array("material_color", material_color, np.float32, (k, 3)),
            material_ior=_array("material_ior", np.full(k, 1.45) if material_ior is None else material_ior,
                                np.float32, (k,)),
            material_emission=_array("material_emission",
                                     np.zeros((k, 3)) if material_emission is None else material_emission,
                                     np.float32, (k, 3)),
            light_kind=light_kind,
            light_matrix=per_light("light_matrix", light_matrix, identity, np.float32, (4, 4)),
            light_strength=per_light("light_strength", light_strength, (0.0, 0.0, 0.0), np.float32, (3,)),
            light_normalize=per_light("light_normalize", light_normalize, True, np.bool_),
            light_radius=per_light("light_radius", light_radius, 0.0, np.float32),
            light_soft_falloff=per_light("light_soft_falloff", light_soft_falloff, False, np.bool_),
            light_spot_size=per_light("light_spot_size", light_spot_size, np.radians(45.0), np.float32),
            light_spot_blend=per_light("light_spot_blend", light_spot_blend, 0.15, np.float32),
            light_area_shape=per_light("light_area_shape", light_area_shape, SQUARE, np.int32),
            light_area_size=per_light("light_area_size", light_area_size, (1.0, 1.0), np.float32, (2,)),
            light_sun_angle=per_light("light_sun_angle", light_sun_angle, 0.0, np.float32),
            world_color=_array("world_color", (0.0, 0.0, 0.0) if world_color is None else world_color, np.float32,
                               (3,)),
            material_roughness=None if material_roughness is None else _array("material_roughness",
                                                                              material_roughness, np.float32, (k,)),
            material_specular_tint=None if material_specular_tint is None else _array(
                "material_specular_tint", material_specular_tint, np.float32, (k, 3)),
        )


class Camera(_core.Camera):
    """Blender's camera model (see _core.pyi for the parameters)."""

    def __init__(self, *, matrix_world, resolution, **parameters):
        matrix = _array("matrix_world", matrix_world, np.float32, (4, 4))
        width, height = (int(v) for v in resolution)
        super().__init__(matrix_world=matrix, resolution=(width, height), **parameters)


def sample_glass(cos_theta: float, ior: float, count: int, seed: int = 0) -> np.ndarray:
    """True where the glass sampler chose reflection (see _core.pyi)."""
    return _core.sample_glass(cos_theta, ior, count, seed).view(np.bool_)
