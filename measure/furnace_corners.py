"""The furnace's edges and corners (issue 18): `.venv/bin/python -m measure.furnace_corners
[--size 64] [--passes 20] [--seeds 1 2 3 4]`.

A closed 2 m box whose walls emit 1 and reflect 0.5 (adaptive_ppm_native.scenes.furnace), seen
from inside towards a corner: the radiance is 2.0 everywhere, so any departure is the estimator's
(the kernel reaching past an edge or into a corner reads low). The engine's defaults otherwise,
in the three light-transport modes (MODES). Prints, per mode, the image mean and the lowest and highest 8x8 block
means of the mean over seeds, relative to 2.0, with the seeds' spread of the image mean.
"""
from __future__ import annotations

import argparse

import adaptive_ppm_native as native
import numpy as np

from adaptive_ppm_native import scenes

from .machine_load import load_average

EXPECTED = 2.0
BLOCK = 8


# (direct_light, indirect_light): the three ways the engine carries light.
MODES = (("SAMPLED", "PHOTONS"), ("SAMPLED", "FINAL_GATHER"), ("PHOTONS", "PHOTONS"))


def render(spec, size, passes, seed, direct_light, indirect_light="PHOTONS"):
    settings = native.Settings(seed=seed, direct_light=direct_light, indirect_light=indirect_light,
                               max_bounces=64, photons_per_pass=100_000)
    renderer = native.Renderer(spec.native_scene(), spec.native_camera(size, size), settings)
    for _ in range(passes):
        renderer.run_pass()
    image = np.zeros((size, size, 4), np.float32)
    renderer.image(image)
    return image[..., :3].astype(np.float64), renderer.stats()


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--size", type=int, default=64)
    p.add_argument("--passes", type=int, default=20)
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4])
    a = p.parse_args(argv)
    spec = scenes.furnace(emission=1.0, albedo=0.5)
    print(f"load average before: {load_average()}")
    for direct, indirect in MODES:
        mode = f"direct {direct}, indirect {indirect}"
        images = [render(spec, a.size, a.passes, seed, direct, indirect)[0] for seed in a.seeds]
        mean = np.mean(images, axis=0)
        blocks = mean.reshape(a.size // BLOCK, BLOCK, a.size // BLOCK, BLOCK, 3).mean(axis=(1, 3, 4))
        spread = np.std([image.mean() for image in images], ddof=1) / np.sqrt(len(images))
        print(f"{mode}: {a.size}x{a.size}, {a.passes} passes, {len(images)} seeds: mean {mean.mean():.4f} "
              f"({mean.mean() / EXPECTED - 1:+.2%}, seeds' standard error {spread / EXPECTED:.2%}), 8x8 blocks "
              f"{blocks.min():.4f} to {blocks.max():.4f} ({blocks.min() / EXPECTED - 1:+.2%} to "
              f"{blocks.max() / EXPECTED - 1:+.2%})", flush=True)
    print(f"load average after: {load_average()}")


if __name__ == "__main__":
    main()
