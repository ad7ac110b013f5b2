# Our blackbody (adaptive_ppm_addon.export.color.blackbody_color) against Blender's own (Light.temperature_color).
import bpy
import numpy as np
from adaptive_ppm_addon.export.color import blackbody_color
light = bpy.data.lights.new("t", 'POINT')
light.use_temperature = True
print("kelvin  blender_rgb  ours_rgb  ours/blender")
for t in (800, 900, 1200, 1500, 2000, 3000, 6500, 11000, 12000):
    light.temperature = t
    blender = np.array(light.temperature_color[:3])
    ours = np.array(blackbody_color(t))
    ratio = np.where(blender > 1e-6, ours / np.maximum(blender, 1e-6), np.nan)
    print(t, np.round(blender, 4).tolist(), np.round(ours, 4).tolist(), np.round(ratio, 3).tolist())
