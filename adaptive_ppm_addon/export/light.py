"""Lights: Blender light fields, read as they are; the engine applies the conventions.

strength = color * energy * 2^exposure (times the temperature colour when
use_temperature), the rest (normalize, radius, spot cone, area shape and size)
goes through unchanged with the instance's world matrix.
"""
from dataclasses import dataclass

import numpy as np

from .color import blackbody_color

LIGHT_KINDS = ('POINT', 'SPOT', 'AREA', 'SUN')
AREA_SHAPES = ('SQUARE', 'RECTANGLE', 'DISK', 'ELLIPSE')


@dataclass
class EngineLight:
    name: str
    # The native light record's fields (adaptive_ppm_native.record_fields("light")), with
    # kind and area_shape by name ('POINT' ... 'SUN', 'SQUARE' ... 'ELLIPSE').
    record: dict


def temperature_color(light):
    """The light's blackbody colour (1, 1, 1 when use_temperature is off or absent)."""
    if not getattr(light, "use_temperature", False):
        return np.ones(3)
    exact = getattr(light, "temperature_color", None)  # Blender's own value where it exists
    if exact is not None:
        return np.array(exact[:3], dtype=np.float64)
    return blackbody_color(light.temperature)


def cycles_cast_shadow_owner(light):
    """(datablock, property) of Cycles' Cast Shadow: the light's use_shadow since Blender 4
    (EEVEE's own setting before), light.cycles.cast_shadow in Blender 3."""
    import bpy
    if bpy.app.version < (4, 0, 0):
        cycles = getattr(light, "cycles", None)
        if cycles is not None and hasattr(cycles, "cast_shadow"):
            return cycles, "cast_shadow"
    return light, "use_shadow"


def casts_shadow(light):
    owner, name = cycles_cast_shadow_owner(light)
    return bool(getattr(owner, name, True))


def light_strength(light):
    color = np.array(light.color[:3], dtype=np.float64) * temperature_color(light)
    return color * light.energy * 2.0 ** getattr(light, "exposure", 0.0)


def export_light(light, matrix_world, report):
    """EngineLight for a light datablock placed at matrix_world, or None if it emits nothing."""
    if light.type not in LIGHT_KINDS:
        report.approximate('Light', light.name, f"unsupported type {light.type} skipped")
        return None
    strength = light_strength(light)
    if not np.isfinite(strength).all() or (strength < 0).any():
        report.warn(f"Light '{light.name}' has an invalid strength {tuple(strength)}; skipped")
        return None
    if light.type == 'AREA' and getattr(light, "spread", np.pi) < np.pi - 1e-6:
        report.approximate('Light', light.name, "area spread ignored")
    return EngineLight(light.name, dict(
        kind=light.type,
        matrix=np.array(matrix_world, dtype=np.float32),
        strength=strength.astype(np.float32),
        normalize=bool(getattr(light, "normalize", True)),
        radius=float(getattr(light, "shadow_soft_size", 0.0)) if light.type in ('POINT', 'SPOT') else 0.0,
        # use_soft_falloff is absent before Blender 4.0: taken as on, its default.
        soft_falloff=bool(getattr(light, "use_soft_falloff", True)),
        sun_angle=float(getattr(light, "angle", 0.0)) if light.type == 'SUN' else 0.0,
        spot_size=float(getattr(light, "spot_size", 0.0)),
        spot_blend=float(getattr(light, "spot_blend", 0.0)),
        area_shape=getattr(light, "shape", 'SQUARE'),
        area_size=_area_size(light),
        cast_shadow=casts_shadow(light),
    ))


def _area_size(light):
    """(size x, size y) of an area light; a square or disk has one size (size_y is not its setting)."""
    if light.type != 'AREA':
        return 0.0, 0.0
    size = float(light.size)
    return size, float(light.size_y) if light.shape in ('RECTANGLE', 'ELLIPSE') else size


def light_records(lights, native):
    """The native light records of a list of EngineLight."""
    return native.records("light", [
        dict(light.record, kind=getattr(native, light.record["kind"]),
             area_shape=getattr(native, light.record["area_shape"])) for light in lights])
