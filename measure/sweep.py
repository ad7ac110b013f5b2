"""The sweep of issue 4: every configuration x seed, error per region at pass
counts and at equal wall time, written as CSV rows.

Configurations: fixed alpha in {0.5, 2/3, 0.9} (standard PPM) and adaptive
beta in {0, 0.35, 0.7, 1.4, 2.8} with gradient_scale PAPER and DIMENSIONLESS
(beta 0 is the same rule in both scales, so it is run once). Each run takes
snapshots at PASSES and at the wall times that the fixed alpha 2/3 run of the
same seed needed for those pass counts (equal-time budget "P" = the baseline's
time for P passes, seed by seed). Runs use one
thread each; `jobs` runs go in parallel processes.
"""
from __future__ import annotations

import csv
import hashlib
import math
import os
import pickle
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import catalog, engine, masks as masks_mod, metrics

PASSES = (10, 30, 100, 300)
FIXED_ALPHAS = (0.5, 2.0 / 3.0, 0.9)
BETAS = (0.0, 0.35, 0.7, 1.4, 2.8)
SCALES = ("PAPER", "DIMENSIONLESS")
BASELINE = "fixed a=0.667"


SCALE_TAGS = {"PAPER": "paper", "DIMENSIONLESS": "dimless", "RELATIVE": "rel"}


def configurations(betas=BETAS, alphas=FIXED_ALPHAS, scales=SCALES, direct_light="SAMPLED",
                   alpha_mins=(None,), gradient_sigmas=(None,)) -> list[engine.Config]:
    """Labels: 'fixed a=0.667', 'adaptive b=0' (beta 0 ignores s: one run covers every scale),
    'adaptive b=0.7 paper' / 'dimless' / 'rel' (gradient_scale PAPER, DIMENSIONLESS, RELATIVE), with
    ' min0.7' when the lower clamp is not the engine's default and ' sig2' when gradient_sigmas is not."""
    configs = [engine.Config(f"fixed a={a:.3g}", "FIXED", alpha=a, direct_light=direct_light) for a in alphas]
    for scale in scales:
        for beta in betas:
            if beta == 0.0 and scale != scales[0]:
                continue
            for low in alpha_mins:
                for sigmas in gradient_sigmas if beta != 0.0 else (None,):
                    tag = ("" if beta == 0.0 else " " + SCALE_TAGS[scale]) + ("" if low is None else f" min{low:g}") \
                        + ("" if sigmas is None else f" sig{sigmas:g}")
                    configs.append(engine.Config(f"adaptive b={beta:g}{tag}", "ADAPTIVE", beta=beta,
                                                 gradient_scale=scale, direct_light=direct_light, alpha_min=low,
                                                 gradient_sigmas=sigmas))
    return configs


@dataclass
class Job:
    scene: str
    size: int
    photons: int
    config: engine.Config
    seed: int
    passes: tuple
    time_budgets: tuple


_PREPARED: dict = {}


def _prepared(scene: str, size: int) -> engine.Prepared:
    key = (scene, size)
    if key not in _PREPARED:
        _PREPARED[key] = engine.Prepared(catalog.scene(scene), size, size)
    return _PREPARED[key]


def _cache_path(job: Job, cache_dir: Path) -> Path:
    """One file per run, named by everything that defines it (a killed sweep resumes from these)."""
    key = repr((job.scene, job.size, job.photons, job.config, job.seed, job.passes,
                tuple((v, round(t, 6)) for v, t in job.time_budgets), engine.MAX_BOUNCES, engine.CLOCK,
                engine.build_id()))
    digest = hashlib.sha1(key.encode()).hexdigest()[:16]
    return cache_dir / f"{job.scene}-{job.config.label.replace(' ', '_')}-seed{job.seed}-{digest}.pkl"


def _run_job(args: tuple) -> engine.RunResult:
    job, cache_dir = args
    path = _cache_path(job, cache_dir) if cache_dir is not None else None
    if path is not None and path.exists():
        with open(path, "rb") as f:
            return pickle.load(f)
    result = engine.run(_prepared(job.scene, job.size), job.config, job.seed, job.photons,
                        pass_checkpoints=job.passes, time_budgets=job.time_budgets, threads=1)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        with open(tmp, "wb") as f:
            pickle.dump(result, f)
        os.replace(tmp, path)
    return result


def row(scene: str, result: engine.RunResult, snap: engine.Snapshot, ref, region_masks, ref_var=None) -> dict:
    """One CSV row: the run's identity, budget, sanity figures and error per region (rmse_*: against
    the reference with its own noise variance removed, metrics.rmse_net)."""
    c = result.config
    diffuse = region_masks.all
    alpha = snap.alpha[diffuse & (snap.alpha > 0)]  # alpha 0: no photon yet (SAMPLED: lit only directly)
    alpha_min, alpha_max = engine.clamp_defaults()
    out = {
        "scene": scene, "config": c.label, "engine_build": engine.build_id(),
        "alpha_min": alpha_min, "alpha_max": alpha_max, "alpha_mode": c.alpha_mode, "beta": c.beta,
        "alpha": c.alpha if c.alpha_mode == "FIXED" else "", "gradient_scale": c.gradient_scale if c.alpha_mode == "ADAPTIVE" else "",
        "direct_light": c.direct_light,
        "gradient_sigmas": (c.gradient_sigmas if c.gradient_sigmas is not None else engine.default_gradient_sigmas())
        if c.alpha_mode == "ADAPTIVE" else "",
        "seed": result.seed, "budget": snap.budget, "budget_value": snap.budget_value, "passes": snap.passes,
        "photons_emitted": snap.photons_emitted, "seconds": snap.seconds, "wall_seconds": snap.wall_seconds,
        "mean_alpha": float(alpha.mean()) if alpha.size else math.nan,
        "min_alpha": float(alpha.min()) if alpha.size else math.nan,
        "max_alpha": float(alpha.max()) if alpha.size else math.nan,
        "min_radius": float(snap.radius[diffuse].min()) if diffuse.any() else math.nan,
        "nonfinite_pixels": int((~np.isfinite(snap.image)).any(axis=-1).sum()),
        "negative_pixels": int((snap.image < 0).any(axis=-1).sum()),
    }
    for r in masks_mod.REGIONS:
        m = region_masks.region(r)
        out[f"rmse_{r}"] = metrics.rmse_net(snap.image, ref, ref_var, m) if m.any() else math.nan
        out[f"relmse_{r}"] = metrics.rel_mse(snap.image, ref, m) if m.any() else math.nan
    return out


def run_scene(scene: str, size: int, photons: int, seeds, configs, ref_dir, passes=PASSES, jobs: int = 1,
              keep_images=lambda result, snap: True, progress=print, cache_dir=None):
    """Runs every configuration and seed on one scene. Returns (rows, results) where results are the
    RunResults whose snapshot images keep_images(result, snap) asked to keep (others dropped).
    With cache_dir, finished runs are stored there and reused (a rerun after a kill resumes; a cached
    run keeps the times it was measured with)."""
    from . import reference

    ref, ref_var, _ = reference.best(scene, ref_dir)
    if ref.shape[:2] != (size, size):
        raise ValueError(f"reference of {scene} is {ref.shape[1]}x{ref.shape[0]}, the sweep renders {size}x{size}")
    region_masks = masks_mod.compute(catalog.scene(scene), size, size)
    baseline = next(c for c in configs if c.label == BASELINE)
    others = [c for c in configs if c is not baseline]
    rows, kept = [], []

    def collect(result: engine.RunResult) -> None:
        for snap in result.snapshots:
            rows.append(row(scene, result, snap, ref, region_masks, ref_var))
        result.snapshots = [s for s in result.snapshots if keep_images(result, s)]
        if result.snapshots:
            kept.append(result)
        last = rows[-1]
        progress(f"  {scene} {result.config.label:26s} seed {result.seed}: {last['passes']} passes "
                 f"{last['seconds']:.2f} s rmse_all {last['rmse_all']:.4g}")

    pool = ProcessPoolExecutor(max_workers=jobs) if jobs > 1 else None
    try:
        mapper = pool.map if pool else map
        base_jobs = [Job(scene, size, photons, baseline, s, tuple(passes), ()) for s in seeds]
        base_results = list(mapper(_run_job, [(j, cache_dir) for j in base_jobs]))
        budgets = {}
        for result in base_results:
            # Time budget "P": the seconds the baseline of this seed needed for P passes.
            budgets[result.seed] = tuple((s.budget_value, s.seconds) for s in result.snapshots)
            for s in list(result.snapshots):  # the baseline's equal-time snapshots are its pass snapshots
                result.snapshots.append(engine.Snapshot(s.passes, s.seconds, s.wall_seconds, s.photons_emitted,
                                                        s.image, s.alpha, s.radius, "time", s.budget_value))
            collect(result)
        other_jobs = [Job(scene, size, photons, c, s, tuple(passes), budgets[s]) for c in others for s in seeds]
        for result in mapper(_run_job, [(j, cache_dir) for j in other_jobs]):
            collect(result)
    finally:
        if pool:
            pool.shutdown()
    return rows, kept, region_masks, (ref, ref_var)


def aggregate(rows: list[dict], refs_and_masks: dict, kept_images: dict) -> list[dict]:
    """Per scene, configuration and budget: mean over seeds of time and RMSE per region, and bias and
    noise per region from the seeds' images (kept_images[(scene, label, budget, value)] = list of images)."""
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["scene"], r["config"], r["budget"], r["budget_value"]), []).append(r)
    out = []
    for key, members in groups.items():
        scene, label, budget, value = key
        agg = {"scene": scene, "config": label, "budget": budget, "budget_value": value, "seeds": len(members),
               "passes": float(np.mean([m["passes"] for m in members])),
               "photons_emitted": float(np.mean([m["photons_emitted"] for m in members])),
               "seconds": float(np.mean([m["seconds"] for m in members])),
               "wall_seconds": float(np.mean([m["wall_seconds"] for m in members])),
               "mean_alpha": float(np.mean([m["mean_alpha"] for m in members]))}
        ref, ref_var, region_masks = refs_and_masks[scene]
        images = kept_images.get(key, [])
        for region in masks_mod.REGIONS:
            agg[f"rmse_{region}"] = float(np.mean([m[f"rmse_{region}"] for m in members]))
            agg[f"relmse_{region}"] = float(np.mean([m[f"relmse_{region}"] for m in members]))
            mask = region_masks.region(region)
            if len(images) >= 2 and mask.any():
                bias, noise = metrics.bias_noise(images, ref, mask, ref_var)
            else:
                bias, noise = math.nan, math.nan
            agg[f"bias_{region}"], agg[f"noise_{region}"] = bias, noise
        out.append(agg)
    return out


def write_csv(path: Path, rows: list[dict]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fields = list(rows[0].keys()) if rows else []
    for r in rows:
        fields += [k for k in r if k not in fields]
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)


def default_jobs() -> int:
    return max(1, min(2, os.cpu_count() or 1))
