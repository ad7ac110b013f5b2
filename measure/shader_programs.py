"""What shader-node programs cost and how well they agree with Cycles (issue 21's goals), in one run:
`python -m measure.shader_programs [--size 256] [--rounds 5] [--seeds 4] [--passes 32] [--samples 256]`.

For each material of measure.program_scenes.LIT_MATERIALS on the floor and the sphere of the sunlit
cube-and-sphere scene (a ramped Checker on Base Color, a Checker on Glossy roughness, Mix Shaders by
Fresnel and by Layer Weight):
- the time per pass of the engine with the program and with its twin (the same lobes, the program's link
  removed so the socket's own value is used), best of --rounds, the two alternating in one process;
- the share of 8 x 8 blocks agreeing with Cycles within 3% plus the noise (measure.block_agreement), our
  --seeds renders of --passes passes against two Cycles seeds of --samples samples.
Prints the load average before and after."""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import bpy  # first: before anything that loads native libraries

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from .block_agreement import render_agreement  # noqa: E402
from .program_scenes import LIT_MATERIALS, cube_and_sphere_scene, with_program_materials  # noqa: E402
from .machine_load import load_average  # noqa: E402


def fresh_scene(material, size, constant=False):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return with_program_materials(cube_and_sphere_scene(size), material, constant=constant)


def renderer_of(scene, native, photons):
    from adaptive_ppm_addon.export.scene import export_scene
    exported = export_scene(bpy.context.evaluated_depsgraph_get(), native)
    renderer = native.Renderer(native.Scene(**exported.scene_arrays), native.Camera(**exported.camera_arrays),
                               native.Settings(photons_per_pass=photons, threads=0, max_bounces=8))
    return renderer, exported


def seconds_per_pass(material, size, rounds, photons):
    """(best seconds per pass with the program, with its twin, whether the program compiled)."""
    from adaptive_ppm_addon.native_module import import_native
    native = import_native()
    renderers = {}
    compiled = False
    for constant in (False, True):
        renderer, exported = renderer_of(fresh_scene(material, size, constant), native, photons)
        renderer.run_pass()  # first-pass allocations
        renderers[constant] = renderer
        compiled = compiled or (not constant and "nodes" in exported.scene_arrays)
    times = {False: [], True: []}
    for _ in range(rounds):
        for constant, renderer in renderers.items():
            start = time.perf_counter()
            renderer.run_pass()
            times[constant].append(time.perf_counter() - start)
    return min(times[False]), min(times[True]), compiled


def agreement(material, size, seeds, passes, samples, directory):
    return render_agreement(lambda: fresh_scene(material, size), size, seeds, passes, samples, directory, material)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--photons", type=int, default=100_000)
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--passes", type=int, default=32)
    parser.add_argument("--samples", type=int, default=256)
    parser.add_argument("--materials", nargs="*", default=list(LIT_MATERIALS))
    args = parser.parse_args(argv)
    import adaptive_ppm_addon
    adaptive_ppm_addon.register()
    print(f"cube and sphere over a floor, {args.size}x{args.size}, {args.photons} photons per pass")
    print(f"load average before: {load_average()}")
    with tempfile.TemporaryDirectory() as directory:
        for material in args.materials:
            program, twin, compiled = seconds_per_pass(material, args.size, args.rounds, args.photons)
            share, report, noise = agreement(material, args.size, args.seeds, args.passes, args.samples,
                                             Path(directory))
            print(f"{material}: program compiled {compiled}; {program:.4f} s per pass with it, {twin:.4f} s "
                  f"without (best of {args.rounds}): {program / twin:.3f}x")
            print(f"  {report}; noise part of the tolerance {noise:.3f} of the signal")
    print(f"load average after: {load_average()}")


if __name__ == "__main__":
    main()
