"""Reference images with provenance: `python -m measure.reference [--quick]`.

For each measured scene S (cornell_box with its glass sphere, occluded_plane)
and its diffuse variant D (glass made Lambertian; occluded_plane is already
diffuse):
1. Cycles renders D: two seeds of SAMPLES/2 each (box filter 1 px, no
   denoising, see measure.cycles); image = their mean, variance of the mean per
   pixel = ((a - b) / 2)^2.
2. Our engine renders D and S with a long fixed-alpha 2/3 run, two seeds each
   (same estimator of its noise).
3. Agreement on D, per region: ratio = mean (engine - cycles)^2 /
   mean (var_engine + var_cycles). Both unbiased and independent: ratio ~ 1;
   bias of the long run shows as ratio > 1. The long run of S is trusted in
   the regions where the ratio on D is below AGREEMENT_LIMIT (measured: flat
   and indirect agree; at edges the long run keeps a kernel bias, so edge
   errors are also measured on D against Cycles).
The reference of S is Cycles when S has no glass (independent), else the long
engine run. Files: measure/references/<name>.<source>.exr (RGB), .var.exr (the
variance of the mean) and .json (what produced it, how long, its noise).
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

from . import catalog, cycles, imageio, masks as masks_mod, metrics

REFERENCE_DIR = Path(__file__).resolve().parent / "references"
SIZE = 64
CYCLES_SAMPLES = 4096  # per pixel of the supersampled render, both seeds together
CYCLES_SUPERSAMPLE = 2
ENGINE_PHOTONS = 100_000
ENGINE_PASSES = 200
AGREEMENT_LIMIT = 2.0  # ratio of squared difference to summed noise variance, stated in the module doc
SCENES = ("cornell_box", "occluded_plane")


def paths(name: str, source: str, directory: Path = REFERENCE_DIR) -> tuple[Path, Path]:
    base = directory / f"{name}.{source}"
    return Path(str(base) + ".exr"), Path(str(base) + ".var.exr")


def load(name: str, source: str, directory: Path = REFERENCE_DIR) -> tuple[np.ndarray, np.ndarray, dict]:
    """(image (h,w,3), variance of the mean (h,w,3), provenance dict)."""
    image_path, var_path = paths(name, source, directory)
    return (imageio.read_exr(image_path)[..., :3], imageio.read_exr(var_path)[..., :3],
            imageio.read_provenance(image_path))


def best(name: str, directory: Path = REFERENCE_DIR) -> tuple[np.ndarray, np.ndarray, dict]:
    """The reference the measurements use for `name` (see module doc)."""
    if catalog.diffuse_name(name) == name and paths(name, "cycles", directory)[0].exists():
        return load(name, "cycles", directory)
    if not paths(name, "engine", directory)[0].exists():
        sys.exit(f"reference: none of {name} in {directory}: make it with "
                 f"`python -m measure.reference --scenes {name} --dir {directory}` (and its --size)")
    return load(name, "engine", directory)


def check_engine_build(name: str, directory: Path = REFERENCE_DIR) -> None:
    """Exits if the reference of `name` is a long engine run of another build (not certified equivalent)."""
    from . import engine

    _, _, info = best(name, directory)
    if info.get("source") == "engine" and engine.build_id() not in \
            [info.get("engine_build")] + info.get("equivalent_builds", []):
        sys.exit(f"reference of {name} was made by engine build {info.get('engine_build')}, this is "
                 f"{engine.build_id()}: rerun `python -m measure.reference --engine-only`, or --certify-build")


def _store(name, source, image, variance, info, directory, region_masks):
    image_path, var_path = paths(name, source, directory)
    imageio.write_exr(image_path, image.astype(np.float32))
    imageio.write_exr(var_path, variance.astype(np.float32))
    info["noise_rms_all_pixels"] = float(np.sqrt(np.mean(variance)))
    if region_masks is None:  # per-region figures are added by the agreement step
        imageio.write_provenance(image_path, info)
        print(f"reference: wrote {image_path.name} ({info['seconds']:.1f} s)", flush=True)
        return
    info["noise_rms_per_region"] = {
        r: float(np.sqrt(np.mean(variance[region_masks.region(r)]))) if region_masks.region(r).any() else None
        for r in masks_mod.REGIONS
    }
    info["mean_per_region"] = {
        r: float(np.mean(image[region_masks.region(r)])) if region_masks.region(r).any() else None
        for r in masks_mod.REGIONS
    }
    imageio.write_provenance(image_path, info)
    print(f"reference: wrote {image_path.name} ({info['seconds']:.1f} s, noise rms all "
          f"{info['noise_rms_per_region']['all']:.4g})", flush=True)


def _command() -> str:
    return " ".join([".venv/bin/python", "-m", "measure.reference"] + sys.argv[1:])


def _git_commit() -> str:
    import subprocess
    done = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent, capture_output=True,
                          text=True)
    return done.stdout.strip() or "unknown"


def downsample(image: np.ndarray, factor: int) -> np.ndarray:
    """Mean of factor x factor pixel blocks: a 1 px box filter at the coarse size, exactly."""
    h, w = image.shape[0] // factor, image.shape[1] // factor
    return image[: h * factor, : w * factor].reshape(h, factor, w, factor, -1).mean(axis=(1, 3))


def render_cycles(name: str, size: int, samples: int, directory: Path, region_masks, supersample: int = 1) -> None:
    """Two seeds of samples/2 at size*supersample, box-downsampled to size. A render already in
    directory/tmp with the same name, size, samples and seed is reused (its seconds are kept)."""
    half = max(samples // 2, 1)
    images, seconds = [], 0.0
    tmp = directory / "tmp"
    full = size * supersample
    for seed in (1, 2):
        out = tmp / f"{name}.cycles.{full}px.{half}spp.{seed}.exr"
        if out.exists() and imageio.sidecar(out).exists():
            image, s = imageio.read_exr(out), imageio.read_provenance(out)["seconds"]
        else:
            image, s = cycles.render(name, full, full, half, seed, out, threads=1)
            imageio.write_provenance(out, {"seconds": s})
        images.append(downsample(image[..., :3], supersample))
        seconds += s
    import subprocess
    version = subprocess.run([sys.executable, "-c", "import bpy; print(bpy.app.version_string)"],
                             capture_output=True, text=True).stdout.strip()
    info = {
        "scene": name, "source": "cycles", "blender": version, "resolution": [size, size],
        "rendered_at": [full, full], "downsampled": f"{supersample}x{supersample} box mean",
        "samples_total": 2 * half, "seeds": [1, 2], "samples_per_seed": half,
        "settings": {"pixel_filter": "BOX", "filter_width": 1.0, "denoising": False, "adaptive_sampling": False,
                     "clamp": 0, "bounces": cycles.BOUNCES, "threads": 1, "light_visible_camera": False},
        "seconds": seconds, "command": _command(), "git_commit": _git_commit(),
        "builder": "adaptive_ppm_addon.builtin_scene.build_scene",
        "noise_estimate": "variance of the mean per pixel = ((seed1 - seed2) / 2)^2",
    }
    _store(name, "cycles", (images[0] + images[1]) / 2, metrics.pair_noise_variance(*images), info, directory,
           region_masks)


def render_engine(name: str, size: int, photons: int, passes: int, directory: Path, region_masks,
                  threads: int) -> None:
    from . import engine
    import adaptive_ppm_native as native

    prepared = engine.Prepared(catalog.scene(name), size, size)
    config = engine.Config("reference", "FIXED", alpha=2.0 / 3.0)
    images, seconds, stats = [], 0.0, {}
    for seed in (101, 102):
        start = time.perf_counter()
        result = engine.run(prepared, config, seed, photons, pass_checkpoints=[passes], threads=threads)
        seconds += time.perf_counter() - start
        images.append(result.snapshots[-1].image)
        stats = {k: v for k, v in result.stats.items() if isinstance(v, (int, float, str))}
    info = {
        "scene": name, "source": "engine", "resolution": [size, size], "alpha_mode": "FIXED", "alpha": 2.0 / 3.0,
        "photons_per_pass": photons, "passes_per_seed": passes, "seeds": [101, 102], "max_bounces": engine.MAX_BOUNCES,
        "threads": threads, "seconds": seconds, "command": _command(), "git_commit": _git_commit(),
        "engine_stats_last_seed": stats,
        "engine_module": getattr(native, "__file__", "?"), "engine_build": engine.build_id(),
        "host": platform.node(),
        "noise_estimate": "variance of the mean per pixel = ((seed101 - seed102) / 2)^2; bias not included",
    }
    _store(name, "engine", (images[0] + images[1]) / 2, metrics.pair_noise_variance(*images), info, directory,
           region_masks)


def agreement(name: str, directory: Path, region_masks) -> dict:
    """Per-region ratio of the squared engine-Cycles difference to their summed noise variance."""
    a, va, _ = load(name, "engine", directory)
    b, vb, _ = load(name, "cycles", directory)
    out = {}
    for r in masks_mod.REGIONS:
        m = region_masks.region(r)
        if not m.any():
            continue
        d2 = float(np.mean((a[m] - b[m]) ** 2))
        v = float(np.mean(va[m] + vb[m]))
        out[r] = {"ratio": d2 / v, "rms_difference": d2 ** 0.5, "rms_noise": v ** 0.5,
                  "mean_engine": float(a[m].mean()), "mean_cycles": float(b[m].mean()), "pixels": int(m.sum())}
    out["trusted_regions"] = [r for r in masks_mod.REGIONS if r in out and out[r]["ratio"] < AGREEMENT_LIMIT]
    out["limit"] = AGREEMENT_LIMIT
    return out


_FIXED_ALPHA_PROBE = """
import sys, hashlib, numpy as np
sys.path.insert(0, sys.argv[1])
import adaptive_ppm_native as native
from adaptive_ppm_native import scenes
for name in ("cornell_box", "occluded_plane"):
    spec = scenes.BUILTIN_SCENES[name]()
    r = native.Renderer(spec.native_scene(), spec.native_camera(64, 64), native.Settings(
        alpha_mode="FIXED", alpha=2.0 / 3.0, photons_per_pass=20000, seed=3, threads=1, max_bounces=64))
    for _ in range(20):
        r.run_pass()
    image = np.empty((64, 64, 4), np.float32)
    r.image(image)
    np.save(f"{sys.argv[2]}/{name}.npy", image)
    print(name, hashlib.sha1(image.tobytes()).hexdigest())
"""
# A build whose fixed-alpha images differ from the references' build by float32 rounding alone (their
# RMS difference at most this fraction of the image's mean, where the references' own noise is 1e-3
# of it and more) renders the same references: e.g. sums kept in float32, or gathered in another order.
ROUNDING_TOLERANCE = 1e-5


def certify_build(old_package_parent: Path, directory: Path) -> None:
    """A new engine build that only changed the adaptive rule or its defaults renders fixed-alpha images
    bitwise like the build that made the engine references, and one that changed the arithmetic's
    rounding renders them within ROUNDING_TOLERANCE. Checked here (20 fixed-alpha passes of both
    measured scenes in both builds, image hashes compared, else their difference); if so, the current
    build is recorded as equivalent in each engine reference's provenance, which the measurements
    then accept."""
    import subprocess
    import tempfile

    from . import engine

    def probe(site: str, out: str) -> str:
        done = subprocess.run([sys.executable, "-c", _FIXED_ALPHA_PROBE, site, out], capture_output=True,
                              text=True, cwd="/")
        if done.returncode != 0:
            sys.exit(f"reference: the fixed-alpha probe failed:\n{done.stderr[-2000:]}")
        return done.stdout

    import adaptive_ppm_native
    with tempfile.TemporaryDirectory() as old_images, tempfile.TemporaryDirectory() as new_images:
        old = probe(str(old_package_parent), old_images)
        new = probe(str(Path(adaptive_ppm_native.__file__).parent.parent), new_images)
        check = "image sha1 equal in both builds: " + new.strip().replace("\n", "; ")
        if old != new:
            differences = {}
            for name in SCENES:
                a, b = np.load(f"{old_images}/{name}.npy"), np.load(f"{new_images}/{name}.npy")
                differences[name] = float(np.sqrt(np.mean((a - b) ** 2)) / max(float(np.mean(np.abs(a))), 1e-30))
            if max(differences.values()) > ROUNDING_TOLERANCE:
                sys.exit(f"reference: fixed-alpha images differ between the builds by more than rounding "
                         f"(RMS / mean: {differences}):\n{old}\n{new}")
            check = "images within float32 rounding of the references' build, RMS difference / mean " + \
                "; ".join(f"{name} {d:.2g}" for name, d in differences.items())
            print(f"reference: fixed-alpha images differ by rounding alone: {check}")
    for image_path in directory.glob("*.engine.exr"):
        info = imageio.read_provenance(image_path)
        info.setdefault("equivalent_builds", [])
        if engine.build_id() not in info["equivalent_builds"]:
            info["equivalent_builds"].append(engine.build_id())
        info["equivalence_check"] = "20 passes of FIXED alpha 2/3 at 64x64 of cornell_box and occluded_plane, " + check
        imageio.write_provenance(image_path, info)
        print(f"reference: {image_path.name} valid for build {engine.build_id()} ({check})")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--size", type=int, default=SIZE)
    p.add_argument("--cycles-samples", type=int, default=CYCLES_SAMPLES)
    p.add_argument("--cycles-supersample", type=int, default=CYCLES_SUPERSAMPLE)
    p.add_argument("--photons", type=int, default=ENGINE_PHOTONS)
    p.add_argument("--passes", type=int, default=ENGINE_PASSES)
    p.add_argument("--threads", type=int, default=0, help="engine threads (0 = all)")
    p.add_argument("--scenes", nargs="*", default=list(SCENES))
    p.add_argument("--dir", type=Path, default=REFERENCE_DIR)
    p.add_argument("--quick", action="store_true", help="tiny budgets, for a smoke test")
    p.add_argument("--skip-existing", action="store_true")
    p.add_argument("--cycles-only", action="store_true", help="only the Cycles renders (no engine needed)")
    p.add_argument("--engine-only", action="store_true", help="only the engine's long runs")
    p.add_argument("--no-agreement", action="store_true",
                   help="skip the engine run of the diffuse variant, which only serves the agreement check")
    p.add_argument("--certify-build", type=Path, metavar="OLD_SITE",
                   help="folder holding the adaptive_ppm_native package of the build that made the engine "
                        "references: check that this build renders fixed alpha bitwise alike, record it, exit")
    a = p.parse_args(argv)
    if a.certify_build:
        certify_build(a.certify_build, a.dir)
        return
    if a.quick:
        a.size, a.cycles_samples, a.photons, a.passes, a.cycles_supersample = 32, 64, 20_000, 20, 1
    a.dir.mkdir(parents=True, exist_ok=True)
    report = {}
    for name in a.scenes:
        diffuse = catalog.diffuse_name(name)
        todo = [(diffuse, "cycles")] + ([] if a.no_agreement else [(diffuse, "engine")]) + \
            ([(name, "engine")] if diffuse != name else [])
        for scene_name, source in todo:
            if a.skip_existing and paths(scene_name, source, a.dir)[0].exists():
                continue
            if (a.cycles_only and source != "cycles") or (a.engine_only and source == "cycles"):
                continue
            spec = catalog.scene(scene_name)
            region_masks = None if a.cycles_only else masks_mod.compute(spec, a.size, a.size)
            if source == "cycles":
                render_cycles(scene_name, a.size, a.cycles_samples, a.dir, region_masks, a.cycles_supersample)
            else:
                render_engine(scene_name, a.size, a.photons, a.passes, a.dir, region_masks, a.threads)
        if a.cycles_only or a.no_agreement or not paths(diffuse, "cycles", a.dir)[0].exists():
            continue
        region_masks = masks_mod.compute(catalog.scene(diffuse), a.size, a.size)
        report[diffuse] = agreement(diffuse, a.dir, region_masks)
        print(json.dumps({diffuse: report[diffuse]}, indent=1), flush=True)
    if report:
        (a.dir / "agreement.json").write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
