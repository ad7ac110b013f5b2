"""How long cancel() takes to stop a running pass: the wait a user has after Esc in a final render,
or the viewport after a change of the view. `python -m measure.cancel_latency [--scene cornell_box]
[--resolution 1920x1080] [--trials 8] [--photons 100000]`.

A pass of one photon batch updates its pixels in its sweep over the tiles, which cannot be undone, so
cancel() stops it only while its photons are traced and otherwise waits for the sweep to end (the pass is
then kept); Settings.prompt_cancel, which the viewport sets, keeps the pass's sums per pixel instead and
stops it at the next tile (docs/engine-state.md). For each, one renderer runs two passes (the second
timed), then in each trial a pass is cancelled at a point spread evenly over that pass's length, and the time from
cancel() to run_pass() returning is recorded. Printed with the load average.
"""
from __future__ import annotations

import argparse
import threading
import time

from .machine_load import load_average


def _latencies(native, spec, width: int, height: int, photons: int, trials: int, prompt_cancel: bool):
    settings = native.Settings(photons_per_pass=photons, threads=0, prompt_cancel=prompt_cancel)
    renderer = native.Renderer(spec.native_scene(), spec.native_camera(width, height), settings)
    assert renderer.run_pass()  # (the first pass also sets the radii: longer than the others)
    start = time.perf_counter()
    assert renderer.run_pass()
    pass_seconds = time.perf_counter() - start
    waits, kept = [], 0
    for trial in range(trials):
        outcome = []
        worker = threading.Thread(target=lambda: outcome.append(renderer.run_pass()))
        worker.start()
        time.sleep(pass_seconds * (trial + 0.5) / trials)
        asked = time.perf_counter()
        renderer.cancel()
        worker.join()
        waits.append(time.perf_counter() - asked)
        kept += bool(outcome[0])
        renderer.resume()
    return pass_seconds, waits, kept


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scene", choices=("cornell_box", "occluded_plane"), default="cornell_box")
    p.add_argument("--resolution", default="1920x1080", metavar="WxH")
    p.add_argument("--photons", type=int, default=100_000)
    p.add_argument("--trials", type=int, default=8)
    a = p.parse_args(argv)
    import adaptive_ppm_native as native
    from adaptive_ppm_native import scenes
    spec = {"cornell_box": scenes.cornell_box, "occluded_plane": scenes.occluded_plane}[a.scene]()
    width, height = (int(v) for v in a.resolution.lower().split("x"))
    print(f"{a.scene} at {width}x{height}, {a.photons} photons per pass, {a.trials} cancels spread over a pass")
    print("load average before: " + load_average())
    for prompt_cancel in (False, True):
        pass_seconds, waits, kept = _latencies(native, spec, width, height, a.photons, a.trials, prompt_cancel)
        print(f"prompt_cancel {prompt_cancel}: a pass {pass_seconds:.3f} s; cancel() to return: mean "
              f"{sum(waits) / len(waits):.3f} s, longest {max(waits):.3f} s; passes kept {kept} of {len(waits)}")
    print("load average after: " + load_average())


if __name__ == "__main__":
    main()
