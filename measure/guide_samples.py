"""What the denoiser's guides cost with more paths where they vary, in one run:
`.venv/bin/python -m measure.guide_samples [--size 256] [--varying 128] [--rounds 3]`.

The add-on traces adaptive_ppm_addon.denoising.FEATURE_SAMPLES camera paths per pixel for the
Denoising Albedo and Normal, and VARYING_FEATURE_SAMPLES in all where those paths disagree (edges,
glass; a few pixels of textures and bumps). For each scene (Blender's default cube, the HDRI user scene, the cube and sphere
with each textured material of measure.program_scenes, the catalog's Cornell box with glass):
the seconds of the guides with 16 paths everywhere and with --varying where they vary (best of
--rounds), their ratio, the share of pixels that took the extra paths (those whose guides changed),
and for scale the seconds of the scene's first render pass (the engine's default Settings). Prints
the load average.
"""
from __future__ import annotations

import argparse
import time

import bpy  # first: before anything that loads native libraries
import numpy as np

from adaptive_ppm_addon.denoising import FEATURE_SAMPLES

from .program_scenes import LIT_MATERIALS, cube_and_sphere_scene, with_program_materials
from .machine_load import load_average


def _blender_scene(name, size):
    from . import user_scenes
    if name in LIT_MATERIALS:
        bpy.ops.wm.read_factory_settings(use_empty=True)
        return with_program_materials(cube_and_sphere_scene(size), name)
    scene = user_scenes.build(name)
    user_scenes.set_output(scene, size, size, "")
    return scene


def renderer_of(name, size, native):
    if name == "cornell_box":
        from adaptive_ppm_native import scenes
        spec = scenes.cornell_box()
        return native.Renderer(spec.native_scene(), spec.native_camera(size, size), native.Settings(threads=0))
    from adaptive_ppm_addon.export.scene import export_scene
    _blender_scene(name, size)
    exported = export_scene(bpy.context.evaluated_depsgraph_get(), native)
    return native.Renderer(native.Scene(**exported.scene_arrays), native.Camera(**exported.camera_arrays),
                           native.Settings(threads=0))


def guide_seconds(renderer, varying, rounds):
    """(best seconds, albedo, normal) of the guides with `varying` paths where they vary (0: none more)."""
    shape = (renderer.height, renderer.width, 3)
    albedo, normal = np.zeros(shape, np.float32), np.zeros(shape, np.float32)
    seconds = []
    for _ in range(rounds):
        start = time.perf_counter()
        renderer.denoising_features(albedo, normal, samples=FEATURE_SAMPLES, varying_samples=varying)
        seconds.append(time.perf_counter() - start)
    return min(seconds), albedo, normal


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--varying", type=int, default=128)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--scenes", nargs="*", default=["default_diffuse", "hdri", *LIT_MATERIALS, "cornell_box"])
    args = parser.parse_args(argv)
    import adaptive_ppm_addon
    from adaptive_ppm_addon.native_module import import_native
    adaptive_ppm_addon.register()
    native = import_native()
    print(f"{args.size}x{args.size}: guides of {FEATURE_SAMPLES} paths a pixel, and {args.varying} where they vary")
    print(f"load average before: {load_average()}", flush=True)
    for name in args.scenes:
        renderer = renderer_of(name, args.size, native)
        start = time.perf_counter()
        renderer.run_pass()
        pass_seconds = time.perf_counter() - start
        plain, albedo, normal = guide_seconds(renderer, 0, args.rounds)
        more, albedo_more, normal_more = guide_seconds(renderer, args.varying, args.rounds)
        changed = ((albedo != albedo_more) | (normal != normal_more)).any(axis=-1).mean()
        print(f"{name}: guides {plain:.3f} s, with {args.varying} where they vary {more:.3f} s "
              f"({more / plain:.2f}x); pixels that took more: {100 * changed:.1f}%; one render pass "
              f"{pass_seconds:.3f} s", flush=True)
    print(f"load average after: {load_average()}")


if __name__ == "__main__":
    main()
