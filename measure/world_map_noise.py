"""The world map's light samples: their noise at a floor under the HDRI of measure.user_scenes, and
what the map costs to build: `.venv/bin/python -m measure.world_map_noise [--samples 200000]`.

Prints, for a receiver facing +Z at the origin under user_scenes.hdri_pixels() (a sun of 1.5 degrees
radius at 35 degrees of elevation, Linear) at 512, 2048 and 4096 texels across:
- the relative standard deviation of one light sample's irradiance (sample_light on the world
  emitter: the map's cells as built), its largest sample over the mean, the share of samples
  within 3 degrees of the sun, and the deviation of the mean of 37 consecutive samples (one
  pixel's light samples over 37 passes, Sobol stratified) over 200 seeds;
- the same deviation for an ideal sampler: density exactly proportional to each texel's luminance
  times its solid angle, radiance constant over the texel (Closest), drawn independently (numpy);
- the map's cells, and the seconds a Scene takes to build with and without the map for a 512 and a
  4096 wide random image (the map is built once per export).
"""
from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

import adaptive_ppm_native as ppm

from .user_scenes import hdri_pixels
from .machine_load import load_average

REC709 = np.array([0.2126, 0.7152, 0.0722])


def floor_scene(image, world=True):
    """A 2 m square at z = 0 under a world of `image` (linear RGB (h, w, 3), row 0 at the bottom)."""
    h, w = image.shape[:2]
    positions = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
    return ppm.Scene(positions=positions, triangles=np.array([[0, 1, 2], [0, 2, 3]], np.uint32),
                     triangle_material=np.zeros(2, np.uint32), materials=ppm.records("material", [{}]),
                     image_pixels=np.ascontiguousarray(image, np.float32).reshape(-1, 3),
                     images=ppm.records("image", [dict(width=w, height=h, srgb=0)]),
                     textures=ppm.records("texture", [dict(image=0, interpolation=ppm.LINEAR)]),
                     world=ppm.records("world", [dict(texture=0 if world else -1, color=(0, 0, 0))]))


def ideal_deviation(image, samples, rng):
    """Relative deviation per sample of the ideal texel sampler at a receiver facing +Z."""
    h, w = image.shape[:2]
    luminance = image @ REC709
    theta = (1 - (np.arange(h) + 0.5) / h) * math.pi
    weights = (luminance * np.sin(theta)[:, None]).ravel()
    p = weights / weights.sum()
    k = rng.choice(p.size, samples, p=p)
    row, column = np.unravel_index(k, (h, w))
    cos_top, cos_bottom = np.cos((1 - (row + 1) / h) * math.pi), np.cos((1 - row / h) * math.pi)
    cos_theta = cos_bottom + (cos_top - cos_bottom) * rng.random(samples)
    texel_solid_angle = 2 * math.pi / w * (cos_top - cos_bottom)
    irradiance = luminance[row, column] * np.maximum(cos_theta, 0) * texel_solid_angle / p[k]
    return irradiance.std() / irradiance.mean(), irradiance.mean()


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=200_000)
    a = p.parse_args(argv)
    print(f"load average before: {load_average()} ({os.cpu_count()} cores)")
    elevation, azimuth = math.radians(35), math.radians(60)
    sun = np.array([math.cos(elevation) * math.cos(azimuth), math.cos(elevation) * math.sin(azimuth), math.sin(elevation)])
    for width in (512, 2048, 4096):
        image = hdri_pixels(width)
        scene = floor_scene(image)
        light = ppm.testing.sample_light(scene, 0, (0, 0, 0), (0, 0, 1), a.samples, seed=5)
        irradiance = light["irradiance"] @ REC709
        near_sun = np.mean(light["direction"] @ sun > math.cos(math.radians(3)))
        means = [(ppm.testing.sample_light(scene, 0, (0, 0, 0), (0, 0, 1), 37, seed=s)["irradiance"] @ REC709).mean()
                 for s in range(200)]
        rows, columns = ppm.testing.world_map_cells(scene)
        ideal, ideal_mean = ideal_deviation(image, a.samples, np.random.default_rng(1))
        print(f"{width} x {width // 2} sky, map cells {rows} x {columns}: irradiance {irradiance.mean():.4f}, "
              f"relative deviation per sample {irradiance.std() / irradiance.mean():.3f}, largest sample "
              f"{irradiance.max() / irradiance.mean():.1f} times the mean, {near_sun:.1%} of samples within 3 "
              f"degrees of the sun, mean of 37 passes' samples {np.std(means) / np.mean(means):.4f} "
              f"(independent samples would give {irradiance.std() / irradiance.mean() / math.sqrt(37):.4f}); "
              f"ideal texel sampler: irradiance {ideal_mean:.4f}, relative deviation per sample {ideal:.3f}")
    for width in (512, 4096):
        random_image = np.random.default_rng(0).random((width // 2, width, 3)).astype(np.float32)
        seconds = {}
        for with_map in (False, True):
            start = time.perf_counter()
            floor_scene(random_image, world=with_map)
            seconds[with_map] = time.perf_counter() - start
        print(f"{width} x {width // 2} image: Scene built in {seconds[False]:.3f} s without the map, "
              f"{seconds[True]:.3f} s with it")
    print(f"load average after: {load_average()}")


if __name__ == "__main__":
    main()
