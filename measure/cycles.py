"""Cycles renders of a catalog scene, run in a subprocess of the venv's python.

Parent side: `render(...)` starts `python -m measure.cycles ...` and reads the
EXR back. Child side (`main`): builds the bpy scene from the SceneSpec with the
add-on's builder (adaptive_ppm_addon.builtin_scene, the same scene the add-on
offers as its default), switches the render engine to Cycles and sets it to a box pixel filter of width 1 px, no
denoising, no adaptive sampling, no clamping and 64 bounces of every kind (so
that truncation, about 0.73^64 of the light, is negligible), renders, writes a
float EXR (row 0 = top) and prints the render seconds as JSON.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

BOUNCES = 64


def render(scene_name: str, width: int, height: int, samples: int, seed: int, out: Path,
           threads: int = 1, cpu: bool = False) -> tuple[np.ndarray, float]:
    """Renders in a fresh process; returns (RGBA float32 (h, w, 4) row 0 = top, render seconds:
    wall, or with cpu=True the process CPU time of the render)."""
    from .imageio import read_exr

    root = Path(__file__).resolve().parent.parent
    cmd = [sys.executable, "-m", "measure.cycles", "--scene", scene_name, "--width", str(width),
           "--height", str(height), "--samples", str(samples), "--seed", str(seed),
           "--threads", str(threads), "--out", str(out)]
    done = subprocess.run(cmd, cwd=root, capture_output=True, text=True)
    last = done.stdout.strip().splitlines()[-1] if done.stdout.strip() else ""
    if not Path(out).exists() or not last.startswith("{"):
        raise RuntimeError(f"Cycles render failed (exit {done.returncode}, {' '.join(cmd)}):\n"
                           f"{done.stdout[-2000:]}\n{done.stderr[-4000:]}")
    if done.returncode != 0:  # the image was written and reported: only the exit went wrong
        print(f"cycles: render saved but the process exited with {done.returncode}", file=sys.stderr)
    report = json.loads(last)
    return read_exr(out), float(report["cpu_seconds" if cpu else "seconds"])


def configure_reference_cycles(scene, samples: int, seed: int, bounces: int) -> None:
    """Cycles as an unbiased reference: CPU, box pixel filter 1 px wide, no
    denoising, no adaptive sampling, no clamping, `bounces` of every kind.
    Shared with the add-on's Cycles agreement tests."""
    scene.render.engine = "CYCLES"
    c = scene.cycles
    c.device = "CPU"
    c.samples = samples
    c.use_adaptive_sampling = False
    c.use_denoising = False
    c.seed = seed
    c.pixel_filter_type = "BOX"
    c.filter_width = 1.0
    c.film_exposure = 1.0
    c.sample_clamp_direct = 0.0
    c.sample_clamp_indirect = 0.0
    c.max_bounces = c.diffuse_bounces = c.glossy_bounces = c.transmission_bounces = bounces
    # Alpha cutouts pass rays without a bounce in the engine (and Cycles' own default is 8): as many
    # transparent bounces as anything else needs, at least 64, also where `bounces` is 0 (direct light).
    c.transparent_max_bounces = max(bounces, 64)
    c.caustics_reflective = c.caustics_refractive = True
    c.blur_glossy = 0.0


def _configure(scene, width: int, height: int, samples: int, seed: int, threads: int, out: str) -> None:
    r = scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = width, height, 100
    r.pixel_aspect_x = r.pixel_aspect_y = 1.0
    r.threads_mode = "FIXED"
    r.threads = threads
    r.film_transparent = False
    r.filepath = out
    r.image_settings.file_format = "OPEN_EXR"
    r.image_settings.color_depth = "32"
    r.image_settings.color_mode = "RGBA"
    configure_reference_cycles(scene, samples, seed, BOUNCES)
    for obj in scene.objects:  # lights are measured through what they light, not seen directly
        if obj.type == "LIGHT":
            obj.visible_camera = False


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--scene", required=True)
    p.add_argument("--width", type=int, default=128)
    p.add_argument("--height", type=int, default=128)
    p.add_argument("--samples", type=int, default=256)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", required=True)
    a = p.parse_args(argv)
    import bpy  # first, before anything that loads native libraries

    import adaptive_ppm_addon
    from adaptive_ppm_addon import builtin_scene

    from . import catalog

    bpy.ops.wm.read_factory_settings(use_empty=True)
    adaptive_ppm_addon.register()  # build_scene selects our engine, which must then exist
    scene = builtin_scene.build_scene(catalog.scene(a.scene), bpy.context.scene)
    out = os.path.abspath(a.out)
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    _configure(scene, a.width, a.height, a.samples, a.seed, a.threads, out)
    start, start_cpu = time.perf_counter(), time.process_time()
    bpy.ops.render.render(write_still=True)
    seconds, cpu_seconds = time.perf_counter() - start, time.process_time() - start_cpu
    # CPU seconds of the whole process (every thread): with 1 render thread on a shared machine this
    # is the time comparable with the engine's process CPU time (measure.engine).
    print(json.dumps({"seconds": seconds, "cpu_seconds": cpu_seconds, "out": out}))


if __name__ == "__main__":
    main()
