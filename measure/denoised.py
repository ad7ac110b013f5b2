"""Denoised against denoised, as users compare final frames, in one bpy process:
`.venv/bin/python -m measure.denoised [--seconds 5 20 60] [--scenes ...] [--size 256]`.

Scenes: the Cornell box with glass, the diffuse Cornell box and the occluded plane (the catalog's,
built in Blender by the add-on's builder) and Blender's default scene with the cube made Diffuse
(measure.user_scenes); --scenes also takes the other user scenes (default_principled, spot_floor,
many_lights: 64 coloured lights and the world). For each time budget, on all cores, with the same time limit:
- Cycles: its time limit, 64 bounces of every kind, box filter 1 px (measure.cycles), and its
  final-render denoising: OpenImageDenoise from albedo and normal, prefilter Accurate. Its
  Noisy Image is the raw image of the same render.
- Adaptive PPM: its defaults, Denoise on (OIDN from our Denoising Albedo and Normal); its Noisy
  Image is the raw image.
References: the catalog scenes' of measure/references/<size> (measure.reference.best: Cycles for
the diffuse scenes, the long engine run for the glass), the default scene's Cycles at
--reference-samples spp, two seeds, cached in --out. RMSE with the reference's noise taken out
(metrics.rmse_net) over the diffuse pixels ("non-light", measure.masks' `all`) and the caustic of
the catalog scenes, over the whole image for the default scene (for the user scenes also without
the reference's highlights, where it has some: metrics.without_highlights). Prints one line per render and
the load average; writes --out/summary.json, headline.md (the README table) and
error_vs_time_<scene>.png (raw and denoised, both engines; not with --seeds). --variant renders ours
a second time with other settings in the same run (its own columns). --seeds S1 S2 ... renders every
budget once per seed (Cycles' seed and ours both S, never a seed its scene's reference was rendered
with, whose samples the render would repeat; without it Cycles' is 7 and ours its default) and adds a table over the seeds: each column's mean RMSE, and ours over Cycles' denoised as the ratio of those
means with the range of the seeds' own ratios (where one run decides nothing, as an HDRI's sun
in a glossy sphere, whose denoised error moves twofold between Cycles' seeds).
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import bpy  # first: before anything that loads native libraries
import numpy as np

from . import catalog, masks as masks_mod, metrics, reference, user_scenes
from .cycles import configure_reference_cycles
from .imageio import read_exr
from .machine_load import load_average

# The catalog scenes and the user scenes of measure.user_scenes (the default four by default).
SCENES = ("cornell_box", "cornell_box_diffuse", "occluded_plane", "default_diffuse")
ALL_SCENES = catalog.NAMES + user_scenes.SCENES
ENGINES = ("cycles", "ours")


def build(name, size):
    """The bpy scene of `name` at size x size, and its region masks (None for the default scene)."""
    if name in catalog.NAMES:
        from adaptive_ppm_addon import builtin_scene
        scene = user_scenes.factory_scene()
        spec = catalog.scene(name)
        scene = builtin_scene.build_scene(spec, scene)
        for leftover in ("Cube", "Light", "Camera"):  # the startup file's objects
            if leftover in bpy.data.objects:
                bpy.data.objects.remove(bpy.data.objects[leftover])
        scene.camera = next(o for o in scene.objects if o.type == "CAMERA")
        region_masks = masks_mod.compute(spec, size, size)
    else:
        scene = user_scenes.build(name)
        region_masks = None
    user_scenes.set_output(scene, size, size, "")
    return scene, region_masks


def _layers(path):
    """{pass name: (h, w, 3) float64} of a multilayer EXR (row 0 = top): its colour passes (RGB) and
    vector passes (XYZ: the Denoising Normal)."""
    import OpenImageIO as oiio
    image = oiio.ImageInput.open(str(path))
    passes, index = {}, 0
    while image.seek_subimage(index, 0):
        spec = image.spec()
        pixels = image.read_image(index, 0, 0, spec.nchannels, oiio.FLOAT).reshape(spec.height, spec.width, -1)
        channels = {c.split(".")[-1]: pixels[..., i] for i, c in enumerate(spec.channelnames)}
        name = spec.get_string_attribute("name") or ""
        for components in ("RGB", "XYZ"):
            if all(c in channels for c in components):
                passes[name.split(".")[-1]] = np.stack([channels[c] for c in components], -1).astype(np.float64)
        index += 1
    image.close()
    return passes


def render(scene, path):
    """(raw, denoised, wall seconds) of one render with denoising on and its passes stored."""
    path = Path(path)
    if path.exists():
        path.unlink()
    scene.render.filepath = str(path)
    if hasattr(scene.render.image_settings, "media_type"):  # Blender 5
        scene.render.image_settings.media_type = "MULTI_LAYER_IMAGE"
    scene.render.image_settings.file_format = "OPEN_EXR_MULTILAYER"
    scene.render.image_settings.color_depth = "32"
    start = time.perf_counter()
    bpy.ops.render.render(write_still=True, scene=scene.name)
    wall = time.perf_counter() - start
    passes = _layers(path)
    return passes["Noisy Image"], passes["Combined"], wall


def cycles(scene, path, seconds, seed=None):
    configure_reference_cycles(scene, 1 << 20, 7 if seed is None else seed, 64)
    c = scene.cycles
    c.time_limit = seconds
    c.use_denoising = True
    c.denoiser = "OPENIMAGEDENOISE"
    c.denoising_input_passes = "RGB_ALBEDO_NORMAL"
    c.denoising_prefilter = "ACCURATE"
    scene.view_layers[0].cycles.denoising_store_passes = True
    for obj in scene.objects:  # as our engine: lights are not seen by camera rays
        if obj.type == "LIGHT":
            obj.visible_camera = False
    raw, denoised, wall = render(scene, path)
    return raw, denoised, wall, {"samples": None, "seed": scene.cycles.seed}


def ours(scene, path, seconds, overrides=(), seed=None):
    from adaptive_ppm_addon import engine
    scene.render.engine = engine.ENGINE_ID
    s = scene.adaptive_ppm
    s.passes, s.time_limit, s.use_denoising = 0, seconds, True
    if seed is not None:
        s.seed = seed
    for name, value in overrides:
        setattr(s, name, type(getattr(s, name))(value))
    scene.view_layers[0].adaptive_ppm.use_pass_denoising_data = True
    engine.keep_last_export = True  # to record the seed the engine rendered with
    try:
        raw, denoised, wall = render(scene, path)
        engine_seed = engine.last_settings.seed if engine.last_settings is not None else None
    finally:
        engine.keep_last_export = False
        engine.last_export = engine.last_settings = None
    stats = dict(engine.last_render_stats)
    if not stats.get("denoised"):
        raise SystemExit(f"our render was not denoised: {stats.get('denoise_message') or stats.get('error')}")
    return raw, denoised, wall, {"passes": stats["passes"], "denoise_seconds": stats["denoise_seconds"],
                                 "seed": engine_seed}


# The Cycles seeds of the user scenes' references (the catalog's say theirs: reference_seeds).
REFERENCE_SEEDS = (0, 1)


def default_scene_reference(name, size, samples, out):
    images = []
    for seed in REFERENCE_SEEDS:
        path = out / f"{name}_reference_{size}_{samples}spp_seed{seed}.exr"
        if not path.exists():
            scene, _ = build(name, size)
            configure_reference_cycles(scene, samples, seed, 64)
            for obj in scene.objects:
                if obj.type == "LIGHT":
                    obj.visible_camera = False
            scene.render.filepath = str(path)
            scene.render.image_settings.file_format = "OPEN_EXR"
            bpy.ops.render.render(write_still=True, scene=scene.name)
        images.append(read_exr(path)[..., :3].astype(np.float64))
    return (images[0] + images[1]) / 2, metrics.pair_noise_variance(images[0], images[1])


def reference_of(name, size, reference_samples, out):
    """(reference image, its per-pixel noise variance) of `name`: the catalog's, or Cycles' cached in out."""
    if name in catalog.NAMES:
        reference.check_engine_build(name, reference.REFERENCE_DIR / str(size))
        ref, ref_var, _ = reference.best(name, reference.REFERENCE_DIR / str(size))
        return ref, ref_var
    return default_scene_reference(name, size, reference_samples, out)


def reference_seeds(name, size):
    """The seeds the reference of `name` was rendered with (Cycles', or our engine's for the long engine
    runs): a render with one of them repeats the reference's samples, and its error against it reads low."""
    if name in catalog.NAMES:
        return set(reference.best(name, reference.REFERENCE_DIR / str(size))[2].get("seeds", ()))
    return set(REFERENCE_SEEDS)


def regions_of(name, region_masks, ref):
    if region_masks is None:
        regions = {"whole": np.ones(ref.shape[:2], bool)}
        calm = metrics.without_highlights(ref)
        if not calm.all():  # the HDRI's sun on the glossy sphere
            regions["no highlights"] = calm
        return regions
    regions = {"non-light": region_masks.all}
    if region_masks.caustic.any():
        regions["caustic"] = region_masks.caustic
    return regions


def headline(rows) -> str:
    variant = any(r.get("variant_settings") is not None for r in rows)
    seeded = any(r.get("seed") is not None for r in rows)
    lines = ["| scene, region | seconds |" + (" seed |" if seeded else "") + " Cycles | Cycles denoised | ours | ours denoised | ours/Cycles denoised |"
             + (" variant | variant denoised | variant/Cycles denoised |" if variant else ""),
             "|---|---|---|---|---|---|---|" + ("---|" if seeded else "") + ("---|---|---|" if variant else "")]
    for r in rows:
        for region in r["regions"]:
            e = r["rmse"][region]
            ratio = e["ours_denoised"] / e["cycles_denoised"] if e["cycles_denoised"] > 0 else float("nan")
            seed = f" {r['seed']} |" if seeded else ""
            line = (f"| {r['scene']}, {region} | {r['seconds']:g} |{seed} {e['cycles_raw']:.3g} | "
                    f"{e['cycles_denoised']:.3g} | {e['ours_raw']:.3g} | {e['ours_denoised']:.3g} | {ratio:.2f} |")
            if variant:
                ratio = e["variant_denoised"] / e["cycles_denoised"] if e["cycles_denoised"] > 0 else float("nan")
                line += f" {e['variant_raw']:.3g} | {e['variant_denoised']:.3g} | {ratio:.2f} |"
            lines.append(line)
    return "\n".join(lines) + "\n"


COLUMNS = ("cycles_raw", "cycles_denoised", "ours_raw", "ours_denoised", "variant_raw", "variant_denoised")


def over_seeds(rows) -> str:
    """Per scene, budget and region, over the seeds' rows: each column's mean RMSE, and ours (and the
    variant) over Cycles' denoised as the ratio of the means, with the seeds' own ratios' range."""
    groups = {}
    for r in rows:
        for region in r["regions"]:
            groups.setdefault((r["scene"], region, r["seconds"]), []).append(r["rmse"][region])
    columns = [c for c in COLUMNS if c in next(iter(groups.values()))[0]]
    lines = ["| scene, region | seconds | seeds | " + " | ".join(c.replace("_", " ") for c in columns)
             + " | ours/Cycles denoised (range)" + (" | variant/Cycles denoised (range)" if "variant_denoised" in columns
                                                   else "") + " |",
             "|---|---|---|" + "---|" * len(columns) + "---|" + ("---|" if "variant_denoised" in columns else "")]
    for (scene, region, seconds), runs in groups.items():
        means = {c: float(np.mean([e[c] for e in runs])) for c in columns}
        cells = [f"{means[c]:.3g}" for c in columns]
        for which in ("ours", "variant"):
            if f"{which}_denoised" not in columns:
                continue
            ratios = [e[f"{which}_denoised"] / e["cycles_denoised"] for e in runs]
            cells.append(f"{means[f'{which}_denoised'] / means['cycles_denoised']:.2f} "
                         f"({min(ratios):.2f}-{max(ratios):.2f})")
        lines.append(f"| {scene}, {region} | {seconds:g} | {len(runs)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot(rows, out):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    for name in dict.fromkeys(r["scene"] for r in rows):
        mine = [r for r in rows if r["scene"] == name]
        regions = mine[0]["regions"]
        fig, axes = plt.subplots(1, len(regions), figsize=(5 * len(regions), 4), squeeze=False)
        for ax, region in zip(axes[0], regions):
            keys = (("cycles_raw", "C1--"), ("cycles_denoised", "C1-"), ("ours_raw", "C0--"),
                    ("ours_denoised", "C0-"), ("variant_raw", "C2--"), ("variant_denoised", "C2-"))
            for key, style in ((k, st) for k, st in keys if k in mine[0]["rmse"][region]):
                ax.loglog([r["seconds"] for r in mine], [r["rmse"][region][key] for r in mine], style, marker="o",
                          label=key.replace("_", " "))
            ax.set_title(f"{name}, {region}")
            ax.set_xlabel("wall seconds (time limit)")
            ax.set_ylabel("RMSE")
            ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / f"error_vs_time_{name}.png", dpi=90)
        plt.close(fig)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", nargs="+", choices=ALL_SCENES, default=list(SCENES))
    p.add_argument("--seconds", nargs="+", type=float, default=[5.0, 20.0, 60.0])
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--reference-samples", type=int, default=2048)
    p.add_argument("--out", type=Path, default=Path("out/denoised"))
    p.add_argument("--ours", nargs="*", default=[], metavar="SETTING=VALUE",
                   help="scene.adaptive_ppm settings of our renders other than the defaults (a sweep)")
    p.add_argument("--variant", nargs="*", default=None, metavar="SETTING=VALUE",
                   help="also render ours with these settings (beside --ours), in the same run: the 'variant' "
                        "columns (e.g. indirect_light=FINAL_GATHER)")
    p.add_argument("--seeds", nargs="+", type=int, default=None,
                   help="render every budget once per seed (both engines' seed), and print the mean over them")
    p.add_argument("--skip-cycles", action="store_true",
                   help="our renders only (a sweep of our settings; the Cycles columns are then NaN)")
    a = p.parse_args(argv)
    for name in a.scenes if a.seeds else ():
        clash = set(a.seeds) & reference_seeds(name, a.size)
        if clash:
            p.error(f"--seeds: {sorted(clash)} rendered the reference of {name}: pick others")
    a.out.mkdir(parents=True, exist_ok=True)
    print(f"load average before: {load_average()} ({os.cpu_count()} cores)", flush=True)
    rows = []
    for name in a.scenes:
        ref, ref_var = reference_of(name, a.size, a.reference_samples, a.out)
        for seconds, seed in ((seconds, seed) for seconds in a.seconds for seed in (a.seeds or [None])):
            row = {"scene": name, "seconds": seconds, "rmse": {}, "load_average": load_average(), "ours_settings": a.ours,
                   "variant_settings": a.variant, "seed": seed}
            images = {}
            overrides = [item.split("=", 1) for item in a.ours]
            engines = ENGINES + (("variant",) if a.variant is not None else ())
            for which in engines:
                scene, region_masks = build(name, a.size)
                path = a.out / (f"{name}_{seconds:g}s_{which}.exr" if seed is None
                                else f"{name}_{seconds:g}s_seed{seed}_{which}.exr")
                if which == "cycles" and a.skip_cycles:
                    images[which] = (np.full_like(ref, np.nan), np.full_like(ref, np.nan))
                    row["cycles_wall"] = float("nan")
                    continue
                if which == "cycles":
                    raw, denoised, wall, extra = cycles(scene, path, seconds, seed)
                elif which == "variant":
                    raw, denoised, wall, extra = ours(scene, path, seconds,
                                                      overrides + [item.split("=", 1) for item in a.variant], seed)
                else:
                    raw, denoised, wall, extra = ours(scene, path, seconds, overrides, seed)
                images[which] = (raw, denoised)
                row[f"{which}_wall"] = wall
                row.update({f"{which}_{k}": v for k, v in extra.items()})
            regions = regions_of(name, region_masks, ref)
            row["regions"] = list(regions)
            for region, mask in regions.items():
                row["rmse"][region] = {f"{which}_{kind}": metrics.rmse_net(images[which][i], ref, ref_var, mask)
                                       for which in engines for i, kind in enumerate(("raw", "denoised"))}
            rows.append(row)
            errors = "; ".join(f"{region}: " + ", ".join(f"{k} {v:.3g}" for k, v in e.items())
                               for region, e in row["rmse"].items())
            variant = (f", variant {row['variant_wall']:.1f} s ({row.get('variant_passes')} passes)"
                       if a.variant is not None else "")
            seeded = f" seed {seed}" if seed is not None else ""
            print(f"{name} {seconds:g} s{seeded}: Cycles {row['cycles_wall']:.1f} s wall, ours {row['ours_wall']:.1f} s "
                  f"({row.get('ours_passes')} passes, denoise {row.get('ours_denoise_seconds', 0):.2f} s){variant}; "
                  f"{errors} "
                  f"(load {load_average()})", flush=True)
    print(f"load average after: {load_average()}")
    (a.out / "summary.json").write_text(json.dumps(rows, indent=1))
    table = headline(rows) + ("\nOver the seeds:\n\n" + over_seeds(rows) if a.seeds else "")
    (a.out / "headline.md").write_text(table)
    if not a.seeds:  # the plots are of error against time, one run a budget
        plot(rows, a.out)
    print(table)


if __name__ == "__main__":
    main()
