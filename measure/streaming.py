"""Streaming benchmark: `python -m measure.streaming [--blender blender]` (needs the bpy module).

Renders the built-in Cornell box at 1920x1080 through Blender's render operator with the
real engine, for a fixed time (10 s by default), once with fast passes (10,000 photons)
and once with slow ones (1,000,000 photons), and prints the share of the render spent
streaming the image into Blender's result (first and final image included), the number
of refreshes and their mean cost, with the load average: the product's promise is under
5% for a render of 10 s or more on any machine speed (refresh_scheduler.py).

--blender BINARY also runs it in that Blender binary (Debian's 3.4, where issue 22 measured a refresh at 1.4 s
at 960x540 before issue 22), as `BINARY -b --factory-startup --python measure/streaming.py -- ...`,
and prints its lines after this process's.
"""
import argparse
import os
import subprocess
import sys
from pathlib import Path

import bpy  # noqa: F401  (before the engine: Blender's libraries first)

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the checkout, for the add-on

import adaptive_ppm_addon  # noqa: E402
from adaptive_ppm_addon import builtin_scene, engine  # noqa: E402
from measure.machine_load import load_average  # noqa: E402


def measure(scene, photons_per_pass, seconds):
    settings = scene.adaptive_ppm
    settings.photons_per_pass = photons_per_pass
    settings.passes = 0
    settings.time_limit = seconds
    settings.refresh_interval = 0.0  # the budget alone decides
    bpy.ops.render.render(scene=scene.name)
    stats = dict(engine.last_render_stats)
    if "error" in stats:
        sys.exit(f"measure.streaming: the render failed: {stats['error']}")
    refreshes = len(stats["refresh_passes"])
    share = stats["streaming_seconds"] / stats["render_seconds"]
    print(f"{photons_per_pass:>9,} photons per pass: {stats['passes']:4d} passes in {stats['render_seconds']:6.2f} s, "
          f"{refreshes:3d} refreshes of {1000 * stats['streaming_seconds'] / refreshes:6.1f} ms on average, "
          f"streaming {stats['streaming_seconds']:.3f} s = {share:.2%} of the render (target < 5%)   "
          f"load average {load_average()}", flush=True)
    return share


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="time limit of each render (10)")
    parser.add_argument("--resolution", default="1920x1080", help="WIDTHxHEIGHT (1920x1080)")
    parser.add_argument("--photons", type=int, nargs="+", default=[10_000, 1_000_000],
                        help="photons per pass, one render each (10000 1000000: fast and slow passes)")
    parser.add_argument("--blender", help="also measure in this Blender binary (e.g. Debian's blender)")
    if argv is None:  # inside a Blender binary, its own arguments come before "--"
        argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.resolution.lower().split("x"))

    bpy.ops.wm.read_factory_settings(use_empty=True)
    adaptive_ppm_addon.register()
    scene = builtin_scene.cornell_box_scene(bpy.context.scene)
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    print(f"Blender {bpy.app.version_string}: streaming at {width}x{height}, Cornell box, {args.seconds:g} s per "
          f"render, {os.cpu_count()} cores; load average before {load_average()}", flush=True)
    for photons in args.photons:
        measure(scene, photons, args.seconds)
    if args.blender:
        own = [a for i, a in enumerate(argv) if a != "--blender" and (i == 0 or argv[i - 1] != "--blender")]
        run = subprocess.run([args.blender, "-b", "--factory-startup", "--python", __file__, "--", *own],
                             capture_output=True, text=True)
        lines = [line for line in run.stdout.splitlines() if "photons per pass" in line or "streaming at" in line]
        if run.returncode != 0 or not lines:
            sys.exit(f"measure.streaming: {args.blender} failed:\n{run.stdout[-2000:]}{run.stderr[-2000:]}")
        print("\n".join(lines), flush=True)


if __name__ == "__main__":
    main()
