"""If this fails, a light with a size casts the wrong shadow with sampled direct light: the penumbra of an area
light, of a point light with a radius or of a sun with an angle does not have the profile Cycles gives it."""
import math

import bpy
import pytest

from conftest import build, scenes
from test_cycles_agreement import compare_with_cycles

BLOCKER_HEIGHT = 0.5
BLOCKER_HALF = 0.15

# Each light over the lit plane with a 0.3 m square blocker 0.5 m up, centred under it; the camera above sees
# the floor beyond x = 0.2. Penumbrae on the floor, about light size * blocker height / (light height -
# blocker height): area 0.5 m -> x in [0.05, 0.55], point radius 0.2 -> [0.1, 0.5], sun of 30 degrees tilted
# 25 degrees towards +x -> [0.25, 0.52]. Profile points (floor, along +x) from the blocker's image into full
# light; for the narrower sun penumbra a finer image (96 px) and its outer two thirds, where a 3 x 3 px patch
# is close to linear (Cycles' error comes from the residual about a plane).
PROFILE = (0.25, 0.29, 0.33, 0.37, 0.41, 0.46, 0.52)
SOFT_LIGHTS = {
    "area square": ("AREA", 20.0, {}, 0.0, 48, PROFILE),
    "point radius, soft falloff": ("POINT", 20.0, {"shadow_soft_size": 0.2, "use_soft_falloff": True}, 0.0, 48,
                                   PROFILE),
    "sun angle": ("SUN", 3.0, {"angle": math.radians(30.0)}, math.radians(-25.0), 96,
                  (0.34, 0.37, 0.40, 0.43, 0.46, 0.49, 0.52)),
}


def shadowed_plane(kind, energy):
    spec = scenes.lit_plane(kind, energy=energy, albedo=0.8)
    spec.materials.append(scenes.MaterialSpec("blocker", "DIFFUSE", (0.3, 0.3, 0.3)))
    spec.objects.append(scenes.quad("blocker", (0.0, 0.0, BLOCKER_HEIGHT), (BLOCKER_HALF, 0.0, 0.0),
                                    (0.0, BLOCKER_HALF, 0.0), len(spec.materials) - 1))
    return spec


@pytest.mark.parametrize("variant", list(SOFT_LIGHTS))
def test_penumbra_profile_agrees_with_cycles(empty_file, tmp_path, variant):
    # Patch means (3 x 3 px) along the profile, Cycles against 4 seeds of Adaptive PPM, each within 4.5
    # standard errors of the difference (noise of both engines, compare_with_cycles). A hard shadow would miss
    # the inner and outer profile points by far more than that.
    kind, energy, fields, tilt, resolution, profile = SOFT_LIGHTS[variant]
    scene = build(shadowed_plane(kind, energy), resolution, resolution)
    light = bpy.data.lights[0]
    for name, value in fields.items():
        setattr(light, name, value)
    light_object = next(o for o in scene.objects if o.type == 'LIGHT')
    light_object.rotation_euler = (0.0, tilt, 0.0)  # about y: the sun's light travels towards +x
    patches = {f"x={x:.2f}": (x, 0.02, 0.0) for x in profile}
    # compare_with_cycles asserts that every patch of the profile agrees within the noise.
    compare_with_cycles(scene, patches, half=1, cycles_samples=512,
                        ppm_settings=dict(passes=128, photons_per_pass=10000, threads=0,
                                          direct_light='SAMPLED'), tmp_path=tmp_path)
