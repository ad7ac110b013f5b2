"""The scenes users render (measure.user_scenes) by issue 21's agreement rule, in one run:
`python -m measure.user_scene_agreement [--scenes hdri ...] [--size 256] [--seeds 4] [--passes 32] [--samples 256]`.

For each scene, the share of 8 x 8 blocks agreeing with Cycles within 3% plus the noise
(measure.block_agreement): our --seeds renders of --passes passes (100,000 photons, 8 bounces, the
add-on's defaults otherwise) against two Cycles seeds of --samples samples, in this process, at
--size x --size. Prints the load average before and after."""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import bpy  # noqa: F401  (first: before anything that loads native libraries)

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from .block_agreement import render_agreement  # noqa: E402
from .user_scenes import SCENES, build  # noqa: E402
from .machine_load import load_average  # noqa: E402


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", nargs="*", choices=SCENES, default=["hdri"])
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--passes", type=int, default=32)
    parser.add_argument("--samples", type=int, default=256)
    args = parser.parse_args(argv)
    import adaptive_ppm_addon
    adaptive_ppm_addon.register()
    print(f"Blender {bpy.app.version_string}; {args.size}x{args.size}; ours {args.seeds} seeds x {args.passes} "
          f"passes, Cycles 2 seeds x {args.samples} samples")
    print(f"load average before: {load_average()}")
    with tempfile.TemporaryDirectory() as directory:
        for name in args.scenes:
            share, report, noise = render_agreement(lambda: build(name), args.size, args.seeds, args.passes,
                                                    args.samples, Path(directory), name)
            print(f"{report}; noise part of the tolerance {noise:.3f} of the signal")
    print(f"load average after: {load_average()}")


if __name__ == "__main__":
    main()
