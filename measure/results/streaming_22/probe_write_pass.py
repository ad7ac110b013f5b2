"""One-off probe (issue 22) of the ways to copy a 1920x1080 RGBA float image into a render pass, in the
Blender that runs it: `blender -b --factory-startup --python probe_write_pass.py` (Debian's 3.4; numpy
from the checkout's .venv) or `.venv/bin/python probe_write_pass.py` (bpy 5.0.1). Prints milliseconds."""
import sys
import time
from pathlib import Path

sys.path.append(str(Path(__file__).resolve().parents[3] / ".venv" / "lib" / "python3.11" / "site-packages"))
import bpy  # noqa: E402
import numpy as np  # noqa: E402

W, H = 1920, 1080


class Probe(bpy.types.RenderEngine):
    bl_idname = "WRITE_PASS_PROBE"
    bl_label = "Probe"

    def render(self, depsgraph):
        result = self.begin_result(0, 0, W, H)
        rect = result.layers[0].passes["Combined"].rect
        pixels = np.random.default_rng(1).random((W * H, 4), dtype=np.float32)
        for attempt in range(3):
            for name, data in (("flat", pixels.reshape(-1)), ("(pixels, channels)", pixels)):
                start = time.perf_counter()
                try:
                    rect.foreach_set(data)
                    print(f"PROBE {bpy.app.version_string}: foreach_set {name}, call {attempt + 1}: "
                          f"{1000 * (time.perf_counter() - start):.1f} ms", flush=True)
                except (TypeError, ValueError):
                    print(f"PROBE {bpy.app.version_string}: foreach_set {name} refused", flush=True)
        start = time.perf_counter()
        result.layers[0].passes["Combined"].rect = pixels
        print(f"PROBE {bpy.app.version_string}: rect = (pixels, channels) array: "
              f"{1000 * (time.perf_counter() - start):.1f} ms", flush=True)
        self.end_result(result)


bpy.utils.register_class(Probe)
scene = bpy.context.scene
scene.render.engine = Probe.bl_idname
scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = W, H, 100
bpy.ops.render.render()
