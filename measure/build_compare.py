"""Time per pass of one scene in two builds of the engine, alternately, in one run:
`python -m measure.build_compare --other /path/to/other/venv/bin/python [--scene cornell_box_diffuse]
[--other-addon /path/to/the/other/commit]`.

Each round renders the scene once with this interpreter's engine and once with
the other's (a venv with another build installed: an older commit, another
compiler flag), each in a fresh child process, so that load changes hit both.
Prints seconds per pass per build and their ratio, with the load average. With --images, each
build's image after its passes (the same seed in both) is compared too: their RMS difference, and
each one's RMSE against the scene's reference at that size where measure/references has one.

The built-in scenes go to the engine directly. Blender's default scene (default_diffuse: its cube a
plain Diffuse BSDF, default_principled: as the factory file has it; measure.user_scenes builds both)
goes through bpy and the add-on's export, with the add-on's defaults. The other build then needs the
add-on of its own commit, since the scene arrays change with the engine: --other-addon names that
commit's source tree (a git worktree), whose adaptive_ppm_addon its child imports.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .machine_load import load_average

BUILT_IN_SCENES = ("cornell_box_diffuse", "cornell_box", "occluded_plane")
BLENDER_SCENES = ("default_diffuse", "default_principled")
SCENES = BUILT_IN_SCENES + BLENDER_SCENES


def _built_in_renderer(scene_name, width, height, photons):
    import adaptive_ppm_native as native
    from adaptive_ppm_native import scenes
    spec = {"cornell_box_diffuse": lambda: scenes.diffuse_variant(scenes.cornell_box()),
            "cornell_box": scenes.cornell_box, "occluded_plane": scenes.occluded_plane}[scene_name]()
    return native, native.Renderer(spec.native_scene(), spec.native_camera(width, height),
                                   native.Settings(photons_per_pass=photons, threads=0))


def _blender_renderer(scene_name, width, height, photons, addon):
    """The Renderer the add-on (of `addon`'s tree, or this one) makes of Blender's default scene."""
    import bpy  # first: before anything that loads native libraries
    if addon:
        sys.path.insert(0, addon)
    import adaptive_ppm_addon
    from adaptive_ppm_addon.engine import ENGINE_ID
    from adaptive_ppm_addon.export import export_scene
    from adaptive_ppm_addon.native_module import import_native
    from adaptive_ppm_addon.render_settings import native_settings
    from .user_scenes import build
    assert Path(adaptive_ppm_addon.__file__).is_relative_to(Path(addon or Path(__file__).parents[1]))
    adaptive_ppm_addon.register()
    scene = build(scene_name)
    scene.render.engine = ENGINE_ID
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = width, height, 100
    scene.adaptive_ppm.photons_per_pass, scene.adaptive_ppm.threads = photons, 0
    native = import_native()
    exported = export_scene(bpy.context.evaluated_depsgraph_get(), native)
    return native, native.Renderer(native.Scene(**exported.scene_arrays), native.Camera(**exported.camera_arrays),
                                   native_settings(native, scene.adaptive_ppm, False))


def _child(scene_name: str, width: int, height: int, photons: int, passes: int, addon: str, image_out: str) -> None:
    if scene_name in BLENDER_SCENES:
        native, renderer = _blender_renderer(scene_name, width, height, photons, addon)
    else:
        native, renderer = _built_in_renderer(scene_name, width, height, photons)
    renderer.run_pass()  # warm-up: first-pass allocations
    start = time.perf_counter()
    for _ in range(passes):
        renderer.run_pass()
    seconds = (time.perf_counter() - start) / passes
    if image_out:
        import numpy as np
        image = np.zeros((height, width, 4), np.float32)
        renderer.image(image)
        np.save(image_out, image[..., :3])
    print(json.dumps({"seconds_per_pass": seconds, "module": native.__file__}))


def _compare_images(paths: dict, scene_name: str, size: tuple) -> None:
    """The two builds' images: their difference, and each one's error against the reference."""
    import numpy as np
    from . import reference
    images = {name: np.load(path) for name, path in paths.items()}
    difference = float(np.sqrt(np.mean((images["this"] - images["other"]) ** 2)))
    print(f"the builds' images (the last round's, the same seed): RMS difference {difference:.3g}")
    directory = reference.REFERENCE_DIR / str(size[0])
    if size[0] != size[1] or not reference.paths(scene_name, "engine", directory)[0].exists() and \
            not reference.paths(scene_name, "cycles", directory)[0].exists():
        print("  (no reference at this size)")
        return
    ref, variance, _ = reference.best(scene_name, directory)
    for name, image in images.items():
        rmse = float(np.sqrt(max(np.mean((image - ref) ** 2) - np.mean(variance), 0.0)))
        print(f"  {name:>5} build: RMSE against the reference {rmse:.5g} (the reference's own noise removed)")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--other", required=True, help="the other build's Python interpreter")
    parser.add_argument("--scene", choices=SCENES, default="cornell_box_diffuse")
    parser.add_argument("--size", type=int, default=256, help="a square image of this side")
    parser.add_argument("--resolution", metavar="WxH", help="instead of --size, e.g. 1920x1080")
    parser.add_argument("--photons", type=int, default=100_000)
    parser.add_argument("--passes", type=int, default=8)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--other-addon", default="", help="for the Blender scenes: the other commit's source tree")
    parser.add_argument("--images", action="store_true", help="also compare the builds' images (see above)")
    parser.add_argument("--image-out", default="", help=argparse.SUPPRESS)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.resolution.lower().split("x")) if args.resolution else (args.size,) * 2
    if args.child:
        _child(args.scene, width, height, args.photons, args.passes, args.other_addon, args.image_out)
        return
    root = Path(__file__).resolve().parent.parent
    builds = {"this": sys.executable, "other": args.other}
    addons = {"this": "", "other": args.other_addon}
    if args.scene in BLENDER_SCENES and not args.other_addon:
        parser.error(f"--scene {args.scene} needs --other-addon: the other build's add-on exports its scene")
    seconds = {name: [] for name in builds}
    modules = {}
    print(f"{args.scene} at {width}x{height}, {args.photons} photons per pass, {args.passes} passes a run")
    print(f"load average before: {load_average()}")
    scratch = tempfile.TemporaryDirectory()
    image_paths = {name: os.path.join(scratch.name, f"{name}.npy") for name in builds} if args.images else {}
    for _ in range(args.rounds):
        for name, python in builds.items():
            done = subprocess.run([python, "-m", "measure.build_compare", "--child", "--other", "-",
                                   "--scene", args.scene, "--resolution", f"{width}x{height}",
                                   "--photons", str(args.photons),
                                   "--passes", str(args.passes), "--other-addon", addons[name],
                                   "--image-out", image_paths.get(name, "")],
                                  cwd=root, capture_output=True, text=True, check=True)
            report = json.loads(done.stdout.strip().splitlines()[-1])
            seconds[name].append(report["seconds_per_pass"])
            modules[name] = report["module"]
    for name in builds:
        print(f"{name:>5} build ({modules[name]}): {min(seconds[name]):.4f} s per pass (best of {args.rounds}), "
              f"runs {', '.join(f'{s:.4f}' for s in seconds[name])}")
    print(f"this / other, best time per pass: {min(seconds['this']) / min(seconds['other']):.3f}")
    if image_paths:
        _compare_images(image_paths, args.scene, (width, height))
    print(f"load average after: {load_average()}")


if __name__ == "__main__":
    main()
