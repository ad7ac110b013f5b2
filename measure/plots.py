"""PNG figures of the trade (matplotlib, Agg): error against time, bias against
noise, and a Figure-1-style sheet of crops."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

EXPECTED_SLOPE = -1.0 / 3.0  # RMSE ~ N^(-1/3) for alpha = 2/3 (Knaus and Zwicker)


def _style(label: str) -> dict:
    if label.startswith("fixed"):
        shade = {"fixed a=0.5": "0.65", "fixed a=0.667": "0.0", "fixed a=0.9": "0.4"}.get(label, "0.5")
        return {"color": shade, "linestyle": "-", "marker": "s"}
    beta = float(label.split("b=")[1].split()[0])
    cmap = plt.get_cmap("Blues" if "dimless" not in label else "Oranges")
    level = 0.35 + 0.6 * min(beta / 2.8, 1.0)
    return {"color": cmap(level), "linestyle": "--" if "dimless" in label else "-", "marker": "o"}


def _configs(summary: list[dict], scene: str) -> list[str]:
    seen = []
    for r in summary:
        if r["scene"] == scene and r["config"] not in seen:
            seen.append(r["config"])
    return seen


def error_vs_time(summary: list[dict], scene: str, regions, out: Path) -> None:
    """RMSE per region against mean wall time (pass-count budgets), log-log, with slope -1/3 drawn."""
    fig, axes = plt.subplots(1, len(regions), figsize=(5 * len(regions), 4.2), squeeze=False)
    for ax, region in zip(axes[0], regions):
        for label in _configs(summary, scene):
            pts = sorted((r["seconds"], r[f"rmse_{region}"]) for r in summary
                         if r["scene"] == scene and r["config"] == label and r["budget"] == "passes")
            pts = [p for p in pts if np.isfinite(p[1])]
            if not pts:
                continue
            t, e = zip(*pts)
            ax.plot(t, e, label=label, markersize=3, linewidth=1, **_style(label))
        anchor = [(r["seconds"], r[f"rmse_{region}"]) for r in summary if r["scene"] == scene
                  and r["config"] == "fixed a=0.667" and r["budget"] == "passes"]
        if anchor and np.isfinite(min(anchor)[1]):
            t0, e0 = min(anchor)
            t1 = max(anchor)[0]
            ts = np.array([t0, t1])
            ax.plot(ts, e0 * (ts / t0) ** EXPECTED_SLOPE, color="red", linewidth=2, alpha=0.5,
                    label="slope -1/3 (theory)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("render time, CPU s (1 thread)")
        ax.set_ylabel(f"RMSE, {region}")
        ax.set_title(f"{scene}: {region}")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def bias_vs_noise(summary: list[dict], scene: str, regions, out: Path) -> None:
    """Per configuration, its path through (noise, bias) as passes grow (10 -> 300), log-log."""
    fig, axes = plt.subplots(1, len(regions), figsize=(5 * len(regions), 4.2), squeeze=False)
    for ax, region in zip(axes[0], regions):
        for label in _configs(summary, scene):
            pts = sorted((r["passes"], r[f"noise_{region}"], r[f"bias_{region}"]) for r in summary
                         if r["scene"] == scene and r["config"] == label and r["budget"] == "passes")
            pts = [p for p in pts if np.isfinite(p[1]) and np.isfinite(p[2])]
            if not pts:
                continue
            _, noise, bias = zip(*pts)
            bias = np.maximum(bias, 1e-5)  # bias can be estimated as 0 (clipped): draw it at the floor
            style = _style(label)
            ax.plot(noise, bias, label=label, markersize=3, linewidth=1, **style)
            ax.plot(noise[-1], bias[-1], marker="*", markersize=8, color=style["color"])
        lim = ax.get_xlim()
        ax.plot(lim, lim, color="red", alpha=0.3, linewidth=1, label="bias = noise")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(f"noise (RMS std over seeds), {region}")
        ax.set_ylabel(f"bias (RMS of mean error), {region}")
        ax.set_title(f"{scene}: {region} (star = most passes)")
        ax.text(0.02, 0.02, "at 1e-5: bias not resolved from the seeds' noise", transform=ax.transAxes, fontsize=6)
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def best_window(mask: np.ndarray, size: int) -> tuple[int, int]:
    """(y, x) of the size x size window holding the most mask pixels."""
    c = np.pad(np.cumsum(np.cumsum(mask.astype(np.int64), 0), 1), ((1, 0), (1, 0)))
    counts = c[size:, size:] - c[:-size, size:] - c[size:, :-size] + c[:-size, :-size]
    y, x = np.unravel_index(np.argmax(counts), counts.shape)
    return int(y), int(x)


def _display(image: np.ndarray, white: float) -> np.ndarray:
    return np.clip(np.clip(image, 0, None) / white, 0, 1) ** (1 / 2.2)


def crop_sheet(reference: np.ndarray, columns: list[tuple[str, np.ndarray]], region_masks, regions,
               title: str, out: Path, crop: int) -> list[dict]:
    """Rows = regions (window with the most mask pixels), columns = reference then the given images.
    Returns the crops' RMSE per column."""
    regions = [r for r in regions if region_masks.region(r).sum() > 0]
    ncol = len(columns) + 1
    fig, axes = plt.subplots(len(regions) + 1, ncol, figsize=(2.6 * ncol, 2.6 * (len(regions) + 1)), squeeze=False)
    white = float(np.percentile(reference[region_masks.all], 99)) or 1.0
    figures = []
    images = [("reference", reference)] + columns
    for j, (name, image) in enumerate(images):
        axes[0][j].imshow(_display(image, white), interpolation="nearest")
        axes[0][j].set_title(name, fontsize=8)
    for i, region in enumerate(regions, start=1):
        y, x = best_window(region_masks.region(region), crop)
        window = (slice(y, y + crop), slice(x, x + crop))
        local_white = float(np.percentile(reference[window], 99)) or white
        for j, (name, image) in enumerate(images):
            ax = axes[i][j]
            ax.imshow(_display(image[window], local_white), interpolation="nearest")
            if j:
                d = image[window][region_masks.region(region)[window]] - reference[window][region_masks.region(region)[window]]
                e = float(np.sqrt(np.mean(d ** 2)))
                figures.append({"region": region, "image": name, "crop_rmse": e})
                ax.set_title(f"{region}: RMSE {e:.4f}", fontsize=7)
            else:
                ax.set_title(f"{region} crop ({x},{y})", fontsize=7)
        for j in range(len(images)):
            rect = plt.Rectangle((x - 0.5, y - 0.5), crop, crop, fill=False, color="yellow", linewidth=1)
            axes[0][j].add_patch(rect)
    for ax in axes.ravel():
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return figures


def alpha_maps(maps: list[tuple[str, np.ndarray]], out: Path) -> None:
    """The per-pixel alpha of adaptive runs (what the rule chose)."""
    fig, axes = plt.subplots(1, len(maps), figsize=(3 * len(maps), 3), squeeze=False)
    for ax, (name, a) in zip(axes[0], maps):
        im = ax.imshow(a, vmin=0, vmax=1, cmap="viridis", interpolation="nearest")
        ax.set_title(name, fontsize=7)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.colorbar(im, ax=axes[0].tolist(), shrink=0.8)
    fig.savefig(out, dpi=110)
    plt.close(fig)
