"""The denoiser's Prefilter, with every image held fixed: `.venv/bin/python -m measure.denoise_prefilter
--from out/denoised [--scenes ...] [--seconds 5 20] [--size 256]`.

Reads the EXRs a `measure.denoised` run wrote into --from (each engine's Noisy Image, Denoising
Albedo and Denoising Normal, and its own denoised Combined) and denoises every Noisy Image again
with OpenImageDenoise (adaptive_ppm_addon.oidn) under each of Cycles' three prefilters (NONE: the
guides taken as noise-free; FAST: the filter allows for their noise; ACCURATE: each guide denoised
first), guided by its own engine's guides and, for ours, also by Cycles' (whose guides are averaged
over all its samples); a run with --variant adds its columns. Only the denoiser's settings change
between the columns, so the differences are the denoiser's and no render's noise. RMSE with the
reference's noise taken out, per region, as measure.denoised. The "raw" column is the Noisy Image;
"own" is the engine's denoised Combined from the run (Cycles': ACCURATE; ours: the add-on's Denoise
as built then), so that Cycles' ACCURATE column, and ours under the prefilter the run used, check
that this re-denoising is the engines' own. Prints one line per scene, time and region, and the
load average.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

import bpy  # noqa: F401  (first: Blender's OIDN and libraries before ours)
import numpy as np

from adaptive_ppm_addon import oidn

from . import catalog, masks as masks_mod, metrics
from .denoised import ALL_SCENES, _layers, reference_of, regions_of
from .machine_load import load_average


def rows_of(name, seconds, folder, size, reference_samples):
    """[(region, {column: RMSE})] of one scene and time limit."""
    ref, ref_var = reference_of(name, size, reference_samples, folder)
    region_masks = masks_mod.compute(catalog.scene(name), size, size) if name in catalog.NAMES else None
    regions = regions_of(name, region_masks, ref)
    # A run with --variant also wrote ours under other settings: that engine's columns too.
    engines = [e for e in ("cycles", "ours", "variant") if (folder / f"{name}_{seconds:g}s_{e}.exr").exists()]
    if "ours" not in engines:  # e.g. a run with --seeds, whose files carry the seed in their names
        raise SystemExit(f"{folder} has no {name}_{seconds:g}s_ours.exr: the study reads a measure.denoised run "
                         f"without --seeds, of these scenes and --seconds")
    passes = {engine: _layers(folder / f"{name}_{seconds:g}s_{engine}.exr") for engine in engines}
    images = {}
    pairs = [(engine, engine) for engine in engines] + ([("ours", "cycles")] if "cycles" in engines else [])
    for engine, guides_of in pairs:
        noisy = passes[engine]["Noisy Image"]
        albedo, normal = passes[guides_of]["Denoising Albedo"], passes[guides_of]["Denoising Normal"]
        if (engine, "own") not in images:
            images[engine, "raw"] = noisy
            images[engine, "own"] = passes[engine]["Combined"]
        for prefilter in oidn.PREFILTERS:
            key = engine if guides_of == engine else f"{engine} with Cycles' guides"
            # Rows bottom-up, as both engines hand them to the filter (it is not symmetric under a flip).
            flipped = oidn.denoise(noisy[::-1], albedo[::-1], normal[::-1], prefilter=prefilter)
            images[key, prefilter] = flipped[::-1].astype(np.float64)
    return [(region, {f"{engine} {how}": metrics.rmse_net(image, ref, ref_var, mask)
                      for (engine, how), image in images.items()})
            for region, mask in regions.items()]


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--from", dest="folder", type=Path, required=True, help="a measure.denoised --out folder")
    p.add_argument("--scenes", nargs="+", choices=ALL_SCENES, required=True)
    p.add_argument("--seconds", nargs="+", type=float, default=[5.0, 20.0])
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--reference-samples", type=int, default=2048)
    a = p.parse_args(argv)
    reason = oidn.unavailable_reason()
    if reason:
        raise SystemExit(reason)
    print(f"load average before: {load_average()} ({os.cpu_count()} cores)", flush=True)
    header = None
    for name in a.scenes:
        for seconds in a.seconds:
            for region, errors in rows_of(name, seconds, a.folder, a.size, a.reference_samples):
                if header is None:
                    header = list(errors)
                    print("| scene, region | s | " + " | ".join(header) + " |")
                    print("|---|---|" + "---|" * len(header))
                print(f"| {name}, {region} | {seconds:g} | " + " | ".join(f"{errors[k]:.4g}" for k in header) + " |",
                      flush=True)
    print(f"load average after: {load_average()}")


if __name__ == "__main__":
    main()
