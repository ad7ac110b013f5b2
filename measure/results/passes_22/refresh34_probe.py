"""Blender 3.4's F12 refreshes at 960x540 with Blender's passes on or off (issue 22): run as
`blender -b --factory-startup --python measure/results/passes_22/refresh34_probe.py -- on 6` (or off);
prints the passes after which the image refreshed, the seconds spent streaming and the passes."""
import sys
from pathlib import Path

import bpy
sys.path.insert(0, str(Path(__file__).resolve().parents[3]))
import adaptive_ppm_addon
adaptive_ppm_addon.register()
from adaptive_ppm_addon import engine
scene = bpy.context.scene
scene.render.engine = "ADAPTIVE_PPM"
scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 960, 540, 100
s = scene.adaptive_ppm
s.passes, s.time_limit = 0, float(sys.argv[-1])
on = sys.argv[-2] == "on"
from adaptive_ppm_addon import blender_passes
for prop in blender_passes.PROPERTIES:
    setattr(scene.view_layers[0], prop, on)
bpy.ops.render.render()
st = engine.last_render_stats
print("RESULT", on, st["refresh_passes"], round(st["streaming_seconds"], 3), st["passes"])
