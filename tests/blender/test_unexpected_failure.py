"""If this fails, a defect in the add-on that raises an exception Adaptive PPM does not expect takes Blender
down with it (bpy 5.0.1 segfaults writing the still after an exception escapes RenderEngine.render), or
the user is not told. Each render runs in its own Python, so that a crash fails this test, not the suite.
The failure is injected by replacing one of the add-on's real steps with one that raises."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

SCRIPT = """
import sys
import bpy
sys.path.insert(0, {root!r})
import adaptive_ppm_addon
adaptive_ppm_addon.register()
from adaptive_ppm_addon import engine

def raising(*args, **kwargs):
    raise RuntimeError("injected defect")

owner = {owner}
original = getattr(owner, {name!r})
setattr(owner, {name!r}, raising)
scene = bpy.context.scene
scene.render.engine = engine.ENGINE_ID
scene.render.resolution_x = scene.render.resolution_y = 32
scene.render.resolution_percentage = 100
scene.adaptive_ppm.passes, scene.adaptive_ppm.photons_per_pass = 3, 2000
scene.render.image_settings.file_format = "OPEN_EXR"
scene.render.filepath = {path!r}
try:
    bpy.ops.render.render(write_still=True)
except RuntimeError as error:
    print("REPORTED:", error)
print("STATS:", engine.last_render_stats)
setattr(owner, {name!r}, original)
bpy.ops.render.render(write_still=False)  # Blender renders again afterwards
print("AGAIN:", engine.last_render_stats.get("passes"), engine.last_render_stats.get("error"))
"""

INJECTIONS = {
    # before any result is begun
    "export": ("engine", "export_scene"),
    # after the first pass, with the render result open
    "progress": ("engine.RenderLoop", "_report_progress"),
}


@pytest.mark.parametrize("where", INJECTIONS)
def test_an_unexpected_exception_is_reported_not_crashed_on(where, tmp_path):
    owner, name = INJECTIONS[where]
    script = SCRIPT.format(root=str(ROOT), owner=owner, name=name, path=str(tmp_path / "still.exr"))
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    said = run.stdout + run.stderr
    assert run.returncode == 0, f"Blender ended with {run.returncode}:\n{said[-3000:]}"
    assert "REPORTED: Error: Adaptive PPM failed (RuntimeError: injected defect)" in said, said[-3000:]
    assert "a defect in Adaptive PPM" in said and "Traceback" in said  # the console has the traceback
    assert "AGAIN: 3 None" in said, said[-3000:]  # the injection undone, the next render is whole


MID_PASS_SCRIPT = """
import sys, threading
import bpy
sys.path.insert(0, {root!r})
import adaptive_ppm_addon
adaptive_ppm_addon.register()
from adaptive_ppm_addon import engine

original = engine.RenderLoop.is_cancelled
def raising_in_a_pass(self):
    if self.running_pass:  # only while a pass runs in the worker thread
        raise RuntimeError("injected defect")
    return original(self)
engine.RenderLoop.is_cancelled = raising_in_a_pass
scene = bpy.context.scene
scene.render.engine = engine.ENGINE_ID
scene.render.resolution_x = scene.render.resolution_y = 32
scene.render.resolution_percentage = 100
# A first pass of many photons: seconds long, many polls of the cancel check.
scene.adaptive_ppm.passes, scene.adaptive_ppm.photons_per_pass = 2, 3000000
try:
    bpy.ops.render.render(write_still=False)
except RuntimeError as error:
    print("REPORTED:", error)
print("WORKERS:", [t.name for t in threading.enumerate() if t.name == "adaptive-ppm-pass"])
"""


def test_a_check_that_raises_mid_pass_stops_the_pass():
    # The cancel check raising while the pass runs in its worker thread: render() reports it, and the
    # worker does not go on tracing after render() has returned.
    run = subprocess.run([sys.executable, "-c", MID_PASS_SCRIPT.format(root=str(ROOT))],
                         capture_output=True, text=True, timeout=300)
    said = run.stdout + run.stderr
    assert run.returncode == 0, f"Blender ended with {run.returncode}:\n{said[-3000:]}"
    assert "REPORTED: Error: Adaptive PPM failed (RuntimeError: injected defect)" in said, said[-3000:]
    assert "WORKERS: []" in said, said[-3000:]
