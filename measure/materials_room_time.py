"""The room of measure.materials_room at 256x256, ours against Cycles at equal wall time:
`python -m measure.materials_room_time [--times 10 30] [--reference-samples 2048]`.

Both engines render with their own time limit (ours: Time Limit; Cycles:
its time limit, samples unbounded) on all cores, one after the other, so the
machine's load hits both alike; the load average is printed. The reference
is two seeds of Cycles at --reference-samples; an image's error is its RMSE
against the reference's mean, with the reference's own noise (from its two
seeds) removed, relative to the mean radiance, over the whole image and over
each object. Writes measure/results/256/materials_room_time.json.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from .materials_room import _object_index, _render, build_room

SIZE = 256


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--times", type=float, nargs="+", default=[10.0, 30.0])
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--reference-samples", type=int, default=2048)
    parser.add_argument("--out", type=Path, default=Path("measure/results/256/materials_room_time.json"))
    args = parser.parse_args(argv)
    import bpy  # noqa: F401  (bpy before the add-on and the native module)
    import adaptive_ppm_addon
    from measure.cycles import configure_reference_cycles
    adaptive_ppm_addon.register()
    scene = build_room(SIZE)
    load_before = [round(x, 2) for x in os.getloadavg()]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        reference = []
        for seed in (101, 102):
            configure_reference_cycles(scene, args.reference_samples, seed=seed, bounces=32)
            start = time.perf_counter()
            reference.append(_render(scene, Path(tmp) / f"ref{seed}.exr"))
            print(f"reference seed {seed}: {time.perf_counter() - start:.1f} s", flush=True)
        reference = np.array(reference)
        ref_mean = reference.mean(axis=0)
        ref_noise = reference.var(axis=0, ddof=1) / len(reference)  # variance of the mean, per pixel
        names = _object_index(scene, SIZE)
        regions = {"all": np.ones((SIZE, SIZE), bool)}
        for name in ("floor", "back wall", "sphere", "cube", "ceiling"):
            regions[name] = names == name

        def errors(image):
            out = {}
            for region, mask in regions.items():
                squared = ((image - ref_mean) ** 2 - ref_noise)[mask].mean()
                out[region] = round(math.sqrt(max(squared, 0.0)) / float(ref_mean[mask].mean()), 5)
            return out

        for seconds in args.times:
            for seed in range(args.seeds):
                scene.render.engine = 'ADAPTIVE_PPM'
                settings = scene.adaptive_ppm
                settings.passes, settings.time_limit, settings.seed, settings.max_bounces = 0, seconds, seed, 32
                start = time.perf_counter()
                image = _render(scene, Path(tmp) / "ours.exr")
                rows.append(dict(engine="adaptive_ppm", seconds=seconds, seed=seed,
                                 wall=round(time.perf_counter() - start, 2), error=errors(image)))
                print(json.dumps(rows[-1]), flush=True)
                configure_reference_cycles(scene, 1_000_000, seed=seed + 1, bounces=32)
                scene.cycles.time_limit = seconds
                start = time.perf_counter()
                image = _render(scene, Path(tmp) / "cycles.exr")
                rows.append(dict(engine="cycles", seconds=seconds, seed=seed,
                                 wall=round(time.perf_counter() - start, 2), error=errors(image)))
                print(json.dumps(rows[-1]), flush=True)
                scene.cycles.time_limit = 0.0
    summary = {}
    for row in rows:
        key = f"{row['engine']} {row['seconds']:g} s"
        for region, value in row["error"].items():
            summary.setdefault(key, {}).setdefault(region, []).append(value)
    summary = {k: {r: round(float(np.mean(v)), 5) for r, v in regions_.items()} for k, regions_ in summary.items()}
    result = dict(size=SIZE, reference_samples=args.reference_samples, seeds=args.seeds, rows=rows,
                  mean_relative_rmse=summary, load_average_before=load_before,
                  load_average_after=[round(x, 2) for x in os.getloadavg()])
    print(json.dumps(summary, indent=1))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
