"""The speed/accuracy trade of issue 4, end to end: `python -m measure.trade [--quick]`.

Needs the references in measure/references (make them with
`python -m measure.reference`); --quick makes tiny ones of its own. Writes to
--out (default out/trade): runs.csv (every run and snapshot), summary.csv (per
configuration and budget: mean time, RMSE and relMSE per region, bias and
noise from the seeds), overhead.json, headline.md, cache/ (one file per finished run, reused
by a rerun with the same settings, so a killed sweep resumes) (the README table) and the
PNG figures: error_vs_time_<scene>.png, bias_vs_noise_<scene>.png,
crops_<scene>.png, alpha_<scene>.png, masks_<scene>.png.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from . import catalog, engine, overhead, plots, reference, sweep

HEADLINE_CONFIGS = ("fixed a=0.5", "fixed a=0.667", "fixed a=0.9", "adaptive b=0.7 paper", "adaptive b=0.7 dimless",
                    "adaptive b=2.8 dimless")
PAPER_PHOTONS = 100_000  # the paper's 10M photons in 100 passes
PAPER_CONFIGS = ("fixed a=0.5", "fixed a=0.667", "fixed a=0.9", "adaptive b=0.7 paper", "adaptive b=2.8 dimless")


def _args(argv):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="32x32, few photons, 2 seeds, 5 configs: a smoke run")
    p.add_argument("--size", type=int, default=reference.SIZE)
    p.add_argument("--photons", type=int, default=5000, help="photons per pass of the sweep")
    p.add_argument("--seeds", type=int, default=4)
    p.add_argument("--passes", type=int, nargs="*", default=list(sweep.PASSES))
    p.add_argument("--jobs", type=int, default=sweep.default_jobs(), help="parallel runs (1 thread each)")
    p.add_argument("--scenes", nargs="*", default=["cornell_box", "cornell_box_diffuse", "occluded_plane"])
    p.add_argument("--ref-dir", type=Path, default=reference.REFERENCE_DIR)
    p.add_argument("--out", type=Path, default=Path("out/trade"))
    p.add_argument("--overhead-passes", type=int, default=20)
    p.add_argument("--no-cache", action="store_true", help="rerun every run (default: reuse out/cache)")
    p.add_argument("--paper-budget", action="store_true",
                   help="the paper's headline budget: 100,000 photons per pass, passes 10/30/100, "
                        f"configurations {', '.join(PAPER_CONFIGS)} (default --out out/trade-paper)")
    p.add_argument("--direct-light", choices=("SAMPLED", "PHOTONS"), default="SAMPLED",
                   help="direct_light of every run (SAMPLED, the engine's default)")
    p.add_argument("--betas", type=float, nargs="*", default=list(sweep.BETAS))
    p.add_argument("--scales", nargs="*", default=list(sweep.SCALES), choices=tuple(sweep.SCALE_TAGS))
    p.add_argument("--configs", nargs="*", dest="config_labels",
                   help="keep only these labels (e.g. 'fixed a=0.9' 'adaptive b=2.8 rel'; the baseline always runs)")
    p.add_argument("--fixed-alphas", type=float, nargs="*", default=list(sweep.FIXED_ALPHAS))
    p.add_argument("--alpha-mins", type=float, nargs="*", default=[],
                   help="lower clamps to run each adaptive configuration with (besides the default)")
    p.add_argument("--gradient-sigmas", type=float, nargs="*", default=[],
                   help="gradient_sigmas to run each adaptive configuration with (besides the default)")
    a = p.parse_args(argv)
    a.configs = sweep.configurations(a.betas, a.fixed_alphas, a.scales, a.direct_light, [None] + a.alpha_mins,
                                     [None] + a.gradient_sigmas)
    if a.config_labels:
        a.configs = [c for c in a.configs if c.label in a.config_labels or c.label == sweep.BASELINE]
    if a.paper_budget:
        a.photons, a.passes = PAPER_PHOTONS, [10, 30, 100]
        a.configs = [c for c in a.configs if c.label in PAPER_CONFIGS]
        if a.out == Path("out/trade"):
            a.out = Path("out/trade-paper")
    if a.quick:
        a.size, a.photons, a.seeds, a.passes, a.overhead_passes = 32, 2000, 2, [10, 30], 4
        a.configs = [c for c in a.configs if c.label in HEADLINE_CONFIGS + ("adaptive b=0",)]
        if a.ref_dir == reference.REFERENCE_DIR:
            a.ref_dir = a.out / "quick-references"
    return a


def _check_engine_build(a) -> None:
    """The long-run references must come from the engine build being measured (or one certified equal)."""
    for scene in a.scenes:
        reference.check_engine_build(scene, a.ref_dir)


def _ensure_references(a) -> None:
    missing = [s for s in a.scenes if not reference.paths(s, "cycles" if catalog.diffuse_name(s) == s else "engine",
                                                        a.ref_dir)[0].exists()]
    if not missing:
        return
    if not a.quick:
        sys.exit(f"trade: no reference for {missing} in {a.ref_dir}; run `python -m measure.reference` first")
    reference.main(["--quick", "--dir", str(a.ref_dir), "--threads", "1", "--scenes", *missing])


def _headline_passes(passes) -> float:
    """The pass count of the tables and crops: 100 (the paper's) when swept, else the middle one."""
    return 100.0 if 100 in passes else float(sorted(passes)[len(passes) // 2])


def _fmt(x, digits=4) -> str:
    if isinstance(x, str):
        return x
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.{digits}g}"


def headline_table(summary: list[dict], scene: str, budget: str, value: float, regions) -> str:
    rows = [r for r in summary if r["scene"] == scene and r["budget"] == budget and r["budget_value"] == value]
    order = {c: i for i, c in enumerate(HEADLINE_CONFIGS)}
    rows.sort(key=lambda r: (order.get(r["config"], 99), r["config"]))
    head = ["configuration", "passes", "CPU s", "mean alpha"] + [f"RMSE {r}" for r in regions] + \
        [f"bias/noise {r}" for r in regions if r != "all"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r["config"], _fmt(r["passes"], 3), _fmt(r["seconds"], 3), _fmt(r["mean_alpha"], 3)]
        cells += [_fmt(r[f"rmse_{g}"]) for g in regions]
        cells += [f"{_fmt(r[f'bias_{g}'], 3)} / {_fmt(r[f'noise_{g}'], 3)}" for g in regions if g != "all"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> None:
    a = _args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    _ensure_references(a)
    _check_engine_build(a)
    command = " ".join([".venv/bin/python -m measure.trade"] + (argv if argv is not None else sys.argv[1:]))
    started = time.perf_counter()
    all_rows, summary, overheads, sheets = [], [], [], {}
    seeds = list(range(a.seeds))
    for scene in a.scenes:
        print(f"trade: {scene} at {a.size}x{a.size}, {a.photons} photons/pass, {len(a.configs)} configs x "
              f"{len(seeds)} seeds, passes {a.passes}", flush=True)
        rows, kept, region_masks, (ref, ref_var) = sweep.run_scene(
            scene, a.size, a.photons, seeds, a.configs, a.ref_dir, passes=a.passes, jobs=a.jobs,
            cache_dir=None if a.no_cache else a.out / "cache")
        all_rows += rows
        images = {}
        for result in kept:
            for snap in result.snapshots:
                images.setdefault((scene, result.config.label, snap.budget, snap.budget_value), []).append(snap.image)
        summary += sweep.aggregate(rows, {scene: (ref, ref_var, region_masks)}, images)
        regions = [r for r in ("all", "flat", "edges", "caustic", "indirect") if region_masks.region(r).any()]
        plots.error_vs_time(summary, scene, regions, a.out / f"error_vs_time_{scene}.png")
        plots.bias_vs_noise(summary, scene, [r for r in regions if r != "all"], a.out / f"bias_vs_noise_{scene}.png")
        # Figure-1-style crops at the middle pass budget, seed 0, standard PPM against adaptive.
        budget = _headline_passes(a.passes)
        pick = {}
        for result in kept:
            for snap in result.snapshots:
                if result.seed == 0 and snap.budget == "passes" and snap.budget_value == budget:
                    pick[result.config.label] = snap
        columns = [(f"{lbl}, {int(budget)} passes", pick[lbl].image) for lbl in
                   ("fixed a=0.667", "fixed a=0.9", "adaptive b=0.7 paper", "adaptive b=2.8 dimless") if lbl in pick]
        sheets[scene] = plots.crop_sheet(
            ref, columns, region_masks, ["flat", "edges", "caustic", "indirect"],
            f"{scene}: reference vs standard PPM vs adaptive, {a.photons} photons/pass", a.out / f"crops_{scene}.png",
            crop=max(a.size // 4, 8))
        plots.alpha_maps([(lbl, pick[lbl].alpha) for lbl in pick if lbl.startswith("adaptive")],
                         a.out / f"alpha_{scene}.png")
        plots.alpha_maps([(r, region_masks.region(r).astype(float)) for r in regions], a.out / f"masks_{scene}.png")
        # Overhead at equal photons: the sweep's setting and the paper's photons per pass.
        prepared = engine.Prepared(catalog.scene(scene), a.size, a.size)
        fixed = next(c for c in a.configs if c.label == "fixed a=0.667")
        for adaptive_label in ("adaptive b=0.7 paper", "adaptive b=0.7 dimless", "adaptive b=2.8 dimless"):
            adaptive = next((c for c in a.configs if c.label == adaptive_label), None)
            if adaptive is None:
                continue
            for photons in sorted({a.photons, PAPER_PHOTONS if not a.quick else a.photons}):  # noqa: C401
                o = overhead.interleaved(prepared, fixed, adaptive, photons, a.overhead_passes)
                o["scene"] = scene
                overheads.append(o)
                print(f"  overhead {scene} {adaptive_label} at {photons} photons/pass: {o['overhead']:.3f} "
                      f"(paired {o['paired_ratio_low']:.3f}..{o['paired_ratio_high']:.3f})", flush=True)
        sweep.write_csv(a.out / "runs.csv", all_rows)
        sweep.write_csv(a.out / "summary.csv", summary)
    (a.out / "overhead.json").write_text(json.dumps(overheads, indent=2) + "\n")
    (a.out / "crops.json").write_text(json.dumps(sheets, indent=2) + "\n")
    md = [f"Command: `{command}` ({time.perf_counter() - started:.0f} s wall, {a.jobs} jobs of 1 thread; "
          f"engine build {engine.build_id()}, adaptive clamp {engine.clamp_defaults()}, gradient_sigmas {engine.default_gradient_sigmas():g}).", ""]
    for scene in a.scenes:
        regions = [r for r in ("all", "flat", "edges", "caustic", "indirect")
                   if any(math.isfinite(r_[f"rmse_{r}"]) for r_ in summary if r_["scene"] == scene)]
        mid = _headline_passes(a.passes)
        md += [f"### {scene}: {int(mid)} passes of {a.photons} photons ({a.size}x{a.size}, {a.seeds} seeds)", "",
               headline_table(summary, scene, "passes", mid, regions), ""]
        md += [f"### {scene}: equal wall time (that of {sweep.BASELINE} at {int(mid)} passes, seed by seed)", "",
               headline_table(summary, scene, "time", mid, regions), ""]
    md += ["### Overhead of adaptive against fixed alpha 2/3 at equal photons (interleaved passes, 1 thread)", "",
           "| scene | adaptive | photons/pass | passes | fixed CPU s | adaptive CPU s | overhead | paired 95% | overhead (wall) |",
           "|---|---|---|---|---|---|---|---|---|"]
    for o in overheads:
        md.append(f"| {o['scene']} | {o['adaptive']} | {o['photons_per_pass']} | {o['passes']} | "
                  f"{o['fixed_seconds']:.2f} | {o['adaptive_seconds']:.2f} | {o['overhead']:.3f} | "
                  f"{o['paired_ratio_low']:.3f}-{o['paired_ratio_high']:.3f} | {o['overhead_wall']:.3f} |")
    (a.out / "headline.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
