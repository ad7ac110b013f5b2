"""The measurement commands of the README and docs/ must run end to end on tiny budgets and write what they promise; a failure means a README command that no longer works."""
import csv
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from measure import beta_response, reference, versus_cycles

ROOT = Path(__file__).resolve().parents[2]


def run_measure(module, *args, timeout=300):
    """`python -m measure.<module> args` in a process of its own, from the repository's root."""
    return subprocess.run([sys.executable, "-m", f"measure.{module}", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout)


def test_beta_response_writes_the_curve(tmp_path):
    beta_response.main(["--size", "16", "--passes", "3", "--photons", "2000", "--scenes", "occluded_plane",
                        "--scales", "RELATIVE", "--out", str(tmp_path)])
    rows = list(csv.DictReader(open(tmp_path / "beta_response.csv")))
    assert len(rows) == len(beta_response.BETAS) * len(beta_response.UNITS)
    assert float(rows[0]["mean_alpha"]) == 0.5  # beta 0, metres
    assert (tmp_path / "beta_response.png").stat().st_size > 0


def test_versus_cycles_runs_ours_and_cycles_at_equal_time(tmp_path):
    refs = tmp_path / "refs"
    reference.main(["--quick", "--dir", str(refs), "--threads", "1", "--scenes", "occluded_plane",
                    "--cycles-only"])  # 32x32, 64 spp
    out = tmp_path / "out"
    versus_cycles.main(["--size", "32", "--photons", "2000", "--passes", "4", "--seeds", "1", "--scenes",
                        "occluded_plane", "--ref-dir", str(refs), "--out", str(out)])
    summary = list(csv.DictReader(open(out / "summary.csv")))
    assert {r["method"] for r in summary} == {"ours SAMPLED", "ours PHOTONS", "Cycles"}
    for r in summary:
        assert math.isfinite(float(r["rmse_all"]))
    cycles = next(r for r in summary if r["method"] == "Cycles")
    assert int(cycles["samples_per_pixel"]) >= 1
    assert "Cycles / ours" in (out / "headline.md").read_text()


def test_the_streaming_benchmark_runs_from_measure():
    # In a process of its own: it sets up a factory-settings Blender file and registers the add-on.
    run = run_measure("streaming", "--seconds", "0.3", "--resolution", "32x24", "--photons", "1000")
    assert run.returncode == 0, run.stdout + run.stderr
    said = [line for line in run.stdout.splitlines() if "photons per pass" in line]
    assert len(said) == 1 and "of the render (target < 5%)" in said[0] and "load average" in said[0], run.stdout


@pytest.mark.skipif(shutil.which("blender") is None, reason="needs Debian's blender (tools/setup installs it)")
def test_the_streaming_benchmark_also_measures_a_blender_binary():
    # Issue 22: Blender 3.4's refresh is measured in the same command, after the bpy module's.
    run = run_measure("streaming", "--seconds", "0.3", "--resolution", "32x24", "--photons", "1000", "--blender",
                      shutil.which("blender"))
    assert run.returncode == 0, run.stdout + run.stderr
    headers = [line.split(":")[0] for line in run.stdout.splitlines() if "streaming at" in line]
    assert len(headers) == 2 and headers[0].startswith("Blender 5.") and headers[1].startswith("Blender 3."), headers
    said = [line for line in run.stdout.splitlines() if "photons per pass" in line]
    assert len(said) == 2 and all("of the render (target < 5%)" in line for line in said), run.stdout


# measure.viewport in a process whose address space is limited to what it uses once imported
# plus 400 MiB: an 8000x6000 region's first (coarse, 2000x1500) renderer needs about 0.9 GB.
LIMITED_VIEWPORT = """
import resource, sys
from measure import viewport
size = next(int(line.split()[1]) * 1024 for line in open("/proc/self/status") if line.startswith("VmSize:"))
resource.setrlimit(resource.RLIMIT_AS, (size + 400 * 2**20, size + 400 * 2**20))
viewport.main(sys.argv[1:])
"""


def test_the_viewport_measurement_reports_a_failed_worker_instead_of_waiting():
    run = subprocess.run([sys.executable, "-c", LIMITED_VIEWPORT, "--seconds", "0.1", "--region", "8000x6000"],
                         cwd=ROOT, capture_output=True, text=True, timeout=300)  # was: waited forever
    assert run.returncode == 1, run.stdout + run.stderr
    assert run.stderr.strip().splitlines()[-1] == "measure.viewport: cornell_box: Adaptive PPM: std::bad_alloc", \
        run.stdout + run.stderr


def test_the_viewport_measurement_runs():
    run = run_measure("viewport", "--seconds", "0.2", "--region", "32x24")
    assert run.returncode == 0, run.stdout + run.stderr
    assert [line.split()[0] for line in run.stdout.splitlines() if "passes/s" in line] == \
        ["cornell_box", "dense_sphere"], run.stdout


def test_cycles_albedo_prints_every_grey_furnace(tmp_path):
    # The README's furnace command for the Glossy BSDF and the rough Diffuse: one line per roughness, grey and
    # view cosine, with Cycles' and the engine's albedo (here at 2 samples: only the white engine column is a
    # number to check, exactly 1 for both energy-preserving models).
    run = run_measure("cycles_albedo", "--samples", "2", "--models", "glossy", "oren_nayar", timeout=900)
    assert run.returncode == 0, run.stderr[-2000:]
    import json
    rows = [json.loads(line) for line in run.stdout.splitlines() if line.startswith("{")]
    assert len(rows) == 2 * 4 * 2 * 3
    assert {r["model"] for r in rows} == {"glossy", "oren_nayar"}
    for r in rows:
        assert {"cycles", "cycles_error", "engine", "engine_error"} <= set(r)
        if r["color"] == 1.0:
            # 5 standard errors plus the compensation table's allowance (test_glossy_bsdf: up to 6e-4).
            assert abs(r["engine"][0] - 1.0) <= 5 * r["engine_error"][0] + 6e-4, r


def test_the_error_estimate_benchmark_runs_from_measure(tmp_path):
    # The default scene at 32x32 with a 16-spp Cycles reference of its own: the calibration at 8 and 12
    # passes, and one threshold stop for each engine; figures recorded, not judged.
    run = run_measure("error_estimate", "--scenes", "default_diffuse", "--size", "32", "--reference-samples",
                      "16", "--passes", "8", "12", "--thresholds", "0.5", "--cap-seconds", "5", "--out",
                      str(tmp_path), timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    import json
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert [row["passes"] for row in summary["calibration"]] == [8, 12]
    assert all(math.isfinite(row["regions"]["lit"]["ratio"]) for row in summary["calibration"])
    (stop,) = summary["stops"]
    assert stop["ours"]["stop_reason"] in ("noise_threshold", "time_limit") and math.isfinite(stop["cycles"]["actual"])
    assert "load average before" in run.stdout and "| default_diffuse | 0.5 |" in (tmp_path / "table.md").read_text()


def test_the_error_estimate_benchmark_takes_a_catalog_reference_from_the_folder_given(tmp_path):
    # No reference of the occluded plane at 32x32 is kept: without --reference-dir the run says where
    # none is and how to make one; with a quick one made into a folder, it measures against that.
    common = ["--scenes", "occluded_plane", "--size", "32", "--passes", "4", "--thresholds"]
    missing = run_measure("error_estimate", *common, "--out", str(tmp_path / "without"))
    assert missing.returncode != 0 and "reference: none of occluded_plane in" in missing.stderr, missing.stderr[-2000:]
    assert "measure.reference --scenes occluded_plane" in missing.stderr
    made = run_measure("reference", "--size", "32", "--quick", "--scenes", "occluded_plane", "--cycles-only",
                       "--no-agreement", "--dir", str(tmp_path / "references"))
    assert made.returncode == 0, made.stderr[-3000:]
    run = run_measure("error_estimate", *common, "--reference-dir", str(tmp_path / "references"),
                      "--out", str(tmp_path / "with"))
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    import json
    (row,) = json.loads((tmp_path / "with" / "summary.json").read_text())["calibration"]
    assert row["passes"] == 4 and math.isfinite(row["regions"]["all"]["ratio"]), row


def test_the_error_estimate_benchmarks_other_parts_run(tmp_path):
    # Part 3 (the spread of passes and blocks against independent seeds) and part 4 (what stopping
    # finished tiles buys), each on the default scene at 16x16 or 32x32.
    base = [sys.executable, "-m", "measure.error_estimate", "--scenes", "default_diffuse", "--out", str(tmp_path)]
    run = subprocess.run(base + ["--seeds", "2", "--only-seeds", "--seed-size", "16", "--seed-passes", "16"],
                         cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    import json
    (spread,) = json.loads((tmp_path / "summary.json").read_text())["seed_spread"]
    assert set(spread["regions"]["all"]) == {"seeds_sd", "engine", "blocks_1", "blocks_4", "blocks_16"}
    run = subprocess.run(base + ["--tile-stop", "--size", "32", "--reference-samples", "16", "--thresholds", "0.5",
                                 "--cap-seconds", "2"], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    (trade,) = json.loads((tmp_path / "tile_stop.json").read_text())
    assert trade["tiles"]["passes"] >= 1 and trade["tiles"]["tiles_total"] == 4
    assert trade["uniform"]["passes"] >= 1 and math.isfinite(trade["tiles"]["actual"])


def test_the_build_comparison_times_both_builds_at_a_resolution():
    # Against itself (the same interpreter as "other"): both builds' times and their ratio are printed.
    run = run_measure("build_compare", "--other", sys.executable, "--scene", "occluded_plane", "--resolution",
                      "24x16", "--photons", "2000", "--passes", "2", "--rounds", "1")
    assert run.returncode == 0, run.stdout + run.stderr
    assert "occluded_plane at 24x16" in run.stdout and "load average before" in run.stdout, run.stdout
    ratio = [line for line in run.stdout.splitlines() if line.startswith("this / other")]
    assert len(ratio) == 1 and float(ratio[0].split(":")[1]) > 0, run.stdout


def test_the_build_comparison_compares_the_builds_images():
    # Against itself the images are the same (a render is deterministic for a seed); at 256x256 the
    # occluded plane has a reference, so each build's error against it is printed too.
    run = run_measure("build_compare", "--other", sys.executable, "--scene", "occluded_plane", "--size", "256",
                      "--photons", "2000", "--passes", "1", "--rounds", "1", "--images")
    assert run.returncode == 0, run.stdout + run.stderr
    assert "RMS difference 0\n" in run.stdout, run.stdout
    errors = [float(line.split("reference")[1].split()[0]) for line in run.stdout.splitlines()
              if "RMSE against the reference" in line]
    assert len(errors) == 2 and errors[0] == errors[1] > 0, run.stdout


def test_the_memory_study_reads_the_resident_memory_of_a_render():
    # The state of 640x480 pixels is resident once a pass has run: at least what the engine counts
    # per pixel, and the engine's own count is printed beside it.
    run = run_measure("state_memory", "--resolution", "640x480", "--passes", "1", "--photons", "2000")
    assert run.returncode == 0, run.stdout + run.stderr
    import adaptive_ppm_native as native
    lines = [line for line in run.stdout.splitlines() if "resident above the loaded scene" in line]
    assert len(lines) == 2, run.stdout  # keeping the error estimate, and without it
    for line, error_estimate in zip(lines, (True, False)):
        made = float(line.split("resident above the loaded scene: ")[1].split(" GiB")[0]) * 2**30
        assert made >= 0.9 * 640 * 480 * native.state_bytes_per_pixel(native.Settings(error_estimate=error_estimate)), run.stdout
    assert "load average before" in run.stdout and "s per pass" in run.stdout, run.stdout


def test_the_cancel_latency_study_cancels_passes_with_and_without_prompt_cancel():
    # Both ways, each of its trials a pass cancelled mid-way; a figure for each, with the load average.
    run = run_measure("cancel_latency", "--resolution", "96x64", "--trials", "2", "--photons", "2000")
    assert run.returncode == 0, run.stdout + run.stderr
    lines = [line for line in run.stdout.splitlines() if "cancel() to return" in line]
    assert [line.split(":")[0] for line in lines] == ["prompt_cancel False", "prompt_cancel True"], run.stdout
    assert all("passes kept" in line and "of 2" in line for line in lines), run.stdout
    assert "load average before" in run.stdout and "load average after" in run.stdout, run.stdout


def test_the_build_comparison_times_blender_s_default_scene_through_each_build_s_own_addon():
    command = [sys.executable, "-m", "measure.build_compare", "--other", sys.executable, "--scene", "default_diffuse",
               "--resolution", "24x16", "--photons", "2000", "--passes", "2", "--rounds", "1"]
    refused = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert refused.returncode != 0 and "needs --other-addon" in refused.stderr, refused.stderr
    run = subprocess.run(command + ["--other-addon", str(ROOT)], cwd=ROOT, capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    ratio = [line for line in run.stdout.splitlines() if line.startswith("this / other")]
    assert len(ratio) == 1 and float(ratio[0].split(":")[1]) > 0, run.stdout


def test_the_float32_study_prints_every_density_and_alpha(capsys):
    from measure import float32_sums
    float32_sums.main(["--passes", "120", "--pixels", "50"])
    lines = capsys.readouterr().out.splitlines()
    rows = [line for line in lines if line.startswith("| ") and line[2].isdigit() and line.count("|") == 8]
    # Two checkpoints (100 and the last) for each density and alpha.
    assert len(rows) == 2 * len(float32_sums.DENSITIES) * len(float32_sums.ALPHAS), rows
    errors = [float(cell.split("/")[0]) for row in rows for cell in row.split("|")[4:5]]
    assert all(0 <= e < 1e-3 for e in errors), rows  # float32 rounding, far below any noise
    gradient_rows = [line for line in lines if line.startswith("| ") and line[2].isdigit() and line.count("|") == 5]
    assert len(gradient_rows) == 2 * len(float32_sums.GRADIENT_NOISES), gradient_rows
    assert all(row.rstrip(" |").endswith("%") for row in gradient_rows), gradient_rows


def test_the_world_map_study_prints_the_noise_and_the_build_times():
    run = run_measure("world_map_noise", "--samples", "20000")
    assert run.returncode == 0, run.stdout + run.stderr
    lines = run.stdout.splitlines()
    skies = [line for line in lines if " sky, map cells " in line]
    assert [line.split()[0] for line in skies] == ["512", "2048", "4096"], run.stdout
    assert all("relative deviation per sample" in line and "ideal texel sampler" in line for line in skies), skies
    assert [line.split()[0] for line in lines if "Scene built in" in line] == ["512", "4096"], run.stdout
    assert "load average before" in run.stdout and "load average after" in run.stdout


def _tiny_user_scene(tmp_path, name):
    """(the process run, its summary row) of measure.user_scenes on one scene, direct light only, at 32x24
    against a 4-spp reference of its own."""
    import json
    run = run_measure("user_scenes", "--scenes", name, "--modes", "direct", "--seconds", "0.5", "--width", "32",
                      "--height", "24", "--reference-samples", "4", "--out", str(tmp_path), timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    (row,) = json.loads((tmp_path / "summary.json").read_text())
    return run, row


def test_the_hdri_user_scene_is_measured_without_its_highlights_too(tmp_path):
    # Each figure printed and recorded.
    run, row = _tiny_user_scene(tmp_path, "hdri")
    for engine in ("cycles", "ours"):
        for figure in ("rmse", "rmse_geometry", "rmse_no_highlights"):
            assert math.isfinite(row[f"{engine}_{figure}"]), row
    (line,) = [line for line in run.stdout.splitlines() if line.startswith("hdri_direct:")]
    assert "without the highlights" in line, line


def test_highlights_are_left_out_with_their_neighbours():
    import numpy as np
    from measure import denoised, metrics
    image = np.full((20, 30, 3), 0.5)
    image[10, 12] = 400.0  # a sun's reflection, one pixel
    calm = metrics.without_highlights(image)
    assert (~calm).sum() == 25 and not calm[8:13, 10:15].any() and calm[7].all()
    assert metrics.without_highlights(np.full((20, 30, 3), 0.5)).all()
    assert list(denoised.regions_of("hdri", None, image)) == ["whole", "no highlights"]
    assert list(denoised.regions_of("default_diffuse", None, np.full((20, 30, 3), 0.5))) == ["whole"]


def test_the_leaves_user_scene_is_measured(tmp_path):
    # Issue 22's foliage: built, rendered by both, recorded.
    run, row = _tiny_user_scene(tmp_path, "leaves")
    assert row["scene"] == "leaves" and math.isfinite(row["ours_rmse"]) and math.isfinite(row["cycles_rmse"]), row
    assert "approximated materials" not in run.stdout + run.stderr  # the cutout is read, not averaged


def test_the_blender_passes_cost_prints_both_times_and_their_ratio(capsys):
    from measure import blender_passes_cost
    blender_passes_cost.main(["--resolution", "48x32", "--photons", "2000", "--rounds", "1"])
    out = capsys.readouterr().out
    for line in ("one render pass:", "every Blender pass, Cryptomatte included:", "passes / one render pass:",
                 "bytes a pixel", "load average after:"):
        assert line in out, out
    # The data passes' 16 channels (1+3+3+1+1+1+3+3) and 3 Cryptomatte layers of 12: 52 float32s a pixel.
    assert "208 bytes a pixel" in out, out


def test_the_shader_programs_command_prints_cost_and_agreement_for_each_material():
    # Issue 21's programs: every lit material compiles, and both figures are printed, on a tiny budget.
    run = run_measure("shader_programs", "--size", "32", "--rounds", "1", "--seeds", "2", "--passes", "2",
                      "--samples", "4", "--photons", "2000", timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    from measure.program_scenes import LIT_MATERIALS
    for material in LIT_MATERIALS:
        assert f"{material}: program compiled True;" in run.stdout, run.stdout
        assert f"{material}: " in run.stdout and "blocks agree" in run.stdout, run.stdout
    assert "load average after:" in run.stdout


def test_the_world_bake_command_prints_the_bake_and_agreement_for_each_world():
    # Issue 21's baked worlds: each world's bake time, its power against a finer bake and the block agreement
    # are printed, on a tiny budget (one sky and the gradient mix).
    run = run_measure("world_bake", "--size", "32", "--seeds", "2", "--passes", "2", "--samples", "4",
                      "--worlds", "preetham 15", "gradient mix", timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    for world in ("preetham 15", "gradient mix"):
        line = next((line for line in run.stdout.splitlines() if line.startswith(f"{world}: bake ")), None)
        assert line is not None and "from 8x the samples" in line and "blocks agree" in line, run.stdout
    assert "load average before:" in run.stdout and "load average after:" in run.stdout


def test_certifying_a_build_against_itself_records_it_as_bitwise_equivalent(tmp_path):
    # The engine reference's provenance gains this build, with the check that admitted it: the same
    # build renders the fixed-alpha probe bitwise alike.
    import shutil

    import adaptive_ppm_native
    from measure import engine, imageio, reference
    source = reference.REFERENCE_DIR / "256"
    for suffix in (".exr", ".var.exr", ".json"):
        shutil.copy(source / f"cornell_box.engine{suffix}", tmp_path / f"cornell_box.engine{suffix}")
    reference.certify_build(Path(adaptive_ppm_native.__file__).parent.parent, tmp_path)
    info = imageio.read_provenance(tmp_path / "cornell_box.engine.exr")
    assert engine.build_id() in info["equivalent_builds"]
    assert "image sha1 equal in both builds: cornell_box " in info["equivalence_check"]


def test_the_prefilter_study_denoises_a_denoised_run_again_as_the_engines_did(tmp_path):
    # A tiny measure.denoised run (it has no test of its own: this runs it end to end), then the
    # prefilter study on its EXRs. Each engine's own denoised image must come out again under the
    # prefilter it was made with (Cycles' final render: Accurate; ours: the add-on's default Fast),
    # or the study's columns are not what the engines do.
    budget = ["--scenes", "default_diffuse", "--seconds", "0.5", "--size", "32", "--reference-samples", "16"]
    run = run_measure("denoised", *budget, "--out", str(tmp_path))
    assert run.returncode == 0, run.stderr[-3000:]
    study = run_measure("denoise_prefilter", "--from", str(tmp_path), *budget)
    assert study.returncode == 0, study.stderr[-3000:]
    lines = [line for line in study.stdout.splitlines() if line.startswith("| ")]
    header = [cell.strip() for cell in lines[0].strip("|").split("|")]
    (row,) = [dict(zip(header, (cell.strip() for cell in line.strip("|").split("|")))) for line in lines[1:]]
    assert row["scene, region"] == "default_diffuse, whole"
    figures = {key: float(value) for key, value in row.items() if key not in ("scene, region", "s")}
    assert all(math.isfinite(value) and value > 0 for value in figures.values()), figures
    # Equal up to OIDN's arithmetic, which differs in the last printed digit between CPUs (CI read
    # 0.001446 against 0.001445): within 1%, where the prefilters differ by 8-30% on this image, and
    # no other prefilter closer, but one that ties with it (None and Accurate may print alike).
    for engine_name, made_with in (("cycles", "ACCURATE"), ("ours", "FAST")):
        own, made = figures[f"{engine_name} own"], figures[f"{engine_name} {made_with}"]
        assert abs(made - own) <= 0.01 * own, (engine_name, figures)
        for mode in ("NONE", "FAST", "ACCURATE"):
            other = figures[f"{engine_name} {mode}"]
            if abs(other - made) > 0.01 * own:  # a prefilter that differs must be farther from "own"
                assert abs(other - own) > abs(made - own), (engine_name, mode, figures)
    # Fast and Accurate differ on any image (None and Accurate can agree to the printed digits).
    assert figures["ours FAST"] != figures["ours ACCURATE"], figures


def test_the_guide_samples_study_prints_both_costs_for_each_scene():
    run = run_measure("guide_samples", "--size", "24", "--rounds", "1", "--scenes", "default_diffuse", "cornell_box")
    assert run.returncode == 0, run.stderr[-3000:]
    lines = [line for line in run.stdout.splitlines() if line.startswith(("default_diffuse:", "cornell_box:"))]
    assert len(lines) == 2 and all("where they vary" in line and "took more" in line for line in lines), run.stdout
    assert "load average after" in run.stdout


def test_the_denoised_comparison_over_seeds_renders_each_seed_and_takes_the_mean(tmp_path):
    # --seeds renders each budget once per seed in both engines (each row records the seed each
    # engine rendered with, read back from Cycles' scene and from the native Settings of ours), and its
    # table over the seeds is each column's mean and ours over Cycles' denoised as the ratio of those
    # means (the range: the seeds' own ratios), computed here again from summary.json. The seeds a
    # scene's reference was rendered with are refused (the user scenes' Cycles 0 and 1, the catalog's own).
    import json

    import numpy as np
    budget = ["--scenes", "default_diffuse", "--seconds", "0.5", "--size", "32", "--reference-samples", "16",
              "--out", str(tmp_path)]
    refused = run_measure("denoised", *budget, "--seeds", "1", "2")
    assert refused.returncode == 2 and "rendered the reference of default_diffuse" in refused.stderr, \
        refused.stderr[-2000:]
    # (at 256, where the catalog has references: refused before anything renders)
    for scene, seed in (("occluded_plane", "2"), ("cornell_box", "101")):  # Cycles' 1, 2; the engine run's 101, 102
        refused = run_measure("denoised", *budget, "--scenes", scene, "--size", "256", "--seeds", seed, "5")
        assert refused.returncode == 2 and f"[{seed}] rendered the reference of {scene}" in refused.stderr, \
            refused.stderr[-2000:]
    run = run_measure("denoised", *budget, "--seeds", "2", "3")
    assert run.returncode == 0, run.stderr[-3000:]
    rows = json.loads((tmp_path / "summary.json").read_text())
    assert [(r["seed"], r["cycles_seed"], r["ours_seed"]) for r in rows] == [(2, 2, 2), (3, 3, 3)]
    assert all((tmp_path / f"default_diffuse_0.5s_seed{seed}_{which}.exr").exists()
               for seed in (2, 3) for which in ("cycles", "ours"))
    over = run.stdout[run.stdout.index("Over the seeds:"):]
    lines = [line for line in over.splitlines() if line.startswith("| ")]
    header = [cell.strip() for cell in lines[0].strip("|").split("|")]
    (line,) = [line for line in lines if line.startswith("| default_diffuse, whole")]
    cells = dict(zip(header, (cell.strip() for cell in line.strip("|").split("|"))))
    errors = [r["rmse"]["whole"] for r in rows]
    mean = {key: np.mean([e[key] for e in errors]) for key in errors[0]}
    ratios = [e["ours_denoised"] / e["cycles_denoised"] for e in errors]
    assert cells["seeds"] == "2"
    for key in ("cycles_raw", "cycles_denoised", "ours_raw", "ours_denoised"):
        assert cells[key.replace("_", " ")] == f"{mean[key]:.3g}", (key, line)
    assert cells["ours/Cycles denoised (range)"] == (f"{mean['ours_denoised'] / mean['cycles_denoised']:.2f} "
                                                     f"({min(ratios):.2f}-{max(ratios):.2f})"), line
