"""The engine's error estimate against the actual error, and Noise Threshold's stop against Cycles',
in one bpy process: `.venv/bin/python -m measure.error_estimate [--scenes ...] [--passes 30 100 300]
[--thresholds 0.05 0.02 0.01] [--cap-seconds 120] [--size 256] [--reference-dir D] [--out out/error_estimate]`.

Scenes: the occluded plane and the Cornell box with glass (the catalog's, built in Blender by the
add-on's builder) and Blender's default scene with the cube made Diffuse (measure.user_scenes),
each with the add-on's defaults, as a user renders them. References as measure.denoised takes them
(measure/references/<size>, or --reference-dir for the catalog's; the default scene's Cycles at
--reference-samples spp, two seeds, cached in --out). Errors are of the luminance, the reference's own noise taken out.

1. Calibration. The scene exported by the add-on, rendered by the native Renderer to the largest
   of --passes; at each, per region (measure.masks: all, flat, edges, caustic, indirect; the default
   scene has no masks, only "lit"): the estimated RMSE (pooled as the engine pools it: the mean of
   the variance maps plus the mean of B^2 - W, clamped once) against the actual RMSE, their ratio, and the Spearman rank correlation of estimated
   against actual RMSE over the 8x8 blocks wholly inside the region "all" (or "lit"). "lit" is
   the set the estimate's relative error is taken over: pixels with a visible point (radius > 0)
   and luminance above 0; the relative error there is printed as estimated (Renderer.error_estimate)
   and actual (actual RMSE over the reference's mean luminance).
2. The stop. For each threshold, F12 with Noise Threshold set (Passes 0, Time Limit --cap-seconds)
   and Cycles with its Noise Threshold at the same value (adaptive sampling, 2^20 samples, the same
   time cap, no denoising, box filter 1 px): seconds, passes or whether the cap stopped it, and the
   actual relative error over "lit".
3. With --seeds N (not by default): why the variance is taken over blocks of passes. Each scene
   at --seed-size, --seed-passes passes, N independent seeds: per region, the standard deviation
   the engine estimates (its error_variance map, the mean over the seeds) and the one a spread of
   blocks of b passes gives (b = 1, 4, 16; each pass's own estimate recovered from the images of
   consecutive passes), each over the seeds' own standard deviation of the image.
4. With --tile-stop (not by default): what stopping finished tiles buys (Noise Threshold's per-tile
   part, Settings.tile_stop_threshold). For each scene and threshold, the add-on's export rendered
   with tiles stopping until the image's estimate is at or below the threshold (or --cap-seconds of
   engine time), then the same with every pixel rendering every pass, on until its actual error is
   at or below the first's (or twice the cap): the engine seconds of each to that equal actual error
   (the uniform's interpolated between its passes), their ratio, and where the uniform render's own
   estimate stopped it. Actual errors over the first render's "lit" pixels.
Prints one line per render and the load average; writes --out/summary.json and table.md.
"""
from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path

import bpy  # first: before anything that loads native libraries
import numpy as np

from . import catalog, metrics, reference, user_scenes
from .cycles import configure_reference_cycles
from .denoised import build, default_scene_reference
from .machine_load import load_average
from .imageio import read_exr
from .masks import REGIONS

SCENES = ("occluded_plane", "cornell_box", "default_diffuse")
WEIGHTS = np.array([0.2126, 0.7152, 0.0722])
BLOCK = 8


def luminance(rgb):
    return np.asarray(rgb, np.float64)[..., :3] @ WEIGHTS


def luminance_reference(name, size, samples, out, directory=None):
    """(reference luminance, the variance of its own noise) per pixel; a catalog scene's from
    `directory` (default: measure/references/<size>)."""
    if name in catalog.NAMES:
        directory = directory or reference.REFERENCE_DIR / str(size)
        reference.check_engine_build(name, directory)
        ref, ref_var, _ = reference.best(name, directory)
        # ref_var is ((seed1 - seed2) / 2)^2 per channel: the luminance's, with the channels' differences
        # of one sign (a photon or a path carries all three; independent channels would give the lower
        # bound sum w^2 var, measured to leave the glass box's actual error about 10% high at 100 passes).
        return luminance(ref), (np.sqrt(np.asarray(ref_var, np.float64)[..., :3]) @ WEIGHTS) ** 2
    default_scene_reference(name, size, samples, out)  # renders the two seeds if not cached
    seeds = [luminance(read_exr(out / f"{name}_reference_{size}_{samples}spp_seed{seed}.exr")) for seed in (0, 1)]
    return (seeds[0] + seeds[1]) / 2, metrics.pair_noise_variance(seeds[0], seeds[1])


def actual_rmse(image_luminance, ref, ref_var, mask):
    return math.sqrt(max(float(np.mean((image_luminance - ref)[mask] ** 2) - np.mean(ref_var[mask])), 0.0))


def spearman(x, y):
    rank = lambda v: np.argsort(np.argsort(v)).astype(np.float64)
    return float(np.corrcoef(rank(x), rank(y))[0, 1])


def blocks(values, size):
    h, w = values.shape
    return values[: h // size * size, : w // size * size].reshape(h // size, size, w // size, size).mean((1, 3))


def pooled_rmse(variance, bias_excess):
    """The estimated RMSE over pixels, as Renderer.error_estimate() pools it: the mean variance plus the
    mean of B^2 - W, clamped once (the Error pass clamps each pixel's, which is one-sided noise where the
    bias is small)."""
    return math.sqrt(float(np.mean(variance)) + max(float(np.mean(bias_excess)), 0.0))


def read_estimate(renderer, size):
    """The renderer's image and error maps now: (luminance, lit mask, variance V, B^2 - W) per pixel;
    lit: a visible point (radius > 0) and luminance above 0, the pixels error_estimate() pools."""
    image = np.empty((size, size, 4), np.float32)
    renderer.image(image)
    maps = {}
    for method in ("error_variance", "bias", "bias_variance", "radius"):
        maps[method] = np.empty((size, size), np.float32)
        getattr(renderer, method)(maps[method])
    value = luminance(image)
    lit = (maps["radius"] > 0) & (value > 0)
    bias_excess = maps["bias"].astype(np.float64) ** 2 - maps["bias_variance"]
    return value, lit, maps["error_variance"].astype(np.float64), bias_excess


def calibrate(name, size, checkpoints, ref, ref_var, out):
    """Renders the add-on's export of `name` with its settings; returns (rows, lit mask)."""
    renderer, region_masks = exported_renderer(name, size)
    rows, lit = [], None
    for n in range(1, max(checkpoints) + 1):
        renderer.run_pass()
        if n not in checkpoints:
            continue
        value, lit, variance, bias_excess = read_estimate(renderer, size)
        regions = {"lit": lit}
        if region_masks is not None:
            regions.update({r: region_masks.region(r) for r in REGIONS if region_masks.region(r).any()})
        estimate = renderer.error_estimate()
        row = {"scene": name, "passes": n, "seconds": renderer.stats()["seconds"]["total"],
               "relative_estimated": estimate["relative"],
               "relative_actual": actual_rmse(value, ref, ref_var, lit) / float(np.mean(ref[lit])),
               "variance_share": estimate["variance_share"], "regions": {}}
        for region, mask in regions.items():
            estimated = pooled_rmse(variance[mask], bias_excess[mask])
            actual = actual_rmse(value, ref, ref_var, mask)
            row["regions"][region] = {"estimated": estimated, "actual": actual,
                                      "ratio": estimated / actual if actual > 0 else float("nan")}
        inside = blocks(regions.get("all", lit).astype(np.float64), BLOCK) == 1
        actual_blocks = np.sqrt(np.maximum(blocks((value - ref) ** 2 - ref_var, BLOCK), 0))
        estimated_blocks = np.sqrt(blocks(variance, BLOCK) + np.maximum(blocks(bias_excess, BLOCK), 0))
        row["spearman_blocks"] = spearman(estimated_blocks[inside], actual_blocks[inside])
        row["blocks"] = int(inside.sum())
        rows.append(row)
        ratios = ", ".join(f"{r} {v['ratio']:.2f}" for r, v in row["regions"].items())
        print(f"{name} {n} passes ({row['seconds']:.1f} s): relative error estimated {row['relative_estimated']:.4f}"
              f" actual {row['relative_actual']:.4f}; estimated/actual RMSE {ratios}; Spearman over "
              f"{row['blocks']} blocks {row['spearman_blocks']:.3f} (load {load_average()})", flush=True)
    return rows, lit


def exported_renderer(name, size, native_overrides=None, **overrides):
    """A native Renderer of the add-on's export of `name`, with the add-on's settings (and overrides of
    them, then of the native Settings), and the scene's region masks (None for the default scene)."""
    from adaptive_ppm_addon import engine, render_settings
    from adaptive_ppm_addon.export import export_scene
    from adaptive_ppm_addon.native_module import import_native
    native = import_native()
    scene, region_masks = build(name, size)
    scene.render.engine = engine.ENGINE_ID
    for setting, value in overrides.items():
        setattr(scene.adaptive_ppm, setting, value)
    bpy.context.window.scene = scene
    exported = export_scene(bpy.context.evaluated_depsgraph_get(), native)
    # (The error estimate is what this study reads: kept, as the add-on keeps it for Noise Threshold.)
    settings = render_settings.native_settings(native, scene.adaptive_ppm, False, error_estimate=True)
    for setting, value in (native_overrides or {}).items():
        setattr(settings, setting, value)
    renderer = native.Renderer(native.Scene(**exported.scene_arrays), native.Camera(**exported.camera_arrays), settings)
    return renderer, region_masks


BLOCK_SIZES = (1, 4, 16)


def seed_spread(name, size, passes, seeds):
    """Estimated against independent seeds' standard deviation, per region (see the module doc, part 3)."""
    finals, engine_variances, block_variances = [], [], {b: [] for b in BLOCK_SIZES}
    region_masks = None
    for seed in range(seeds):
        renderer, region_masks = exported_renderer(name, size, seed=seed)
        image, variance = np.empty((size, size, 4), np.float32), np.empty((size, size), np.float32)
        previous, contributions = np.zeros((size, size)), []
        for n in range(1, passes + 1):
            renderer.run_pass()
            renderer.image(image)
            value = luminance(image)
            contributions.append(value * n - previous * (n - 1))  # the pass's own estimate (equal photons a pass)
            previous = value
        renderer.error_variance(variance)
        finals.append(previous)
        engine_variances.append(variance.astype(np.float64))
        contributions = np.array(contributions)
        for b in BLOCK_SIZES:
            k = passes // b
            means = contributions[: k * b].reshape(k, b, size, size).mean(1)
            block_variances[b].append(means.var(0, ddof=1) / k)
    empirical = np.array(finals).var(0, ddof=1)
    regions = {"all": np.array(finals).mean(0) > 0}
    if region_masks is not None:
        regions = {r: region_masks.region(r) for r in REGIONS if region_masks.region(r).any()}
    row = {"scene": name, "size": size, "passes": passes, "seeds": seeds, "regions": {}}
    for region, mask in regions.items():
        truth = math.sqrt(float(empirical[mask].mean()))
        cell = {"seeds_sd": truth,
                "engine": math.sqrt(float(np.mean(engine_variances, 0)[mask].mean())) / truth}
        for b in BLOCK_SIZES:
            cell[f"blocks_{b}"] = math.sqrt(float(np.mean(block_variances[b], 0)[mask].mean())) / truth
        row["regions"][region] = cell
    said = "; ".join(f"{r} " + ", ".join(f"{k} {v:.2f}" for k, v in c.items() if k != "seeds_sd")
                     for r, c in row["regions"].items())
    print(f"{name} {size}x{size}, {passes} passes, {seeds} seeds: estimated / seeds' standard deviation: {said} "
          f"(load {load_average()})", flush=True)
    return row


def tile_stop_trade(name, size, threshold, cap, ref, ref_var):
    """Stopping finished tiles against every pixel rendering every pass, at equal actual error (part 4)."""
    def actual(renderer, lit):
        value = read_estimate(renderer, size)[0]
        return actual_rmse(value, ref, ref_var, lit) / float(np.mean(ref[lit]))

    tiled, _ = exported_renderer(name, size, native_overrides={"tile_stop_threshold": threshold})
    seconds, estimate = 0.0, {}
    while seconds < cap:
        tiled.run_pass()
        seconds = tiled.stats()["seconds"]["total"]
        estimate, done = tiled.error_estimate(), tiled.stats()
        if estimate["estimated"] and estimate["relative"] <= threshold:
            break
        if done["tiles_stopped"] == done["tiles"]:
            break  # every tile has stopped: passes would change nothing
    stats = tiled.stats()
    lit = read_estimate(tiled, size)[1]
    target = actual(tiled, lit)
    row = {"scene": name, "threshold": threshold,
           "tiles": {"seconds": seconds, "passes": stats["passes"], "actual": target,
                     "reached": bool(estimate.get("estimated") and estimate["relative"] <= threshold),
                     "tiles_stopped": stats["tiles_stopped"], "tiles_total": stats["tiles"]}}
    uniform, _ = exported_renderer(name, size)
    previous, uniform_stop, equal = (0.0, math.inf), None, None
    while equal is None and previous[0] < 2 * cap:
        uniform.run_pass()
        now = (uniform.stats()["seconds"]["total"], actual(uniform, lit))
        estimate = uniform.error_estimate()
        if uniform_stop is None and estimate["estimated"] and estimate["relative"] <= threshold:
            uniform_stop = {"seconds": now[0], "passes": uniform.stats()["passes"], "actual": now[1]}
        if now[1] <= target:  # interpolated in time between the passes around it
            if math.isfinite(previous[1]) and previous[1] > now[1]:
                equal = previous[0] + (now[0] - previous[0]) * (previous[1] - target) / (previous[1] - now[1])
            else:
                equal = now[0]
        previous = now
    spent = uniform.stats()["seconds"]
    row["uniform"] = {"seconds_to_equal_error": equal, "passes": uniform.stats()["passes"],
                      "own_stop": uniform_stop,
                      "photon_share": (spent["photons"] + spent["grid"]) / spent["total"]}
    row["ratio"] = seconds / equal if equal else None
    said = f"{row['ratio']:.2f}x its time" if equal else f"not reached by the uniform render in {2 * cap:g} s"
    t = row["tiles"]
    print(f"{name} threshold {threshold:g}: tiles stopping {seconds:.1f} s, {t['passes']} passes, "
          f"{t['tiles_stopped']}/{t['tiles_total']} tiles stopped{'' if t['reached'] else ' (cap)'}, actual "
          f"{target:.4f}; every pixel to that error: {said}; its own stop "
          + (f"{uniform_stop['seconds']:.1f} s, actual {uniform_stop['actual']:.4f}" if uniform_stop else "not reached")
          + f"; photons and their grid {row['uniform']['photon_share']:.0%} of its time (load {load_average()})",
          flush=True)
    return row


def stop_ours(name, size, threshold, cap, out):
    from adaptive_ppm_addon import engine
    scene, _ = build(name, size)
    scene.render.engine = engine.ENGINE_ID
    s = scene.adaptive_ppm
    s.noise_threshold, s.passes, s.time_limit = threshold, 0, cap
    path = out / f"{name}_threshold_{threshold:g}_ours.exr"
    user_scenes.set_output(scene, size, size, path)
    image, wall = user_scenes.render(scene, path)
    stats = engine.last_render_stats
    return image, {"seconds": stats["render_seconds"], "wall": wall, "passes": stats["passes"],
                   "stop_reason": stats["stop_reason"],
                   "estimated": stats["error_history"][-1][2] if stats["error_history"] else None}


def stop_cycles(name, size, threshold, cap, out):
    scene, _ = build(name, size)
    configure_reference_cycles(scene, 1 << 20, 7, 64)
    c = scene.cycles
    c.use_adaptive_sampling, c.adaptive_threshold, c.adaptive_min_samples = True, threshold, 0
    c.time_limit = cap
    for obj in scene.objects:  # as our engine: lights are not seen by camera rays
        if obj.type == "LIGHT":
            obj.visible_camera = False
    path = out / f"{name}_threshold_{threshold:g}_cycles.exr"
    user_scenes.set_output(scene, size, size, path)
    image, wall = user_scenes.render(scene, path)
    return image, {"seconds": wall, "capped": wall >= cap}


def table(calibration, stops, spreads=()) -> str:
    lines = ["| scene | passes | relative error est. / actual | " + " | ".join(REGIONS[1:]) +
             " | Spearman 8x8 |", "|---|---|---|" + "---|" * (len(REGIONS) - 1) + "---|"]
    for row in calibration:
        cells = [f"{row['regions'][r]['ratio']:.2f}" if r in row["regions"] else "-" for r in REGIONS[1:]]
        lines.append(f"| {row['scene']} | {row['passes']} | {row['relative_estimated']:.4f} / "
                     f"{row['relative_actual']:.4f} | " + " | ".join(cells) + f" | {row['spearman_blocks']:.2f} |")
    lines += ["", "| scene | threshold | ours: seconds (passes, stop) | ours: actual / threshold | "
                  "Cycles: seconds | Cycles: actual / threshold |", "|---|---|---|---|---|---|"]
    for row in stops:
        o, c = row["ours"], row["cycles"]
        lines.append(f"| {row['scene']} | {row['threshold']:g} | {o['seconds']:.1f} ({o['passes']}, "
                     f"{o['stop_reason']}) | {o['actual'] / row['threshold']:.2f} | "
                     f"{c['seconds']:.1f}{' (cap)' if c['capped'] else ''} | {c['actual'] / row['threshold']:.2f} |")
    if spreads:
        lines += ["", "| scene, region | seeds' standard deviation | engine (blocks) | single passes | "
                      "blocks of 4 | blocks of 16 |", "|---|---|---|---|---|---|"]
        for row in spreads:
            for region, c in row["regions"].items():
                lines.append(f"| {row['scene']}, {region} | {c['seeds_sd']:.5f} | {c['engine']:.2f} | "
                             f"{c['blocks_1']:.2f} | {c['blocks_4']:.2f} | {c['blocks_16']:.2f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", nargs="+", choices=catalog.NAMES + user_scenes.SCENES, default=list(SCENES))
    p.add_argument("--passes", nargs="+", type=int, default=[30, 100, 300])
    p.add_argument("--thresholds", nargs="*", type=float, default=[0.05, 0.02, 0.01])
    p.add_argument("--cap-seconds", type=float, default=120.0)
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--reference-samples", type=int, default=2048)
    p.add_argument("--reference-dir", type=Path, default=None,
                   help="the catalog scenes' references (default measure/references/<size>)")
    p.add_argument("--out", type=Path, default=Path("out/error_estimate"))
    p.add_argument("--seeds", type=int, default=0, help="part 3: independent seeds per scene (0: skip it)")
    p.add_argument("--seed-size", type=int, default=128)
    p.add_argument("--seed-passes", type=int, default=64)
    p.add_argument("--only-seeds", action="store_true", help="part 3 alone")
    p.add_argument("--tile-stop", action="store_true", help="part 4 alone (see the module doc)")
    a = p.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    print(f"load average before: {load_average()} ({os.cpu_count()} cores)", flush=True)
    calibration, stops, spreads, trades = [], [], [], []
    if a.tile_stop:
        for name in a.scenes:
            ref, ref_var = luminance_reference(name, a.size, a.reference_samples, a.out, a.reference_dir)
            trades += [tile_stop_trade(name, a.size, t, a.cap_seconds, ref, ref_var) for t in a.thresholds]
        (a.out / "tile_stop.json").write_text(json.dumps(trades, indent=1))
        print(f"load average after: {load_average()}")
        return
    for name in a.scenes if a.seeds else ():
        spreads.append(seed_spread(name, a.seed_size, a.seed_passes, a.seeds))
    for name in a.scenes if not a.only_seeds else ():
        ref, ref_var = luminance_reference(name, a.size, a.reference_samples, a.out, a.reference_dir)
        rows, lit = calibrate(name, a.size, set(a.passes), ref, ref_var, a.out)
        calibration += rows
        mean_ref = float(np.mean(ref[lit]))
        for threshold in a.thresholds:
            row = {"scene": name, "threshold": threshold, "load_average": load_average()}
            image, row["ours"] = stop_ours(name, a.size, threshold, a.cap_seconds, a.out)
            row["ours"]["actual"] = actual_rmse(luminance(image), ref, ref_var, lit) / mean_ref
            image, row["cycles"] = stop_cycles(name, a.size, threshold, a.cap_seconds, a.out)
            row["cycles"]["actual"] = actual_rmse(luminance(image), ref, ref_var, lit) / mean_ref
            stops.append(row)
            o, c = row["ours"], row["cycles"]
            print(f"{name} threshold {threshold:g}: ours {o['seconds']:.1f} s, {o['passes']} passes, stopped by "
                  f"{o['stop_reason']}, estimated {o['estimated']}, actual {o['actual']:.4f}; Cycles "
                  f"{c['seconds']:.1f} s{' (capped)' if c['capped'] else ''}, actual {c['actual']:.4f} "
                  f"(load {load_average()})", flush=True)
    print(f"load average after: {load_average()}")
    (a.out / "summary.json").write_text(json.dumps({"calibration": calibration, "stops": stops,
                                                    "seed_spread": spreads}, indent=1))
    (a.out / "table.md").write_text(table(calibration, stops, spreads))
    print(table(calibration, stops, spreads))


if __name__ == "__main__":
    main()
