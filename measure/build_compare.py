"""Time per pass of one scene in two builds of the engine, alternately, in one run:
`python -m measure.build_compare --other /path/to/other/venv/bin/python [--scene cornell_box_diffuse]`.

Each round renders the scene once with this interpreter's engine and once with
the other's (a venv with another build installed: an older commit, another
compiler flag), each in a fresh child process, so that load changes hit both.
Prints seconds per pass per build and their ratio, with the load average.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

SCENES = ("cornell_box_diffuse", "cornell_box", "occluded_plane")


def _child(scene_name: str, width: int, height: int, photons: int, passes: int) -> None:
    import adaptive_ppm_native as native
    from adaptive_ppm_native import scenes
    spec = {"cornell_box_diffuse": lambda: scenes.diffuse_variant(scenes.cornell_box()),
            "cornell_box": scenes.cornell_box, "occluded_plane": scenes.occluded_plane}[scene_name]()
    renderer = native.Renderer(spec.native_scene(), spec.native_camera(width, height),
                               native.Settings(photons_per_pass=photons, threads=0))
    renderer.run_pass()  # warm-up: first-pass allocations
    start = time.perf_counter()
    for _ in range(passes):
        renderer.run_pass()
    print(json.dumps({"seconds_per_pass": (time.perf_counter() - start) / passes, "module": native.__file__}))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--other", required=True, help="the other build's Python interpreter")
    parser.add_argument("--scene", choices=SCENES, default="cornell_box_diffuse")
    parser.add_argument("--size", type=int, default=256, help="a square image of this side")
    parser.add_argument("--resolution", metavar="WxH", help="instead of --size, e.g. 1920x1080")
    parser.add_argument("--photons", type=int, default=100_000)
    parser.add_argument("--passes", type=int, default=8)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.resolution.lower().split("x")) if args.resolution else (args.size,) * 2
    if args.child:
        _child(args.scene, width, height, args.photons, args.passes)
        return
    root = Path(__file__).resolve().parent.parent
    builds = {"this": sys.executable, "other": args.other}
    seconds = {name: [] for name in builds}
    modules = {}
    print(f"{args.scene} at {width}x{height}, {args.photons} photons per pass, {args.passes} passes a run")
    print("load average before: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    for _ in range(args.rounds):
        for name, python in builds.items():
            done = subprocess.run([python, "-m", "measure.build_compare", "--child", "--other", "-",
                                   "--scene", args.scene, "--resolution", f"{width}x{height}",
                                   "--photons", str(args.photons),
                                   "--passes", str(args.passes)], cwd=root, capture_output=True, text=True, check=True)
            report = json.loads(done.stdout.strip().splitlines()[-1])
            seconds[name].append(report["seconds_per_pass"])
            modules[name] = report["module"]
    for name in builds:
        print(f"{name:>5} build ({modules[name]}): {min(seconds[name]):.4f} s per pass (best of {args.rounds}), "
              f"runs {', '.join(f'{s:.4f}' for s in seconds[name])}")
    print(f"this / other, best time per pass: {min(seconds['this']) / min(seconds['other']):.3f}")
    print("load average after: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))


if __name__ == "__main__":
    main()
