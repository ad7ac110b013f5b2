"""Error metrics against a reference, per region, and bias/noise from K seeds.

Definitions (images are (h, w, 3) scene-linear RGB; a region is a boolean
(h, w) mask; sums run over the region's pixels and the three channels):
- MSE = mean (x - ref)^2, RMSE = sqrt(MSE); net RMSE = sqrt(MSE - mean var_ref), the
  error against the truth once the reference's own noise (variance of its mean) is taken out.
- relMSE = sum (x - ref)^2 / sum ref^2 (normalised MSE; scale free).
- From K runs x_k of one configuration, mean image m and per-pixel sample
  variance v (ddof 1): noise^2 = mean v (the variance of a single run),
  bias^2 = mean (m - ref)^2 - noise^2 / K - var_ref (the expected excess of the
  squared mean error over what the seeds' and the reference's own noise
  explain), clipped at 0. So MSE of a single run ~ bias^2 + noise^2.
"""
from __future__ import annotations

import numpy as np


def _rgb(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    return x[..., :3] if x.ndim == 3 else x


def mse(x, ref, mask) -> float:
    d = (_rgb(x) - _rgb(ref))[mask]
    return float(np.mean(d * d)) if d.size else float("nan")


def rmse(x, ref, mask) -> float:
    return float(np.sqrt(mse(x, ref, mask)))


def rmse_net(x, ref, ref_variance, mask) -> float:
    """RMSE with the reference's own noise removed: sqrt(max(MSE - mean var_ref, 0)). For x
    independent of the reference, E (x - ref)^2 = E (x - truth)^2 + var_ref per pixel."""
    m = mse(x, ref, mask)
    v = float(np.mean(_rgb(ref_variance)[mask])) if ref_variance is not None else 0.0
    return float(np.sqrt(max(m - v, 0.0)))


def rel_mse(x, ref, mask) -> float:
    r = _rgb(ref)[mask]
    d = _rgb(x)[mask] - r
    den = float(np.sum(r * r))
    return float(np.sum(d * d) / den) if den > 0 else float("nan")


def bias_noise(runs: list, ref, mask, ref_variance=None) -> tuple[float, float]:
    """(bias, noise) RMS over the region from K >= 2 runs of one configuration (see module doc)."""
    stack = np.stack([_rgb(x)[mask] for x in runs])
    k = len(runs)
    if k < 2 or stack.shape[1] == 0:
        return float("nan"), float("nan")
    mean = stack.mean(axis=0)
    var = stack.var(axis=0, ddof=1)
    noise2 = float(np.mean(var))
    d = mean - _rgb(ref)[mask]
    ref_var = float(np.mean(_rgb(ref_variance)[mask])) if ref_variance is not None else 0.0
    bias2 = float(np.mean(d * d)) - noise2 / k - ref_var
    return float(np.sqrt(max(bias2, 0.0))), float(np.sqrt(noise2))


def pair_noise_variance(a, b) -> np.ndarray:
    """Per-pixel variance of the mean of two independent estimates a, b: ((a - b) / 2)^2."""
    d = (_rgb(a) - _rgb(b)) / 2.0
    return d * d


def without_highlights(ref, factor=10.0, margin=2) -> np.ndarray:
    """(h, w) bool: the pixels away from the reference's highlights (a sun's reflection on a glossy
    sphere, a few pixels of radiance in the hundreds), which are most of a whole image's squared
    error in every engine (camera jitter over a highlight smaller than a pixel) and say nothing of
    the rest: pixels whose luminance is above `factor` times the 99th percentile of the image's,
    and those within `margin` pixels of them, are left out."""
    luminance = _rgb(ref) @ np.array([0.2126, 0.7152, 0.0722])
    hot = luminance > factor * np.percentile(luminance, 99)
    near = hot.copy()
    for dy in range(-margin, margin + 1):
        for dx in range(-margin, margin + 1):
            near |= np.roll(np.roll(hot, dy, axis=0), dx, axis=1)
    return ~near
