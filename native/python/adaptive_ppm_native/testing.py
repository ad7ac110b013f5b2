"""Test-only entry points of the native engine (_core.testing): kernels, sample
sequences, BSDFs, light and photon sampling, run by the same code as renders.
Not part of the rendering API."""
from __future__ import annotations

import numpy as np

from . import _core
from ._core import LOBE_GLOSSY, LOBE_METAL
from .checked_array import checked_array
from .records import record_table, records

_native = _core.testing  # a submodule of the extension, not importable by name
choose_lights = _native.choose_lights                  # (scene, point, normal, count, seed)
light_probabilities = _native.light_probabilities      # (scene, point, normal)
light_tree_depth = _native.light_tree_depth            # (scene)
sample_light = _native.sample_light                    # (scene, emitter, point, normal, count, seed)
sample_photons = _native.sample_photons                # (scene, count, seed)
world_map_cells = _native.world_map_cells              # (scene): (rows, columns)
world_map_sample = _native.world_map_sample            # (scene, count, seed)
world_map_pdf = _native.world_map_pdf                  # (scene, directions)
world_radiance = _native.world_radiance                # (scene, directions)
estimate_gradient = _native.estimate_gradient
fresnel_dielectric = _native.fresnel_dielectric
sample_camera_points = _native.sample_camera_points
sample_cosine_hemisphere = _native.sample_cosine_hemisphere
sample_triples = _native.sample_triples
encode_decode_direction = _native.encode_decode_direction


def _lobe_table(lobes) -> np.ndarray:
    """One material's lobes (all of material 0), without their texture flags: the BSDF functions
    have no surface point to read a texture at."""
    table = record_table("lobe", lobes).view(records("lobe", count=0).dtype).copy()
    table["material"] = 0
    for flag in ("textured", "mix", "roughness_textured"):
        table[flag] = 0
    return table.view(np.uint8)


def bsdf_evaluate(lobes, wo, wi, photon: bool = False, inside: bool = False):
    """f (n, 3) and pdf (n,) of one material's BSDF about +Z (see _core.pyi); lobes: lobe records or rows.
    Radiance: the pdf of sampling wi from wo; photon: of sampling wo from wi. inside: +Z is a closed mesh's inside."""
    return _native.bsdf_evaluate(lobes=_lobe_table(lobes), wo=checked_array("wo", wo, np.float32, (None, 3)),
                                 wi=checked_array("wi", wi, np.float32, (None, 3)), photon=photon, inside=inside)


def bsdf_sample(lobes, from_direction, count: int, seed: int = 0, photon: bool = False, inside: bool = False):
    """Directions, weights and pdfs sampled from one material's BSDF about +Z (see _core.pyi)."""
    return _native.bsdf_sample(lobes=_lobe_table(lobes), from_direction=tuple(float(c) for c in from_direction),
                               count=count, seed=seed, photon=photon, inside=inside)


def _glossy_lobes(roughness, color, f82_tint):
    if not (0.0 < roughness <= 1.0):
        raise ValueError("roughness must be in (0, 1]")
    if (roughness * roughness) ** 2 <= 1e-7:
        raise ValueError("roughness too small: the lobe is a mirror")
    lobe = {"kind": LOBE_GLOSSY if f82_tint is None else LOBE_METAL, "color": color, "roughness": roughness}
    if f82_tint is not None:
        lobe["tint"] = f82_tint
    return records("lobe", [lobe])


def glossy_evaluate(wo, wi, roughness: float, color, f82_tint=None):
    """The Glossy BSDF (or Principled metal with f82_tint) about +Z: f and the pdf of wi sampled from wo."""
    return bsdf_evaluate(_glossy_lobes(roughness, color, f82_tint), wo, wi)


def glossy_sample(wo, roughness: float, color, count: int, seed: int = 0, photon: bool = False, f82_tint=None):
    """Samples of the Glossy BSDF from wo (photon: wo is where the photon came from)."""
    return bsdf_sample(_glossy_lobes(roughness, color, f82_tint), wo, count, seed, photon)


def sample_glass(cos_theta: float, ior: float, count: int, seed: int = 0) -> np.ndarray:
    """True where the glass sampler chose reflection (see _core.pyi)."""
    return _native.sample_glass(cos_theta, ior, count, seed).view(np.bool_)
