"""The engine's memory at a large resolution, as the machine sees it: resident memory above the loaded
scene, after the Renderer is made and over its first passes. `python -m measure.state_memory
[--resolution 3840x2160] [--scene cornell_box] [--passes 2] [--other /path/to/other/python]`.
Each build is measured twice: keeping the error estimate (what Noise Threshold and the Error pass
need) and without it (the engine's default, and what the add-on asks for otherwise).

Each build runs in a fresh child process: it loads the scene and the camera, resets the kernel's
peak (/proc/self/clear_refs), makes the Renderer, runs the passes and reads VmRSS and VmHWM. No
image is read back, so the figures are the engine's alone: its per-pixel state
(state_bytes_per_pixel()), the photon grids and the tiles' buffers (and a build before the 64-byte
state's per-pass scratch). With --other
the same is run with another build's interpreter (a venv or a PYTHONPATH wrapper holding it), and
both are printed with the load average.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

from .machine_load import load_average

GIB = 2**30


def _status_bytes(field: str) -> int:
    with open("/proc/self/status", encoding="ascii") as status:
        for line in status:
            if line.startswith(field + ":"):
                return int(line.split()[1]) * 1024
    raise RuntimeError(f"{field} not in /proc/self/status")


def _child(scene_name: str, width: int, height: int, passes: int, photons: int, error_estimate: bool) -> dict:
    import adaptive_ppm_native as native
    from adaptive_ppm_native import scenes
    spec = {"cornell_box": scenes.cornell_box, "occluded_plane": scenes.occluded_plane}[scene_name]()
    scene, camera = spec.native_scene(), spec.native_camera(width, height)
    settings = native.Settings(photons_per_pass=photons, threads=0)
    if hasattr(settings, "error_estimate"):  # (a build from before the setting existed always keeps it)
        settings.error_estimate = error_estimate
    loaded = _status_bytes("VmRSS")
    with open("/proc/self/clear_refs", "w", encoding="ascii") as clear:
        clear.write("5")  # VmHWM := VmRSS
    renderer = native.Renderer(scene, camera, settings)
    made = _status_bytes("VmRSS")
    for _ in range(passes):
        assert renderer.run_pass()
    stats = renderer.stats()
    return {"module": native.__file__, "state_bytes_per_pixel": stats["state_bytes_per_pixel"],
            # (builds before the state of 64 bytes took a per-pixel scratch in each pass)
            "pass_scratch_bytes_per_pixel": getattr(native, "PASS_SCRATCH_BYTES_PER_PIXEL", 0),
            "state_bytes_reported": stats["state_bytes"], "rss_loaded": loaded,
            "rss_made_above_loaded": made - loaded, "rss_after_above_loaded": _status_bytes("VmRSS") - loaded,
            "peak_above_loaded": _status_bytes("VmHWM") - loaded,
            "seconds_per_pass": stats["seconds"]["total"] / max(passes, 1)}


def _run(python: str, a, error_estimate: bool = True) -> dict:
    done = subprocess.run([python, "-m", "measure.state_memory", "--child", "--scene", a.scene, "--resolution",
                           a.resolution, "--passes", str(a.passes), "--photons", str(a.photons)]
                          + ([] if error_estimate else ["--without-error-estimate"]),
                          capture_output=True, text=True, cwd=os.path.dirname(os.path.dirname(__file__)))
    if done.returncode != 0:
        sys.exit(f"state_memory: the child failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _print(label: str, r: dict, pixels: int) -> None:
    print(f"{label} ({r['module']}):")
    print(f"  state_bytes_per_pixel {r['state_bytes_per_pixel']} (+ {r['pass_scratch_bytes_per_pixel']} pass "
          f"scratch): {r['state_bytes_per_pixel'] * pixels / GIB:.3f} GiB for {pixels} pixels")
    print(f"  engine's own count after the passes: {r['state_bytes_reported'] / GIB:.3f} GiB")
    print(f"  resident above the loaded scene: {r['rss_made_above_loaded'] / GIB:.3f} GiB made, "
          f"{r['rss_after_above_loaded'] / GIB:.3f} GiB after the passes, peak {r['peak_above_loaded'] / GIB:.3f} GiB")
    print(f"  {r['seconds_per_pass']:.3f} s per pass")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scene", choices=("cornell_box", "occluded_plane"), default="cornell_box")
    p.add_argument("--resolution", default="3840x2160", metavar="WxH")
    p.add_argument("--passes", type=int, default=2)
    p.add_argument("--photons", type=int, default=100_000)
    p.add_argument("--other", help="another build's Python interpreter, measured the same way")
    p.add_argument("--without-error-estimate", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    width, height = (int(v) for v in a.resolution.lower().split("x"))
    if a.child:
        print(json.dumps(_child(a.scene, width, height, a.passes, a.photons, not a.without_error_estimate)))
        return
    print(f"{a.scene} at {width}x{height}, {a.photons} photons per pass, {a.passes} passes")
    print("load average before: " + load_average())
    _print("this build, keeping the error estimate", _run(sys.executable, a), width * height)
    _print("this build, without the error estimate", _run(sys.executable, a, error_estimate=False), width * height)
    if a.other:
        _print("other build, keeping the error estimate", _run(a.other, a), width * height)
        _print("other build, without the error estimate", _run(a.other, a, error_estimate=False), width * height)
    print("load average after: " + load_average())


if __name__ == "__main__":
    main()
