"""Runs our engine on a catalog scene with snapshots at pass counts and at wall-time budgets.

One run goes to its largest checkpoint; the image (and the alpha and radius
maps) are copied at every pass-count checkpoint and at the first pass whose
cumulative run_pass() time reaches each time budget. Only run_pass() is
timed: copying images out is excluded. The budget clock is the process CPU
time (time.process_time): with one engine thread on an idle machine it equals
the wall time, and on this shared 2-core machine it does not grow with other
people's load (identical runs measured 2.6 to 4.2 s of wall time). Wall time
is recorded beside it.
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Optional

import numpy as np

import adaptive_ppm_native as native


MAX_BOUNCES = 64  # every run and reference: truncation (about 0.73^64 of the light) is negligible
CLOCK = "process_time"  # the budget clock (see the module doc)


def _hash_core() -> str:
    import hashlib

    with open(native._core.__file__, "rb") as f:
        return hashlib.sha1(f.read()).hexdigest()[:12]


# Hashed right after the import, so it names the binary this process loaded even if a rebuild replaces
# the file later (measured: a reinstall during a reference run had been labelled with the new hash).
_BUILD = _hash_core()


def build_id() -> str:
    """Short hash of the engine binary this process loaded: results of different builds must not mix."""
    return _BUILD


def clamp_defaults() -> tuple[float, float]:
    """The engine's default adaptive alpha clamp (used by every sweep run)."""
    s = native.Settings()
    return float(s.alpha_min), float(s.alpha_max)


def default_beta() -> float:
    return float(native.Settings().beta)


def default_gradient_scale() -> str:
    return str(native.Settings().gradient_scale)


def default_gradient_sigmas() -> float:
    return float(native.Settings().gradient_sigmas)


@dataclass(frozen=True)
class Config:
    """What a run is: alpha rule and budget knobs (the settings the sweep varies)."""

    label: str
    alpha_mode: str  # 'ADAPTIVE' or 'FIXED'
    beta: float = 0.7
    alpha: float = 2.0 / 3.0
    gradient_scale: str = "RELATIVE"
    direct_light: str = "SAMPLED"
    alpha_min: Optional[float] = None  # None: the engine's default clamp
    alpha_max: Optional[float] = None
    gradient_sigmas: Optional[float] = None  # None: the engine's default

    def settings(self, photons_per_pass: int, seed: int, threads: int, **extra) -> "native.Settings":
        extra.setdefault("max_bounces", MAX_BOUNCES)
        for name in ("alpha_min", "alpha_max", "gradient_sigmas"):
            if getattr(self, name) is not None:
                extra.setdefault(name, float(getattr(self, name)))
        return native.Settings(
            alpha_mode=self.alpha_mode, beta=float(self.beta), alpha=float(self.alpha),
            gradient_scale=self.gradient_scale, direct_light=self.direct_light,
            photons_per_pass=int(photons_per_pass), seed=int(seed), threads=int(threads), **extra,
        )


@dataclass
class Snapshot:
    passes: int
    seconds: float  # cumulative run_pass() CPU time of this process
    wall_seconds: float  # cumulative run_pass() wall time
    photons_emitted: int
    image: np.ndarray  # (h, w, 3) float32
    alpha: np.ndarray  # (h, w) float32
    radius: np.ndarray  # (h, w) float32
    budget: str  # 'passes' or 'time'
    budget_value: float  # the pass count; for 'time', the name of the time budget (see run)


@dataclass
class RunResult:
    config: Config
    seed: int
    snapshots: list[Snapshot] = field(default_factory=list)
    stats: dict = field(default_factory=dict)
    seconds_per_stage: dict = field(default_factory=dict)


class Prepared:
    """A catalog scene converted once (Scene, Camera) for many runs."""

    def __init__(self, spec, width: int, height: int):
        self.spec = spec
        self.width, self.height = width, height
        self.scene = spec.native_scene()
        self.camera = spec.native_camera(width, height)


def _copy(renderer, width: int, height: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rgba = np.empty((height, width, 4), dtype=np.float32)
    renderer.image(rgba)
    a = np.empty((height, width), dtype=np.float32)
    r = np.empty((height, width), dtype=np.float32)
    renderer.alpha(a)
    renderer.radius(r)
    return rgba[..., :3].copy(), a, r


def run(prepared: Prepared, config: Config, seed: int, photons_per_pass: int,
        pass_checkpoints=(), time_budgets=(), threads: int = 1, max_passes: Optional[int] = None,
        **extra_settings) -> RunResult:
    """Renders until the last pass checkpoint and the last time budget are both reached
    (or max_passes); returns the snapshots in the order taken. time_budgets are (name, seconds)
    pairs; a 'time' snapshot's budget_value is the name."""
    settings = config.settings(photons_per_pass, seed, threads, **extra_settings)
    renderer = native.Renderer(prepared.scene, prepared.camera, settings)
    passes_left = sorted(set(int(p) for p in pass_checkpoints))
    times_left = sorted(((float(t), float(name)) for name, t in time_budgets))
    result = RunResult(config, seed)
    elapsed, wall, n = 0.0, 0.0, 0
    while passes_left or times_left:
        if max_passes is not None and n >= max_passes:
            break
        start, start_wall = time.process_time(), time.perf_counter()
        renderer.run_pass()
        elapsed += time.process_time() - start
        wall += time.perf_counter() - start_wall
        n += 1
        take = []
        while passes_left and n >= passes_left[0]:
            take.append(("passes", float(passes_left.pop(0))))
        while times_left and elapsed >= times_left[0][0]:
            take.append(("time", times_left.pop(0)[1]))
        if take:
            image, alpha, radius = _copy(renderer, prepared.width, prepared.height)
            emitted = int(renderer.stats()["photons_emitted"])
            for budget, value in take:
                result.snapshots.append(Snapshot(n, elapsed, wall, emitted, image, alpha, radius, budget, value))
    result.stats = renderer.stats()
    return result


def config_dict(config: Config) -> dict:
    return asdict(config)
