"""What beta does to alpha: `python -m measure.beta_response`.

For each scene, each gradient scale and each beta of BETAS: one render at the
engine's defaults otherwise (128x128, 30 passes of 100,000 photons, the
budget of issue 9's measurement), and the alpha map of its diffuse pixels
that received photons, after the last pass. Also the same scene modelled in millimetres
(scenes.scaled by 1000, light power scaled to the same image). Writes --out
(default out/beta_response): beta_response.csv (mean alpha and quantiles per
scene, scale, unit and beta), alpha_histograms.csv, beta_response.png (mean
alpha against beta; alpha histogram against beta, one panel per scene).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import adaptive_ppm_native as native
from adaptive_ppm_native import scenes

from . import catalog, masks as masks_mod, sweep

BETAS = (0.0, 0.35, 0.7, 1.0, 1.4, 2.0, 2.8, 4.0, 5.6, 8.0)
BINS = np.linspace(0.0, 1.0, 41)
UNITS = {"m": 1.0, "mm": 1000.0}


def alpha_map(spec, size, passes, photons, seed=0, **settings) -> np.ndarray:
    renderer = native.Renderer(spec.native_scene(), spec.native_camera(size, size),
                               native.Settings(photons_per_pass=photons, seed=seed, threads=1, **settings))
    for _ in range(passes):
        renderer.run_pass()
    a = np.empty((size, size), np.float32)
    renderer.alpha(a)
    return a


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--size", type=int, default=128)
    p.add_argument("--passes", type=int, default=30)
    p.add_argument("--photons", type=int, default=100_000)
    p.add_argument("--scenes", nargs="*", default=["cornell_box", "occluded_plane"])
    p.add_argument("--scales", nargs="*", default=["RELATIVE", "PAPER", "DIMENSIONLESS"])
    p.add_argument("--out", type=Path, default=Path("out/beta_response"))
    a = p.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    rows, hist_rows, hists = [], [], {}
    for name in a.scenes:
        base = catalog.scene(name)
        diffuse = masks_mod.compute(base, a.size, a.size).all
        for scale in a.scales:
            for unit, factor in UNITS.items():
                spec = base if factor == 1.0 else scenes.scaled(base, factor)
                for beta in BETAS:
                    alpha = alpha_map(spec, a.size, a.passes, a.photons, beta=beta, gradient_scale=scale)
                    alpha = alpha[diffuse & (alpha > 0)]  # alpha 0: no photon yet (lit only directly)
                    q = np.quantile(alpha, [0.1, 0.5, 0.9])
                    rows.append({"scene": name, "gradient_scale": scale, "unit": unit, "beta": beta,
                                 "mean_alpha": float(alpha.mean()), "alpha_p10": float(q[0]),
                                 "alpha_median": float(q[1]), "alpha_p90": float(q[2]),
                                 "at_alpha_max": float(np.mean(alpha >= native.Settings().alpha_max - 1e-6)),
                                 "at_alpha_min": float(np.mean(alpha <= native.Settings().alpha_min + 1e-6))})
                    h = np.histogram(alpha, BINS)[0] / alpha.size
                    hists[(name, scale, unit, beta)] = h
                    hist_rows.append({"scene": name, "gradient_scale": scale, "unit": unit, "beta": beta,
                                      **{f"bin_{BINS[i]:.3f}": float(h[i]) for i in range(len(h))}})
                    print(f"{name} {scale} {unit} beta {beta}: mean alpha {alpha.mean():.3f}", flush=True)
    sweep.write_csv(a.out / "beta_response.csv", rows)
    sweep.write_csv(a.out / "alpha_histograms.csv", hist_rows)
    _plot(rows, hists, a, a.out / "beta_response.png")
    command = " ".join([".venv/bin/python -m measure.beta_response"] + (argv if argv is not None else sys.argv[1:]))
    print(f"Command: `{command}` ({time.perf_counter() - started:.0f} s wall)")


def _plot(rows, hists, a, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(a.scenes)
    fig, axes = plt.subplots(1, 1 + n, figsize=(4.6 * (1 + n), 4.0), squeeze=False)
    ax = axes[0][0]
    for k, name in enumerate(a.scenes):
        for j, scale in enumerate(a.scales):
            for unit, marker in (("m", "o"), ("mm", "x")):
                pts = [(r["beta"], r["mean_alpha"]) for r in rows
                       if r["scene"] == name and r["gradient_scale"] == scale and r["unit"] == unit]
                ax.plot(*zip(*pts), marker=marker, color=f"C{j}", linestyle=("-", "--")[k], markersize=4,
                        label=f"{name}, {scale}, {unit}")
    ax.set_xlabel("beta")
    ax.set_ylabel("mean alpha (diffuse pixels)")
    ax.set_title(f"mean alpha against beta ({a.size}^2, {a.passes} x {a.photons} photons)", fontsize=8)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=5)
    for k, name in enumerate(a.scenes):
        ax = axes[0][1 + k]
        image = np.stack([hists[(name, a.scales[0], "m", b)] for b in BETAS], axis=1)
        ax.imshow(image, origin="lower", aspect="auto", cmap="magma", extent=(-0.5, len(BETAS) - 0.5, 0, 1))
        ax.set_xticks(range(len(BETAS)), [f"{b:g}" for b in BETAS], fontsize=7)
        ax.set_xlabel("beta")
        ax.set_ylabel("alpha")
        ax.set_title(f"{name}: histogram of alpha, {a.scales[0]}", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    main()
