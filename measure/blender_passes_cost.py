"""What Blender's passes cost at the end of a render, against one pass of the render, in one run:
`python -m measure.blender_passes_cost [--resolution 1920x1080] [--photons 100000]`.

The Cornell box with glass (the scenes package) renders its first passes, then traces every data
pass (Depth, Mist, Position, Normal, the indices, Emission, Environment) and the three Cryptomatte
layers at 6 levels, as a render with all of them on does once after its last pass
(blender_passes.SAMPLES camera paths per pixel). Prints the seconds of each, best of --rounds, their
ratio, the memory of the arrays per pixel and the load average. Blender's own copy into its passes is
not included.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

import adaptive_ppm_native as native
from adaptive_ppm_native import scenes

from .machine_load import load_average

SAMPLES = 16  # adaptive_ppm_addon.blender_passes.SAMPLES (the add-on imports bpy; this does not)
LEVELS = 6    # Blender's default Cryptomatte Levels


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--resolution", default="1920x1080", metavar="WxH")
    parser.add_argument("--photons", type=int, default=100_000)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.resolution.lower().split("x"))
    spec = scenes.cornell_box()
    renderer = native.Renderer(spec.native_scene(), spec.native_camera(width, height),
                               native.Settings(photons_per_pass=args.photons, threads=0))
    print(f"cornell_box at {width}x{height}, {args.photons} photons per pass, {SAMPLES} paths a pixel for the passes")
    print(f"load average before: {load_average()}")
    renderer.run_pass()  # first-pass allocations
    pass_seconds, trace_seconds = [], []
    shapes = dict(depth=(), position=(3,), normal=(3,), object_index=(), material_index=(), mist=(),
                  emission=(3,), environment=(3,), cryptomatte_object=(2 * LEVELS,),
                  cryptomatte_material=(2 * LEVELS,), cryptomatte_asset=(2 * LEVELS,))
    arrays = {name: np.zeros((height, width) + shape, np.float32) for name, shape in shapes.items()}
    for _ in range(args.rounds):
        start = time.perf_counter()
        renderer.run_pass()
        pass_seconds.append(time.perf_counter() - start)
        start = time.perf_counter()
        renderer.data_passes(samples=SAMPLES, cryptomatte_levels=LEVELS, **arrays)
        trace_seconds.append(time.perf_counter() - start)
    bytes_per_pixel = sum(a.nbytes for a in arrays.values()) / (width * height)
    print(f"one render pass: {min(pass_seconds):.3f} s (best of {args.rounds}), runs "
          + ", ".join(f"{s:.3f}" for s in pass_seconds))
    print(f"every Blender pass, Cryptomatte included: {min(trace_seconds):.3f} s (best of {args.rounds}), runs "
          + ", ".join(f"{s:.3f}" for s in trace_seconds))
    print(f"passes / one render pass: {min(trace_seconds) / min(pass_seconds):.2f}")
    print(f"the engine's arrays for them: {bytes_per_pixel:.0f} bytes a pixel")
    print(f"load average after: {load_average()}")


if __name__ == "__main__":
    main()
