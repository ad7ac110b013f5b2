"""Where camera paths should stop on glossy surfaces: continue through the lobe by sampling it, or make the
visible point there and gather photons with the BSDF (Settings.glossy_gather_roughness).

A glossy floor reflects a diffuse wall lit by an area light (the floor also gets the light directly). For each
floor roughness both choices render the same scene; the error of each is measured against a long render that
continues through the floor (the two are consistent, so either long render is a reference for both), and
efficiency = 1 / (MSE x seconds per pass) compares them at equal time. Prints one JSON line per roughness.

    .venv/bin/python -m measure.glossy_gather [--passes 16] [--reference-passes 256]
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "engine"))
from ppm_testlib import SceneBuilder, camera, centered_quad, frame_looking, ppm  # noqa: E402

RES = (48, 32)


def scene(roughness):
    b = SceneBuilder()
    floor = b.material("GLOSSY", color=(0.9, 0.9, 0.9), roughness=roughness)
    wall = b.material("DIFFUSE", color=(0.8, 0.5, 0.3))
    b.mesh(*centered_quad((0, 0, 0), (2, 0, 0), (0, 2, 0)), floor)
    b.mesh(*centered_quad((0, 1.0, 1.0), (2, 0, 0), (0, 0, -1)), wall)
    b.light("AREA", frame_looking((0, 0.3, 1.6), (0, 0.3, -1)), 60.0, area_size=(0.6, 0.6))
    return b.build()


def render(sc, passes, gather_roughness, seed):
    cam = camera(frame_looking((0, -1.6, 0.7), (0, 1.6, -0.7)), RES, lens=28.0, sensor_width=36.0)
    settings = ppm.Settings(photons_per_pass=20000, seed=seed, threads=0, max_bounces=12,
                            glossy_gather_roughness=gather_roughness)
    r = ppm.Renderer(sc, cam, settings)
    start = time.perf_counter()
    for _ in range(passes):
        r.run_pass()
    seconds = (time.perf_counter() - start) / passes
    img = np.zeros((RES[1], RES[0], 4), np.float32)
    r.image(img)
    return img[..., :3].astype(np.float64), seconds


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--passes", type=int, default=16)
    parser.add_argument("--reference-passes", type=int, default=256)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--roughness", type=float, nargs="+", default=[0.05, 0.1, 0.15, 0.2, 0.3, 0.5, 0.7, 1.0])
    args = parser.parse_args()
    for roughness in args.roughness:
        sc = scene(roughness)
        reference, _ = render(sc, args.reference_passes, 2.0, seed=99)  # continue through the floor
        row = dict(roughness=roughness)
        for name, threshold in (("continue", roughness + 0.01), ("gather", roughness)):
            errors, times = [], []
            for seed in range(args.seeds):
                img, seconds = render(sc, args.passes, threshold, seed)
                errors.append(np.mean((img - reference) ** 2))
                times.append(seconds)
            mse, seconds = float(np.mean(errors)), float(np.mean(times))
            row[name] = dict(rmse=round(math.sqrt(mse), 5), seconds_per_pass=round(seconds, 4),
                             efficiency=round(1.0 / (mse * seconds), 1))
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
