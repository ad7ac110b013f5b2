"""Our engine in both direct-light modes against Cycles at equal time, in one run:
`python -m measure.versus_cycles`.

Per scene (default: the Cornell box with glass, the diffuse Cornell box, the
occluded plane; 256x256):
1. Our engine at its default settings, direct_light 'SAMPLED', `seeds` runs of
   one thread, snapshots at the pass checkpoints (time = process CPU time of
   run_pass, as measure.engine).
2. The same with 'PHOTONS', snapshots at the CPU time the SAMPLED run of the
   same seed needed for each checkpoint (equal time).
3. Cycles' time per sample measured in this run: two calibration renders
   (CALIBRATION spp) fit CPU time = setup + per_sample x spp. For each
   checkpoint Cycles renders round(T / per_sample) spp, T = the mean SAMPLED
   time, so its sampling time equals ours; setup (scene sync, BVH) is
   excluded on both sides (our scene conversion is not timed either). One
   render thread, CPU time of the Cycles process, `seeds` seeds; the CPU
   seconds it actually took are recorded beside.
Errors: RMSE per region against the reference of measure.reference with the
reference's own noise variance removed (metrics.rmse_net), mean over seeds.
Writes --out (default out/versus_cycles): rows.csv, summary.csv, headline.md
(the README table), error_vs_time_<scene>.png.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from . import catalog, cycles, engine, masks as masks_mod, metrics, reference, sweep
from .machine_load import load_average

SCENES = ("cornell_box", "cornell_box_diffuse", "occluded_plane")
CALIBRATION = (4, 16)  # spp of the two renders that measure Cycles' time per sample
REGIONS = ("all", "flat", "edges", "caustic", "indirect")
MODES = ("SAMPLED", "PHOTONS")


def _errors(image, ref, ref_var, region_masks) -> dict:
    return {f"rmse_{r}": (metrics.rmse_net(image, ref, ref_var, region_masks.region(r))
                          if region_masks.region(r).any() else math.nan) for r in REGIONS}


def _engine_rows(scene, prepared, seeds, photons, passes, ref, ref_var, region_masks, log) -> list[dict]:
    rows, budgets = [], {}
    for mode in MODES:
        config = engine.Config(f"ours {mode}", "ADAPTIVE", beta=engine.default_beta(),
                               gradient_scale=engine.default_gradient_scale(), direct_light=mode)
        for seed in seeds:
            if mode == "SAMPLED":
                result = engine.run(prepared, config, seed, photons, pass_checkpoints=passes, threads=1)
                budgets[seed] = [(s.budget_value, s.seconds) for s in result.snapshots]
            else:
                result = engine.run(prepared, config, seed, photons, time_budgets=budgets[seed], threads=1)
            for snap in result.snapshots:
                row = {"scene": scene, "method": config.label, "seed": seed, "budget_passes": snap.budget_value,
                       "passes": snap.passes, "samples_per_pixel": "", "cpu_seconds": snap.seconds,
                       "wall_seconds": snap.wall_seconds, "load_average": load_average(),
                       "mean_alpha": float(snap.alpha[region_masks.all].mean())}
                row.update(_errors(snap.image, ref, ref_var, region_masks))
                rows.append(row)
            log(f"  {scene} {config.label} seed {seed}: {rows[-1]['passes']} passes {rows[-1]['cpu_seconds']:.1f} "
                f"CPU s, rmse_all {rows[-1]['rmse_all']:.4g} (load {load_average()})")
    return rows


def cycles_time_per_sample(scene, size, work: Path) -> tuple[float, float, list]:
    """(setup seconds, CPU seconds per sample per pixel, the calibration renders) measured now."""
    points = []
    for spp in CALIBRATION:
        _, cpu = cycles.render(scene, size, size, spp, 1, work / f"{scene}.calibration.{spp}.exr", threads=1,
                               cpu=True)
        points.append((spp, cpu))
    (s0, t0), (s1, t1) = points
    per_sample = (t1 - t0) / (s1 - s0)
    return t0 - per_sample * s0, per_sample, points


def _cycles_rows(scene, size, seeds, sampled_rows, ref, ref_var, region_masks, work, log) -> list[dict]:
    setup, per_sample, calibration = cycles_time_per_sample(scene, size, work)
    log(f"  {scene} Cycles: {per_sample:.3f} CPU s per sample, setup {setup:.2f} s "
        f"(calibration {calibration}, load {load_average()})")
    rows = []
    for budget in sorted({r["budget_passes"] for r in sampled_rows}):
        target = float(np.mean([r["cpu_seconds"] for r in sampled_rows if r["budget_passes"] == budget]))
        spp = max(1, round(target / per_sample))
        for seed in seeds:
            image, cpu = cycles.render(scene, size, size, spp, 1000 + seed, work / f"{scene}.{spp}spp.{seed}.exr",
                                       threads=1, cpu=True)
            row = {"scene": scene, "method": "Cycles", "seed": seed, "budget_passes": budget, "passes": "",
                   "samples_per_pixel": spp, "cpu_seconds": cpu, "wall_seconds": "", "load_average": load_average(),
                   "mean_alpha": "", "target_cpu_seconds": target, "cycles_setup_seconds": setup,
                   "cycles_seconds_per_sample": per_sample}
            row.update(_errors(image[..., :3], ref, ref_var, region_masks))
            rows.append(row)
            log(f"  {scene} Cycles {spp} spp seed {seed}: {cpu:.1f} CPU s (target {target:.1f} + setup), "
                f"rmse_all {row['rmse_all']:.4g}")
    return rows


def summarize(rows: list[dict]) -> list[dict]:
    groups: dict = {}
    for r in rows:
        groups.setdefault((r["scene"], r["method"], r["budget_passes"]), []).append(r)
    out = []
    for (scene, method, budget), members in groups.items():
        agg = {"scene": scene, "method": method, "budget_passes": budget, "seeds": len(members),
               "cpu_seconds": float(np.mean([m["cpu_seconds"] for m in members])),
               "samples_per_pixel": members[0]["samples_per_pixel"],
               "passes": float(np.mean([m["passes"] for m in members])) if members[0]["passes"] != "" else ""}
        for r in REGIONS:
            agg[f"rmse_{r}"] = float(np.mean([m[f"rmse_{r}"] for m in members]))
        out.append(agg)
    return out


def _fmt(x, digits=3) -> str:
    return "-" if not (isinstance(x, (int, float)) and math.isfinite(x)) else f"{x:.{digits}g}"


def headline(summary: list[dict], scene: str, budget: float) -> list[str]:
    rows = {r["method"]: r for r in summary if r["scene"] == scene and r["budget_passes"] == budget}
    regions = [g for g in REGIONS if math.isfinite(rows["Cycles"][f"rmse_{g}"])]
    head = ["method", "CPU s", "passes / spp"] + [f"RMSE {g}" for g in regions] + \
        [f"Cycles / ours, {g}" for g in regions]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for method in ("ours SAMPLED", "ours PHOTONS", "Cycles"):
        r = rows[method]
        amount = f"{r['samples_per_pixel']} spp" if method == "Cycles" else f"{r['passes']:.0f} passes"
        cells = [method, _fmt(r["cpu_seconds"]), amount] + [_fmt(r[f"rmse_{g}"], 4) for g in regions]
        cells += ["" if method == "Cycles" else _fmt(rows["Cycles"][f"rmse_{g}"] / r[f"rmse_{g}"]) for g in regions]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def plot(summary: list[dict], scene: str, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mine = [r for r in summary if r["scene"] == scene]
    regions = [g for g in REGIONS if any(math.isfinite(r[f"rmse_{g}"]) for r in mine)]
    fig, axes = plt.subplots(1, len(regions), figsize=(4.2 * len(regions), 3.8), squeeze=False)
    style = {"ours SAMPLED": ("C0", "o"), "ours PHOTONS": ("C1", "s"), "Cycles": ("k", "^")}
    for ax, g in zip(axes[0], regions):
        for method, (color, marker) in style.items():
            pts = sorted((r["cpu_seconds"], r[f"rmse_{g}"]) for r in mine if r["method"] == method)
            pts = [p for p in pts if math.isfinite(p[1]) and p[1] > 0]
            if pts:
                ax.plot(*zip(*pts), color=color, marker=marker, label=method)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("CPU s (1 thread)")
        ax.set_ylabel(f"RMSE {g} (reference noise removed)")
        ax.set_title(f"{scene}: {g}", fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--photons", type=int, default=100_000, help="photons per pass")
    p.add_argument("--passes", type=int, nargs="*", default=[30, 100, 300])
    p.add_argument("--seeds", type=int, default=2)
    p.add_argument("--scenes", nargs="*", default=list(SCENES))
    p.add_argument("--ref-dir", type=Path, default=reference.REFERENCE_DIR / "256")
    p.add_argument("--out", type=Path, default=Path("out/versus_cycles"))
    a = p.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    command = " ".join([".venv/bin/python -m measure.versus_cycles"] + (argv if argv is not None else sys.argv[1:]))
    started, started_cpu = time.perf_counter(), time.process_time()
    log_lines = [f"load average at the start: {load_average()}"]

    def log(line):
        print(line, flush=True)
        log_lines.append(line)

    rows = []
    seeds = list(range(a.seeds))
    for scene in a.scenes:
        reference.check_engine_build(scene, a.ref_dir)
        ref, ref_var, info = reference.best(scene, a.ref_dir)
        if ref.shape[:2] != (a.size, a.size):
            sys.exit(f"versus_cycles: reference of {scene} is {ref.shape[1]}x{ref.shape[0]}, not {a.size}")
        region_masks = masks_mod.compute(catalog.scene(scene), a.size, a.size)
        prepared = engine.Prepared(catalog.scene(scene), a.size, a.size)
        log(f"{scene}: reference {info.get('source')} ({info.get('samples_total') or info.get('passes_per_seed')} "
            f"{'spp' if info.get('source') == 'cycles' else 'passes per seed'})")
        mine = _engine_rows(scene, prepared, seeds, a.photons, a.passes, ref, ref_var, region_masks, log)
        sampled = [r for r in mine if r["method"] == "ours SAMPLED"]
        rows += mine + _cycles_rows(scene, a.size, seeds, sampled, ref, ref_var, region_masks, a.out / "cycles", log)
        sweep.write_csv(a.out / "rows.csv", rows)
    summary = summarize(rows)
    sweep.write_csv(a.out / "summary.csv", summary)
    md = [f"Command: `{command}` ({time.perf_counter() - started:.0f} s wall; this process "
          f"{time.process_time() - started_cpu:.0f} CPU s, Cycles in subprocesses beside; engine build "
          f"{engine.build_id()}; {a.photons} photons per pass; load average {log_lines[0].split(': ')[1]} at the "
          f"start, {load_average()} at the end).", ""]
    for scene in a.scenes:
        plot(summary, scene, a.out / f"error_vs_time_{scene}.png")
        for budget in sorted({r["budget_passes"] for r in summary if r["scene"] == scene}):
            md += [f"### {scene}, {a.size}x{a.size}, equal CPU time: that of {int(budget)} SAMPLED passes", ""]
            md += headline(summary, scene, budget) + [""]
    md += ["Log:", "", "```"] + log_lines + ["```"]
    (a.out / "headline.md").write_text("\n".join(md) + "\n")
    print("\n".join(md[: -len(log_lines) - 3]))


if __name__ == "__main__":
    main()
