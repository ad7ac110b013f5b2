"""Benchmark of the native engine: `python -m adaptive_ppm_native.bench`.

On the built-in Cornell box with a glass sphere (512x512, 100,000 photons per
pass by default) it prints, all measured in this one run (the machines are
shared and noisy, so only ratios within a run are comparable):
raw Embree incoherent ray rate on the scene against the photon pass's ray
segment rate, photons per second, seconds per stage of a pass, 1 thread
against all threads, adaptive against fixed alpha at equal photons, bytes of
state per pixel, and peak memory after many passes against after 10.
"""
from __future__ import annotations

import argparse
import os
import resource
import time

import numpy as np

import adaptive_ppm_native as native
from adaptive_ppm_native import scenes


def random_rays(scene_spec: scenes.SceneSpec, count: int, rng: np.random.Generator):
    """Incoherent rays: origins uniform in the scene's bounding box, directions uniform on the sphere."""
    positions = scene_spec.mesh_arrays()["positions"]
    lower, upper = positions.min(axis=0), positions.max(axis=0)
    origins = rng.uniform(lower, upper, size=(count, 3)).astype(np.float32)
    directions = rng.normal(size=(count, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    return origins, directions.astype(np.float32)


def embree_ray_rate(scene, origins, directions) -> float:
    """Rays per second of Scene.intersect (one thread, closest hit), best of 3."""
    best = np.inf
    for _ in range(3):
        start = time.perf_counter()
        scene.intersect(origins, directions)
        best = min(best, time.perf_counter() - start)
    return len(origins) / best


def timed_passes(scene, camera, passes: int, **settings) -> native.Renderer:
    renderer = native.Renderer(scene, camera, native.Settings(**settings))
    for _ in range(passes):
        renderer.run_pass()
    return renderer


def peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def current_rss_mib() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def clamp_study(spec: scenes.SceneSpec) -> None:
    """Speckles against the adaptive alpha clamp (the defaults' reason): pixels
    whose radius collapsed, dark outliers against their 3x3 median, and the
    relative noise of a flat back-wall patch, at 128x128, 25k photons, 40 passes,
    with the default alpha rule and direct light."""
    from numpy.lib.stride_tricks import sliding_window_view

    width = 128
    scene, camera = spec.native_scene(), spec.native_camera(width, width)
    d = native.Settings()
    print(f"alpha clamp study: beta {d.beta:g}, gradient_scale {d.gradient_scale}, direct_light {d.direct_light}")
    for alpha_min, alpha_max in ((0.05, 0.95), (0.2, 0.95), (0.3, 0.95), (0.4, 0.95), (0.5, 0.95), (0.8, 0.95)):
        renderer = timed_passes(scene, camera, 40, photons_per_pass=25_000, alpha_min=alpha_min,
                                alpha_max=alpha_max)  # the default alpha rule (beta, gradient scale)
        radius = np.zeros((width, width), np.float32)
        image = np.zeros((width, width, 4), np.float32)
        renderer.radius(radius)
        renderer.image(image)
        lit = radius[radius > 0]
        luminance = image[..., :3].mean(axis=-1)
        neighbourhood = sliding_window_view(np.pad(luminance, 1, mode="edge"), (3, 3)).reshape(width, width, 9)
        speckles = luminance < 0.3 * np.median(neighbourhood, axis=-1)
        patch = image[40:60, 55:75, 1]
        print(f"alpha in [{alpha_min}, {alpha_max}]: radius < 0.2 median {100 * (lit < 0.2 * np.median(lit)).mean():5.2f}%"
              f"  dark speckles {100 * speckles.mean():5.2f}%  back-wall relative std {patch.std() / patch.mean():.3f}")


def material_study(spec: scenes.SceneSpec, camera, args) -> None:
    """Seconds per pass of the Cornell box made all diffuse, against the same box with the materials of
    ordinary scenes, interleaved so that load changes hit both: glossy (the white walls and block Glossy of
    roughness 0.5, the sphere Glossy 0.1: visible points on the walls, camera paths continuing through the
    sphere), Blender's default Principled BSDF on every wall and the block (a specular of roughness 0.5
    layered over the diffuse base: the gather evaluates both lobes per photon), and the sphere of rough
    glass (roughness 0.3)."""
    arrays = spec.native_scene_arrays()
    names = [m.name for m in spec.materials]
    diffuse_materials = arrays["materials"].copy()
    diffuse_materials["kind"] = native.DIFFUSE
    diffuse = dict(arrays, materials=diffuse_materials)
    glossy_materials = diffuse_materials.copy()
    for name, r in (("white", 0.5), ("glass", 0.1)):
        glossy_materials[names.index(name)]["kind"] = native.GLOSSY
        glossy_materials[names.index(name)]["roughness"] = r
    glossy = dict(arrays, materials=glossy_materials)
    rows = []
    for index, m in enumerate(spec.materials):
        if m.kind == "GLASS":
            rows.append(dict(material=index, kind=native.LOBE_GLASS, color=m.color, tint=m.color, ior=m.ior,
                             roughness=0.3))
        else:
            rows += [dict(material=index, kind=native.LOBE_SPECULAR, color=(0.04,) * 3, ior=1.5, roughness=0.5),
                     dict(material=index, kind=native.LOBE_DIFFUSE, color=m.color, layer=len(rows))]
    principled = dict(arrays, lobes=native.records("lobe", rows))
    variants = {"diffuse": diffuse, "glossy": glossy, "default Principled, rough glass": principled}
    seconds = {name: 0.0 for name in variants}
    stages = {name: {} for name in variants}
    passes = 0
    for _ in range(2):
        for name, scene_arrays in variants.items():
            stats = timed_passes(native.Scene(**scene_arrays), camera, args.passes,
                                 photons_per_pass=args.photons).stats()
            seconds[name] += stats["seconds"]["total"]
            for k, v in stats["seconds"].items():
                stages[name][k] = stages[name].get(k, 0.0) + v
        passes += args.passes
    for name in variants:
        print(f"{name + ' Cornell box, seconds per pass:':42}{seconds[name] / passes:8.3f}   by stage: " +
              ", ".join(f"{k} {v / passes:.3f}" for k, v in stages[name].items() if k != "total"))
    for name in list(variants)[1:]:
        print(f"{name} / diffuse Cornell box, time per pass: {seconds[name] / seconds['diffuse']:5.2f}")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--resolution", type=int, default=512, help="square image size (512)")
    parser.add_argument("--photons", type=int, default=100_000, help="photons per pass (100000)")
    parser.add_argument("--passes", type=int, default=5, help="passes per timed configuration (5)")
    parser.add_argument("--memory-passes", type=int, default=1000,
                        help="passes of the memory check (1000; at 1/4 resolution and 1/10 photons)")
    parser.add_argument("--quick", action="store_true", help="small sizes, for a smoke run")
    parser.add_argument("--clamps", action="store_true", help="only the alpha clamp study (speckles)")
    args = parser.parse_args(argv)
    if args.clamps:
        clamp_study(scenes.cornell_box(glass_sphere=True, block=True))
        return
    if args.quick:
        args.resolution, args.photons, args.passes, args.memory_passes = 128, 20_000, 2, 50

    spec = scenes.cornell_box(glass_sphere=True, block=True)
    scene = spec.native_scene()
    camera = spec.native_camera(args.resolution, args.resolution)
    cores = os.cpu_count() or 1
    print(f"Cornell box with glass sphere: {scene.triangle_count} triangles, {args.resolution}x{args.resolution}, "
          f"{args.photons} photons per pass, {cores} cores")
    # Thread scaling means little when other processes hold the cores: say how busy the machine was.
    print("load average before: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))

    # Ray rates, one thread both: the photon pass against raw Embree.
    origins, directions = random_rays(spec, 1_000_000 if not args.quick else 200_000, np.random.default_rng(1))
    raw_rate = embree_ray_rate(scene, origins, directions)
    one = timed_passes(scene, camera, args.passes, photons_per_pass=args.photons, threads=1)
    s1 = one.stats()
    segment_rate = s1["photon_segments"] / s1["seconds"]["photons"]
    print(f"raw Embree incoherent rays (1 thread):    {raw_rate / 1e6:8.2f} Mrays/s")
    print(f"photon pass ray segments (1 thread):      {segment_rate / 1e6:8.2f} Msegments/s"
          f"   ratio {segment_rate / raw_rate:.2f} (target >= 0.5)")
    print(f"photons per second (1 thread):            {s1['photons_emitted'] / s1['seconds']['photons'] / 1e6:8.2f} M"
          f"   ({s1['photon_segments'] / s1['photons_emitted']:.2f} segments per photon)")

    every = timed_passes(scene, camera, args.passes, photons_per_pass=args.photons, threads=0)
    sa = every.stats()
    per_pass_1 = s1["seconds"]["total"] / s1["passes"]
    per_pass_all = sa["seconds"]["total"] / sa["passes"]
    print(f"seconds per pass, {cores} threads:              {per_pass_all:8.3f}   by stage: " +
          ", ".join(f"{k} {v / sa['passes']:.3f}" for k, v in sa["seconds"].items() if k != "total"))
    print(f"photons per second ({cores} threads):           "
          f"{sa['photons_emitted'] / sa['seconds']['photons'] / 1e6:8.2f} M")
    print(f"1 thread / {cores} threads, time per pass:       {per_pass_1 / per_pass_all:8.2f}x (target >= 1.7 on 2 cores)")

    # Adaptive against fixed alpha, interleaved so that load changes hit both.
    adaptive_time = fixed_time = 0.0
    for _ in range(2):
        fixed = timed_passes(scene, camera, args.passes, photons_per_pass=args.photons, alpha_mode="FIXED", alpha=2 / 3)
        fixed_time += fixed.stats()["seconds"]["total"]
        adaptive = timed_passes(scene, camera, args.passes, photons_per_pass=args.photons,
                                alpha_mode="ADAPTIVE")  # the default rule
        adaptive_time += adaptive.stats()["seconds"]["total"]
    print(f"adaptive / fixed alpha, time per pass:    {adaptive_time / fixed_time:8.2f}   (paper ~1.3; target <= 1.15)")
    # Sampled direct light against photons only (issue 8), interleaved likewise.
    seconds = {"SAMPLED": 0.0, "PHOTONS": 0.0}
    direct_seconds = 0.0
    passes_run = 0
    for _ in range(2):
        for mode in ("PHOTONS", "SAMPLED"):
            stats = timed_passes(scene, camera, args.passes, photons_per_pass=args.photons,
                                 direct_light=mode).stats()
            seconds[mode] += stats["seconds"]["total"]
            if mode == "SAMPLED":
                direct_seconds += stats["seconds"]["direct"]
                passes_run += stats["passes"]
    print(f"sampled direct light / photons only:      {seconds['SAMPLED'] / seconds['PHOTONS']:8.2f}   (target <= 1.2)"
          f"   seconds per pass: sampled {seconds['SAMPLED'] / passes_run:.3f} (direct step "
          f"{direct_seconds / passes_run:.3f}), photons {seconds['PHOTONS'] / passes_run:.3f}")
    material_study(spec, camera, args)
    print(f"state per pixel:                          {sa['state_bytes_per_pixel']:8d} bytes"
          f"   (all state {sa['state_bytes'] / 2**20:.1f} MiB incl. photon buffers)")

    print("load average after the timings: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))

    # Memory over many passes: no growth after the first few.
    small = args.resolution // 4
    renderer = native.Renderer(scene, spec.native_camera(small, small),
                               native.Settings(photons_per_pass=max(args.photons // 10, 1)))
    for _ in range(10):
        renderer.run_pass()
    after_10 = (peak_rss_mib(), current_rss_mib(), renderer.stats()["state_bytes"])
    for _ in range(args.memory_passes - 10):
        renderer.run_pass()
    after_n = (peak_rss_mib(), current_rss_mib(), renderer.stats()["state_bytes"])
    print(f"memory, {small}x{small}, {max(args.photons // 10, 1)} photons per pass: after 10 passes peak RSS "
          f"{after_10[0]:.1f} MiB, RSS {after_10[1]:.1f} MiB, state {after_10[2]} B; after {args.memory_passes} "
          f"passes peak RSS {after_n[0]:.1f} MiB, RSS {after_n[1]:.1f} MiB, state {after_n[2]} B")


if __name__ == "__main__":
    main()
