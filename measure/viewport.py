"""The Rendered viewport's responsiveness: `python -m measure.viewport [--seconds S]`.

For the built-in Cornell box and the same box with a 100k-triangle sphere, at the size of
a viewport region in Blender's default layout on a 1280x800 screen (1057x694), with the
add-on's viewport defaults: the time from a change (view_update) to the first image, and
the viewport passes per second after it. Driven through ViewportSession as the engine's
view_update and view_draw drive it, in the bpy module (no window; drawing is not timed).
Prints the load average before and after: the figures are only as quiet as the machine.
"""
import argparse
import os
import sys
import time
from pathlib import Path

import bpy  # noqa: F401  (before the engine: Blender's libraries first)

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import adaptive_ppm_addon  # noqa: E402
from adaptive_ppm_addon import builtin_scene  # noqa: E402
from adaptive_ppm_addon.viewport import ViewportSession, region_view  # noqa: E402
from adaptive_ppm_native import scenes  # noqa: E402

REGION = (1057, 694)


def _dense_cornell_box():
    """The Cornell box whose glass sphere has about 100,000 triangles."""
    spec = scenes.cornell_box()
    index = next(i for i, o in enumerate(spec.objects) if o.name == "glass_sphere")
    dense = scenes.uv_sphere("glass_sphere", scenes.CORNELL_SPHERE_CENTER, scenes.CORNELL_SPHERE_RADIUS,
                             spec.objects[index].material, segments=256, rings=200)
    spec.objects[index] = dense
    return spec


def _camera_view(scene):
    depsgraph = bpy.context.evaluated_depsgraph_get()
    camera = scene.camera
    projection = camera.evaluated_get(depsgraph).calc_matrix_camera(depsgraph, x=REGION[0], y=REGION[1])
    return region_view(REGION[0], REGION[1], camera.matrix_world.inverted(), projection)


def measure(spec, seconds):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    adaptive_ppm_addon.register()
    try:
        scene = builtin_scene.build_scene(spec, bpy.context.scene)
        view = _camera_view(scene)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        triangles = sum(len(o.triangles) for o in spec.objects)
        session = ViewportSession(request_redraw=lambda: None)
        start = time.perf_counter()
        session.update(depsgraph, view)
        exported = time.perf_counter()
        while True:
            image, passes = session.draw_image(view, scene)
            if image is not None:
                break
            time.sleep(0.001)
        first = time.perf_counter()
        time.sleep(seconds)
        _, later_passes = session.draw_image(view, scene)
        rate = (later_passes - passes) / (time.perf_counter() - first)
        session.stop()
        print(f"{spec.name:<12} {triangles:>7} triangles  {REGION[0]}x{REGION[1]}  "
              f"export + scene {exported - start:6.3f} s   first image {first - start:6.3f} s   "
              f"{rate:5.1f} passes/s ({scene.adaptive_ppm.viewport_photons_per_pass} photons each)", flush=True)
    finally:
        adaptive_ppm_addon.unregister()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=5.0, help="how long to count passes after the first image")
    args = parser.parse_args(argv)
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())}   cores: {os.cpu_count()}")
    box = scenes.cornell_box()
    measure(box, args.seconds)
    dense = _dense_cornell_box()
    dense.name = "dense_sphere"
    measure(dense, args.seconds)
    print(f"load average after:  {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
