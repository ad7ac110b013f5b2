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
    CLIP,
    CLOSEST,
    CUBIC,
    EXTEND,
    LINEAR,
    REPEAT,
    DIFFUSE,
    DISK,
    ELLIPSE,
    GLASS,
    GLOSSY,
    LOBE_DIFFUSE,
    LOBE_GLASS,
    LOBE_GLOSSY,
    LOBE_METAL,
    LOBE_SPECULAR,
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
    sample_cosine_hemisphere,
    sample_camera_points,
    sample_triples,
    state_bytes_per_pixel,
)

__all__ = [
    "Scene", "Camera", "Settings", "Renderer", "estimate_gradient", "sample_cosine_hemisphere", "sample_triples", "sample_camera_points",
    "sample_glass", "fresnel_dielectric", "glossy_evaluate", "glossy_sample", "bsdf_evaluate", "bsdf_sample",
    "lobe_arrays", "encode_decode_direction",
    "state_bytes_per_pixel",
    "DIFFUSE", "MIRROR", "GLASS", "GLOSSY", "METAL", "POINT", "SPOT", "AREA", "SUN",
    "LOBE_DIFFUSE", "LOBE_GLOSSY", "LOBE_METAL", "LOBE_SPECULAR", "LOBE_GLASS",
    "SQUARE", "RECTANGLE", "DISK", "ELLIPSE", "CLOSEST", "LINEAR", "CUBIC", "REPEAT", "EXTEND", "CLIP",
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


_LOBE_FIELDS = ("kind", "weight", "color", "tint", "roughness", "ior", "layer", "textured", "mix",
                "roughness_textured")


def lobe_arrays(lobes, material=None) -> dict:
    """Rows of lobes (dicts with kind, and optionally weight, color, tint,
    roughness, ior, layer) as the arrays Scene(lobes=...) and the bsdf_*
    functions take. `material`: each lobe's material index (Scene only)."""
    defaults = {"weight": (1.0, 1.0, 1.0), "color": (0.8, 0.8, 0.8), "tint": (1.0, 1.0, 1.0),
                "roughness": 0.0, "ior": 1.45, "layer": -1, "textured": 0, "mix": 0, "roughness_textured": 0}
    rows = list(lobes)
    out = {name: [row.get(name, defaults.get(name)) for row in rows] for name in _LOBE_FIELDS}
    if material is not None:
        out["material"] = material
    return out


def _lobe_inputs(lobes: dict, prefix: str) -> dict:
    n = len(np.asarray(lobes["kind"]))
    shapes = {"kind": (np.int32, (n,)), "weight": (np.float32, (n, 3)), "color": (np.float32, (n, 3)),
              "tint": (np.float32, (n, 3)), "roughness": (np.float32, (n,)), "ior": (np.float32, (n,)),
              "layer": (np.int32, (n,)), "textured": (np.int32, (n,)), "mix": (np.int32, (n,)), "roughness_textured": (np.int32, (n,)),
              "material": (np.int32, (n,))}
    names = [name for name in shapes if name in lobes]
    return {prefix + name: _array(prefix + name, lobes[name], *shapes[name]) for name in names}


def _untextured(lobes: dict) -> dict:
    """The lobes without their texture flags (the BSDF functions have no surface point to read)."""
    return {name: value for name, value in lobes.items() if name not in ("textured", "mix", "roughness_textured")}


def bsdf_evaluate(lobes: dict, wo, wi, photon: bool = False, inside: bool = False):
    """f (n, 3) and pdf (n,) of one material's BSDF about +Z (see _core.pyi). Radiance: the pdf of
    sampling wi from wo; photon: of sampling wo from wi. inside: +Z is a closed mesh's inside."""
    return _core.bsdf_evaluate(**_lobe_inputs(_untextured(lobes), ""), wo=_array("wo", wo, np.float32, (None, 3)),
                               wi=_array("wi", wi, np.float32, (None, 3)), photon=photon, inside=inside)


def bsdf_sample(lobes: dict, from_direction, count: int, seed: int = 0, photon: bool = False, inside: bool = False):
    """Directions, weights and pdfs sampled from one material's BSDF about +Z (see _core.pyi)."""
    return _core.bsdf_sample(**_lobe_inputs(_untextured(lobes), ""), from_direction=tuple(float(c) for c in from_direction),
                             count=count, seed=seed, photon=photon, inside=inside)


def _glossy_lobes(roughness, color, f82_tint):
    if not (0.0 < roughness <= 1.0):
        raise ValueError("roughness must be in (0, 1]")
    if (roughness * roughness) ** 2 <= 1e-7:
        raise ValueError("roughness too small: the lobe is a mirror")
    lobe = {"kind": LOBE_GLOSSY if f82_tint is None else LOBE_METAL, "color": color, "roughness": roughness}
    if f82_tint is not None:
        lobe["tint"] = f82_tint
    return lobe_arrays([lobe])


def glossy_evaluate(wo, wi, roughness: float, color, f82_tint=None):
    """The Glossy BSDF (or Principled metal with f82_tint) about +Z: f and the pdf of wi sampled from wo."""
    return bsdf_evaluate(_glossy_lobes(roughness, color, f82_tint), wo, wi)


def glossy_sample(wo, roughness: float, color, count: int, seed: int = 0, photon: bool = False, f82_tint=None):
    """Samples of the Glossy BSDF from wo (photon: wo is where the photon came from)."""
    return bsdf_sample(_glossy_lobes(roughness, color, f82_tint), wo, count, seed, photon)


class Scene(_core.Scene):
    """A validated scene with its Embree acceleration structure (see _core.pyi for the arrays)."""

    def __init__(self, *, positions, triangles, triangle_material, corner_normals=None, material_kind=None,
                 material_color=None, material_ior=None, material_emission=None, light_kind=None, light_matrix=None,
                 light_strength=None, light_normalize=None, light_radius=None, light_soft_falloff=None, light_spot_size=None,
                 light_spot_blend=None, light_area_shape=None, light_area_size=None, light_sun_angle=None,
                 world_color=None, material_roughness=None, material_specular_tint=None, lobes=None, corner_uvs=None,
                 material_color_texture=None, material_emission_texture=None, material_mix_texture=None,
                 material_roughness_texture=None,
                 image_pixels=None, image_info=None,
                 texture_image=None, texture_interpolation=None, texture_extension=None,
                 texture_uv_transform=None, texture_scale=None):
        # `lobes` (lobe_arrays(..., material=...)) describes any material and
        # replaces material_kind, colour, roughness and tint; emission and
        # the material count stay with the material arrays.
        if material_kind is None and lobes is not None:
            material_kind = np.zeros(len(np.asarray(material_emission)), np.int32)
        material_kind = _array("material_kind", material_kind, np.int32, (None,))
        k = len(material_kind)
        if material_color is None:
            material_color = np.zeros((k, 3))
        if lobes is not None and "material" not in lobes:
            raise ValueError("lobes: each lobe needs its material index ('material')")
        light_kind = _array("light_kind", [] if light_kind is None else light_kind, np.int32, (None,))
        n_lights = len(light_kind)

        def per_light(name, value, default, dtype, trailing=()):
            if value is None:
                value = np.broadcast_to(np.asarray(default, dtype=dtype), (n_lights, *trailing))
            return _array(name, value, dtype, (n_lights, *trailing))

        identity = np.eye(4, dtype=np.float32)
        textures = self._texture_arrays(image_pixels, image_info, texture_image, texture_interpolation,
                                        texture_extension, texture_uv_transform, texture_scale)

        def optional(name, value, dtype, shape):
            return None if value is None else _array(name, value, dtype, shape)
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
            **({} if lobes is None else _lobe_inputs(lobes, "lobe_")),
            corner_uvs=optional("corner_uvs", corner_uvs, np.float32, (None, 3, 2)),
            material_color_texture=optional("material_color_texture", material_color_texture, np.int32, (k,)),
            material_emission_texture=optional("material_emission_texture", material_emission_texture, np.int32,
                                               (k,)),
            material_mix_texture=optional("material_mix_texture", material_mix_texture, np.int32, (k,)),
            material_roughness_texture=optional("material_roughness_texture", material_roughness_texture, np.int32,
                                                (k,)),
            **textures,
        )

    @staticmethod
    def _texture_arrays(image_pixels, image_info, texture_image, texture_interpolation, texture_extension,
                        texture_uv_transform, texture_scale):
        """The image and texture keywords, normalised; per-texture settings default to
        Linear, Repeat, the identity UV transform and a scale of 1."""
        out = {}
        if image_info is not None or image_pixels is not None:
            out["image_info"] = _array("image_info", np.zeros((0, 3)) if image_info is None else image_info,
                                       np.int32, (None, 3))
            out["image_pixels"] = _array("image_pixels", np.zeros((0, 3)) if image_pixels is None else image_pixels,
                                         np.float32, (None, 3))
        if texture_image is not None:
            texture_image = _array("texture_image", texture_image, np.int32, (None,))
            n = len(texture_image)

            def per_texture(name, value, default, dtype, trailing=()):
                if value is None:
                    value = np.broadcast_to(np.asarray(default, dtype=dtype), (n, *trailing))
                return _array(name, value, dtype, (n, *trailing))

            out.update(
                texture_image=texture_image,
                texture_interpolation=per_texture("texture_interpolation", texture_interpolation, LINEAR, np.int32),
                texture_extension=per_texture("texture_extension", texture_extension, REPEAT, np.int32),
                texture_uv_transform=per_texture("texture_uv_transform", texture_uv_transform,
                                                 ((1, 0, 0), (0, 1, 0)), np.float32, (2, 3)),
                texture_scale=per_texture("texture_scale", texture_scale, (1.0, 1.0, 1.0), np.float32, (3,)),
            )
        return out


class Camera(_core.Camera):
    """Blender's camera model (see _core.pyi for the parameters)."""

    def __init__(self, *, matrix_world, resolution, **parameters):
        matrix = _array("matrix_world", matrix_world, np.float32, (4, 4))
        width, height = (int(v) for v in resolution)
        super().__init__(matrix_world=matrix, resolution=(width, height), **parameters)


def sample_glass(cos_theta: float, ior: float, count: int, seed: int = 0) -> np.ndarray:
    """True where the glass sampler chose reflection (see _core.pyi)."""
    return _core.sample_glass(cos_theta, ior, count, seed).view(np.bool_)
