"""A still split over K machines (`farm --still-split K`) against one machine rendering K times
as long: `python -m measure.still_split [--quick]`.

For each K: the split is K independent renders of N passes (seeds apart), merged as the farm
merges them (adaptive_ppm_addon.cli.still_merge.merge: the photon-weighted mean); the long run
is one render of K*N passes. Each is made twice with disjoint seeds, so the noise is measured
from the pair: noise variance of one estimate = mean ((a - b)^2 / 2). Where the reference
image exists (measure/references, the Cycles render of the diffuse Cornell box) the RMSE
against it (bias and noise together) is measured too.

The split's wall time is that of one part (its K parts run at once on K machines); the long
run's is K times longer. So at equal wall time the split of K is to be compared with the long
run of K = 1, and at equal machine time (the same photons) with the long run of the same K.
Writes --out (default out/still_split)/still_split.json and prints the table.
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from . import catalog, engine, reference

SCENE = "cornell_box_diffuse"  # no glass: no single-pixel outliers seen through the sphere
CONFIG = engine.Config("adaptive b=0.7", "ADAPTIVE", beta=0.7)


def _render(prepared, seed, passes, photons):
    """RGB image, photons emitted and process CPU seconds of one render (one thread)."""
    result = engine.run(prepared, CONFIG, seed, photons, pass_checkpoints=(passes,), threads=1)
    snapshot = result.snapshots[-1]
    return snapshot.image.astype(np.float64), snapshot.photons_emitted, snapshot.seconds


def _split(prepared, first_seed, k, passes, photons):
    from adaptive_ppm_addon.cli.still_merge import merge  # the farm's own merge
    parts = [_render(prepared, first_seed + i, passes, photons) for i in range(k)]
    merged = merge([image for image, _, _ in parts], [emitted for _, emitted, _ in parts], [passes] * k)
    return merged.astype(np.float64), max(seconds for _, _, seconds in parts), sum(s for _, _, s in parts)


def _noise(a, b):
    """RMS noise of one estimate, from two independent ones."""
    return float(np.sqrt(np.mean((a - b) ** 2 / 2.0)))


def _rmse(images, ref):
    if ref is None:
        return None
    return float(np.sqrt(np.mean([np.mean((image - ref) ** 2) for image in images])))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="32x32, fewer photons: a smoke run")
    parser.add_argument("--ks", type=int, nargs="*", default=[1, 2, 4, 8])
    parser.add_argument("--passes", type=int, default=16, help="passes of one part")
    parser.add_argument("--photons", type=int, default=20000, help="photons per pass")
    parser.add_argument("--out", type=Path, default=Path("out/still_split"))
    args = parser.parse_args(argv)
    size = 32 if args.quick else reference.SIZE
    if args.quick:
        args.passes, args.photons = 4, 4000
    prepared = engine.Prepared(catalog.scene(SCENE), size, size)
    ref = None
    if not args.quick and reference.paths(SCENE, "cycles")[0].exists():
        ref = reference.load(SCENE, "cycles")[0].astype(np.float64)
        if ref.shape[:2] != (size, size):
            ref = None
    rows = []
    for k in args.ks:
        seeds = (1000 * k, 1000 * k + 500)  # two disjoint seed blocks per K (K < 500)
        splits = [_split(prepared, seed, k, args.passes, args.photons) for seed in seeds]
        longs = [_render(prepared, seed + 250, k * args.passes, args.photons) for seed in seeds]
        rows.append({
            "K": k, "passes_per_part": args.passes, "photons_per_pass": args.photons,
            "split_noise": _noise(splits[0][0], splits[1][0]), "long_noise": _noise(longs[0][0], longs[1][0]),
            "split_rmse": _rmse([s[0] for s in splits], ref), "long_rmse": _rmse([l[0] for l in longs], ref),
            "split_wall_seconds_on_K_machines": float(np.mean([s[1] for s in splits])),
            "split_cpu_seconds": float(np.mean([s[2] for s in splits])),
            "long_seconds": float(np.mean([l[2] for l in longs])),
        })
        print(f"K={k}: done", flush=True)
    one_long = rows[0]["long_noise"] if rows[0]["K"] == 1 else None
    args.out.mkdir(parents=True, exist_ok=True)
    info = {"scene": SCENE, "size": size, "config": CONFIG.label, "rows": rows, "reference": ref is not None,
            "load_average": os.getloadavg(), "date": time.strftime("%Y-%m-%d %H:%M:%S")}
    (args.out / "still_split.json").write_text(json.dumps(info, indent=1))
    print(f"{SCENE} {size}x{size}, {CONFIG.label}, {args.passes} passes x {args.photons} photons per part; "
          f"load average {os.getloadavg()[0]:.1f}")
    print("  K | split noise | long noise | split/long | split RMSE | long RMSE | noise K=1 / split (equal wall)")
    for row in rows:
        rmse = (f"{row['split_rmse']:.4f} | {row['long_rmse']:.4f}" if row["split_rmse"] is not None
                else "     - |     -")
        gain = f"{one_long / row['split_noise']:.2f}x" if one_long else "-"
        print(f" {row['K']:2d} | {row['split_noise']:.4f}      | {row['long_noise']:.4f}     | "
              f"{row['split_noise'] / row['long_noise']:.2f}       | {rmse} | {gain} "
              f"(sqrt K = {np.sqrt(row['K']):.2f})")


if __name__ == "__main__":
    main()
