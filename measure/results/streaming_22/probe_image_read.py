"""One-off probe (issue 22): seconds of Renderer.image() at 1920x1080 after one pass of the built-in
Cornell box, with the engine this Python imports: `.venv/bin/python probe_image_read.py` (this build) or
`PYTHONPATH=<old package folder> .venv/bin/python probe_image_read.py` (another)."""
import time

import numpy as np

import adaptive_ppm_native as ppm
from adaptive_ppm_native import scenes

spec = scenes.cornell_box()
renderer = ppm.Renderer(spec.native_scene(), spec.native_camera(1920, 1080), ppm.Settings(photons_per_pass=10000))
renderer.run_pass()
out = np.zeros((1080, 1920, 4), np.float32)
for call in range(1, 4):
    start = time.perf_counter()
    renderer.image(out, bottom_up=True)
    print(f"PROBE image() call {call}: {1000 * (time.perf_counter() - start):.1f} ms", flush=True)
