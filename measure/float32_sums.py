"""What float32 per-pixel sums would cost in accuracy over many passes (issue 20's 64-byte state):
`python -m measure.float32_sums [--passes 10000] [--pixels 2000]`.

The progressive update of one pixel, as the engine's statistics do it (progressive_statistics.cpp):
this pass's M photons inside R (Poisson, mean rho pi R^2) with flux Phi; N' = N + alpha M,
R'^2 = R^2 (N + alpha M) / (N + M), tau' = (tau + Phi) R'^2 / R^2; and the sum of a pass's own
direct-light estimate (D += d), and the error estimate's sums over blocks of 16 passes of the
pass's own estimate c (error_estimate.h: the block sums and the sum of the squared block means,
whose difference is the variance). Each pass is computed in double and stored either in double (the
engine today) or rounded to float32 (a float32 record), from the same random numbers. Printed: the
relative difference of the photon estimate tau / (pi R^2), of the direct mean D / n and of the
estimated variance of the pixel's mean between the two, at pass 100, 1000 and the last (the median and the largest over the pixels), against the
estimate's own relative noise at that pass, for photon densities of 0.1 to 100 photons per gather
disk per pass and alpha 0.5 (beta 0) and 0.95 (flat regions at alpha_max).

A second table does the same for the gradient's sums (the sum of the passes' gradients and of
their squared lengths), whose difference is the gradient's standard error that the adaptive rule
tests it against (progressive_statistics.cpp: gradient_standard_error, significant_gradient at 2
standard errors): the relative error of that standard error, and the share of pixels whose
decision (significant or not) the float32 sums change, for per-pass gradient noise of 0.1 to 10
times the gradient.
"""
from __future__ import annotations

import argparse

import numpy as np

from .machine_load import load_average

DENSITIES = (0.1, 1.0, 10.0, 100.0)  # photons per pass in the starting disk
ALPHAS = (0.5, 0.95)
CHECKPOINTS = (100, 1000)


def run(passes: int, pixels: int, density: float, alpha: float, seed: int = 1) -> list[dict]:
    """Per checkpoint: the float32 store's relative error of the photon and direct estimates, and the
    photon estimate's own relative noise (its spread over the pixels, which share one true value)."""
    rng = np.random.default_rng(seed)
    r2_start = 1.0
    rho = density / (np.pi * r2_start)  # photons per unit area per pass
    state = {kind: {"n": np.zeros(pixels), "r2": np.full(pixels, r2_start), "tau": np.zeros(pixels),
                    "d": np.zeros(pixels), "c": np.zeros(pixels), "block": np.zeros(pixels),
                    "block_square": np.zeros(pixels)} for kind in ("double", "float32")}
    block = 16
    out = []
    for i in range(1, passes + 1):
        # The same draws for both stores: from the double store's radius (the float32 radius
        # differs by a rounding, which must not change the photon count drawn).
        mean_count = rho * np.pi * state["double"]["r2"]
        count = rng.poisson(mean_count)
        flux_noise = rng.gamma(4.0, 0.25, pixels)  # photon powers vary (BSDF, Russian roulette)
        direct = rng.exponential(1.0, pixels)       # a light sample's estimate: mean 1, heavy-ish tail
        for kind, s in state.items():
            n, r2, tau = s["n"], s["r2"], s["tau"]
            phi = count * flux_noise  # each photon of power 1 on average
            grown = n + alpha * count
            shrink = np.where(count > 0, grown / np.maximum(n + count, 1e-300), 1.0)
            new_r2 = r2 * shrink
            new_tau = (tau + phi) * shrink
            new_n = np.where(count > 0, grown, n)
            new_d = s["d"] + direct
            c = phi / (np.pi * r2) / (rho * np.pi * r2_start) + direct  # this pass's estimate, mean about 2
            new_c = s["c"] + c
            new_block = s["block"] + c
            new_square = s["block_square"]
            if i % block == 0:
                new_square = new_square + (new_block / block) ** 2
                new_block = np.zeros(pixels)
            values = [new_n, new_r2, new_tau, new_d, new_c, new_block, new_square]
            if kind == "float32":
                values = [v.astype(np.float32).astype(np.float64) for v in values]
            s.update(zip(("n", "r2", "tau", "d", "c", "block", "block_square"), values))
        if i in CHECKPOINTS or i == passes:
            estimate = {k: s["tau"] / (np.pi * s["r2"] * i) for k, s in state.items()}
            direct_mean = {k: s["d"] / i for k, s in state.items()}
            valid = estimate["double"] > 0
            photon_error = np.abs(estimate["float32"][valid] / estimate["double"][valid] - 1)
            direct_error = np.abs(direct_mean["float32"] / direct_mean["double"] - 1)
            noise = estimate["double"][valid].std() / estimate["double"][valid].mean()
            blocks = i // block
            variance = {}
            for k, st in state.items():
                # The variance of the pixel's mean from its blocks' spread (error_estimate.h's V).
                variance[k] = (st["block_square"] / blocks - (st["c"] - st["block"]) ** 2 / (blocks * block) ** 2
                               ) / blocks if blocks > 1 else np.full(pixels, np.nan)
            variance_error = np.abs(variance["float32"] / variance["double"] - 1)
            out.append({"pass": i, "photon_median": float(np.median(photon_error)),
                        "photon_max": float(photon_error.max()), "direct_median": float(np.median(direct_error)),
                        "direct_max": float(direct_error.max()), "noise": float(noise),
                        "variance_median": float(np.nanmedian(variance_error)),
                        "variance_max": float(np.nanmax(variance_error))})
    return out


GRADIENT_NOISES = (0.1, 1.0, 10.0)  # the per-pass gradient's spread over its true length
SIGMAS = 2.0                          # the engine's default gradient_sigmas


def gradient_run(passes: int, pixels: int, noise: float, seed: int = 2) -> list[dict]:
    """Per checkpoint: the float32 store's relative error of the gradient's standard error, and the
    share of pixels whose significance decision it flips."""
    rng = np.random.default_rng(seed)
    true = np.array([1.0, 0.5, 0.0]) * rng.lognormal(0.0, 1.0, (pixels, 1))  # each pixel's own gradient
    sums = {kind: {"g": np.zeros((pixels, 3)), "square": np.zeros(pixels)} for kind in ("double", "float32")}
    out = []
    for i in range(1, passes + 1):
        g = true + noise * np.linalg.norm(true, axis=1, keepdims=True) * rng.standard_normal((pixels, 3))
        for kind, s in sums.items():
            new_g, new_square = s["g"] + g, s["square"] + (g * g).sum(axis=1)
            if kind == "float32":
                new_g, new_square = (v.astype(np.float32).astype(np.float64) for v in (new_g, new_square))
            s.update(g=new_g, square=new_square)
        if i in CHECKPOINTS or i == passes:
            error, significant = {}, {}
            for kind, s in sums.items():
                g2 = (s["g"] ** 2).sum(axis=1)
                error[kind] = np.sqrt(np.maximum(0.0, i / (i - 1) * (s["square"] - g2 / i)))
                significant[kind] = np.sqrt(g2) - SIGMAS * error[kind] > 0
            relative = np.abs(error["float32"] / error["double"] - 1)
            out.append({"pass": i, "error_median": float(np.median(relative)), "error_max": float(relative.max()),
                        "flipped": float(np.mean(significant["float32"] != significant["double"]))})
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--passes", type=int, default=10_000)
    parser.add_argument("--pixels", type=int, default=2000)
    args = parser.parse_args(argv)
    print(f"{args.pixels} pixels, {args.passes} passes; load average before: "
          + load_average())
    print("| photons per disk per pass | alpha | pass | photon estimate: float32 error median / max | "
          "its own noise | direct mean: float32 error median / max | variance of the mean: float32 error "
          "median / max |")
    print("|---|---|---|---|---|---|---|")
    for density in DENSITIES:
        for alpha in ALPHAS:
            for row in run(args.passes, args.pixels, density, alpha):
                print(f"| {density:g} | {alpha:g} | {row['pass']} | {row['photon_median']:.1e} / "
                      f"{row['photon_max']:.1e} | {row['noise']:.1e} | {row['direct_median']:.1e} / "
                      f"{row['direct_max']:.1e} | {row['variance_median']:.1e} / {row['variance_max']:.1e} |",
                      flush=True)
    print()
    print("| gradient noise per pass / gradient | pass | its standard error: float32 error median / max | "
          "pixels whose significance flips |")
    print("|---|---|---|---|")
    for noise in GRADIENT_NOISES:
        for row in gradient_run(args.passes, args.pixels, noise):
            print(f"| {noise:g} | {row['pass']} | {row['error_median']:.1e} / {row['error_max']:.1e} | "
                  f"{row['flipped']:.2%} |", flush=True)


if __name__ == "__main__":
    main()
