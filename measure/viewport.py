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
from measure.machine_load import load_average  # noqa: E402

REGION = (1057, 694)
# A safety net for a viewport worker that neither fails nor draws, not a speed figure.
FIRST_IMAGE_SECONDS = 600


def _dense_cornell_box():
    """The Cornell box whose glass sphere has about 100,000 triangles."""
    spec = scenes.cornell_box()
    index = next(i for i, o in enumerate(spec.objects) if o.name == "glass_sphere")
    dense = scenes.uv_sphere("glass_sphere", scenes.CORNELL_SPHERE_CENTER, scenes.CORNELL_SPHERE_RADIUS,
                             spec.objects[index].material, segments=256, rings=200)
    spec.objects[index] = dense
    return spec


def _camera_view(scene, region):
    depsgraph = bpy.context.evaluated_depsgraph_get()
    camera = scene.camera
    projection = camera.evaluated_get(depsgraph).calc_matrix_camera(depsgraph, x=region[0], y=region[1])
    return region_view(region[0], region[1], camera.matrix_world.inverted(), projection)


def _failed(spec, reason):
    """End the measurement with one line (exit status 1)."""
    sys.exit(f"measure.viewport: {spec.name}: {reason}")


def _first_image_passes(session, view, scene, spec):
    """Wait for the session's first image (as view_draw asks for it); its passes. A session that
    says an error, or whose worker ended without an image, ends the measurement at once; one
    that shows nothing for FIRST_IMAGE_SECONDS too."""
    deadline = time.monotonic() + FIRST_IMAGE_SECONDS
    while True:
        image, passes = session.draw_image(view, scene)  # also takes the worker's error
        if image is not None:
            return passes
        if session.error is not None:
            _failed(spec, session.error)
        if session.worker is None or not session.worker.running:
            # It may have set its error after draw_image above looked: ask once more.
            session.draw_image(view, scene)
            _failed(spec, session.error or "the viewport worker ended without an image")
        if time.monotonic() >= deadline:
            _failed(spec, f"no viewport image after {FIRST_IMAGE_SECONDS} s")
        time.sleep(0.001)


def measure(spec, seconds, region=REGION):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    adaptive_ppm_addon.register()
    session = None
    try:
        scene = builtin_scene.build_scene(spec, bpy.context.scene)
        view = _camera_view(scene, region)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        triangles = sum(len(o.triangles) for o in spec.objects)
        session = ViewportSession(request_redraw=lambda: None)
        start = time.perf_counter()
        session.update(depsgraph, view)
        exported = time.perf_counter()
        passes = _first_image_passes(session, view, scene, spec)
        first = time.perf_counter()
        time.sleep(seconds)
        _, later_passes = session.draw_image(view, scene)
        rate = (later_passes - passes) / (time.perf_counter() - first)
        if session.error is not None:  # the worker failed after the first image
            _failed(spec, session.error)
        print(f"{spec.name:<12} {triangles:>7} triangles  {region[0]}x{region[1]}  "
              f"export + scene {exported - start:6.3f} s   first image {first - start:6.3f} s   "
              f"{rate:5.1f} passes/s ({scene.adaptive_ppm.viewport_photons_per_pass} photons each)", flush=True)
    finally:
        if session is not None:
            session.stop()
        adaptive_ppm_addon.unregister()


def _region(text):
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, got {text!r}")
    return width, height


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=5.0, help="how long to count passes after the first image")
    parser.add_argument("--region", type=_region, default=REGION, metavar="WxH",
                        help=f"the viewport region's size ({REGION[0]}x{REGION[1]})")
    args = parser.parse_args(argv)
    print(f"load average before: {load_average()}   cores: {os.cpu_count()}")
    box = scenes.cornell_box()
    measure(box, args.seconds, args.region)
    dense = _dense_cornell_box()
    dense.name = "dense_sphere"
    measure(dense, args.seconds, args.region)
    print(f"load average after:  {load_average()}")


if __name__ == "__main__":
    main()
