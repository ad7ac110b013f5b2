"""The scenes measured, by name: the built-in scenes and their diffuse variants."""
from __future__ import annotations

from adaptive_ppm_native import scenes

NAMES = ("cornell_box", "cornell_box_diffuse", "occluded_plane")


def scene(name: str) -> scenes.SceneSpec:
    """SceneSpec of `name`; a trailing '_diffuse' means scenes.diffuse_variant of the base scene."""
    base = name[: -len("_diffuse")] if name.endswith("_diffuse") else name
    if base not in scenes.BUILTIN_SCENES:
        raise KeyError(f"unknown scene {name!r}; known: {NAMES}")
    spec = scenes.BUILTIN_SCENES[base]()
    return scenes.diffuse_variant(spec) if name.endswith("_diffuse") else spec


def diffuse_name(name: str) -> str:
    """Name of the scene with glass and mirrors made diffuse (itself if it has none)."""
    spec = scene(name)
    if all(m.kind == "DIFFUSE" for m in spec.materials) or name.endswith("_diffuse"):
        return name
    return name + "_diffuse"
