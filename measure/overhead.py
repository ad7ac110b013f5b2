"""Time overhead of adaptive against fixed alpha at equal photons, in one run.

Two renderers on the same scene, camera, photon count and seed, one with the
fixed alpha and one adaptive, run their passes alternately (A B A B ...) so
that both see the same machine load; each run_pass() is timed (process CPU
time, as the sweep's budgets; wall time beside it). Overhead =
sum(t_adaptive) / sum(t_fixed); its uncertainty is the standard error of the
mean log ratio of paired passes (exp(mean +- 2 se)). Stage times come from
the engines' own stats.
"""
from __future__ import annotations

import math
import time

import numpy as np

import adaptive_ppm_native as native

from . import engine


def interleaved(prepared: engine.Prepared, fixed: engine.Config, adaptive: engine.Config, photons: int,
                passes: int, seed: int = 7, threads: int = 1) -> dict:
    renderers = [native.Renderer(prepared.scene, prepared.camera, c.settings(photons, seed, threads))
                 for c in (fixed, adaptive)]
    times = np.zeros((passes, 2))
    wall = np.zeros((passes, 2))
    for i in range(passes):
        order = (0, 1) if i % 2 == 0 else (1, 0)  # alternate who goes first
        for k in order:
            start, start_wall = time.process_time(), time.perf_counter()
            renderers[k].run_pass()
            times[i, k] = time.process_time() - start
            wall[i, k] = time.perf_counter() - start_wall
    log_ratio = np.log(times[:, 1] / times[:, 0])
    se = float(log_ratio.std(ddof=1) / math.sqrt(passes)) if passes > 1 else math.nan
    stats = [r.stats() for r in renderers]
    return {
        "fixed": fixed.label, "adaptive": adaptive.label, "photons_per_pass": photons, "passes": passes,
        "threads": threads, "width": prepared.width, "height": prepared.height,
        "fixed_seconds": float(times[:, 0].sum()), "adaptive_seconds": float(times[:, 1].sum()),
        "overhead": float(times[:, 1].sum() / times[:, 0].sum()),
        "overhead_wall": float(wall[:, 1].sum() / wall[:, 0].sum()),
        "paired_ratio_low": float(math.exp(log_ratio.mean() - 2 * se)),
        "paired_ratio_high": float(math.exp(log_ratio.mean() + 2 * se)),
        "fixed_stages": stats[0]["seconds"], "adaptive_stages": stats[1]["seconds"],
        "fixed_mean_alpha": stats[0]["mean_alpha"], "adaptive_mean_alpha": stats[1]["mean_alpha"],
    }
