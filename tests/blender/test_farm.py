"""If this fails, frames or a split still rendered on a Dask cluster (`python -m adaptive_ppm_addon
farm`, a real LocalCluster of worker processes) are missing, differ from a local `render` of the
same frame, are lost when a worker dies, or a bad frame is not reported."""
import json
import os
import signal
import subprocess
import sys

import bpy
import numpy as np
import pytest

from conftest import ROOT, read_exr, rgba, scenes

pytest.importorskip("distributed")

from adaptive_ppm_addon import builtin_scene, farm, still_merge  # noqa: E402

FRAMES = (1, 4)
QUICK = ["--passes", "2", "--photons", "4000", "--seed", "3", "--resolution", "24x24"]
TWO_WORKERS = ["--local-workers", "2"]
BLOCK_X = {1: -0.45, 4: 0.45}  # the moving object: the block slides along x from frame 1 to 4


def _environment():
    environment = dict(os.environ)
    environment["PYTHONPATH"] = str(ROOT) + os.pathsep + environment.get("PYTHONPATH", "")
    return environment


def _farm(*arguments, timeout=600):
    """The farm command on a LocalCluster of two worker processes."""
    return subprocess.run([sys.executable, "-m", "adaptive_ppm_addon", "farm", *TWO_WORKERS, *map(str, arguments)],
                          env=_environment(), capture_output=True, text=True, timeout=timeout)


def _save_animated_cornell_box(path, bad_frame=None, diffuse=False):
    """The built-in Cornell box, 24x24, its block keyframed to move; bad_frame: the camera's z
    is NaN on that frame only (constant keyframes); diffuse: its glass sphere made Lambertian."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if not getattr(bpy.types.Scene, "adaptive_ppm", None):
        import adaptive_ppm_addon
        adaptive_ppm_addon.register()
    spec = scenes.cornell_box()
    scene = builtin_scene.build_scene(scenes.diffuse_variant(spec) if diffuse else spec, bpy.context.scene)
    scene.render.resolution_x = scene.render.resolution_y = 24
    scene.render.resolution_percentage = 100
    scene.frame_start, scene.frame_end = FRAMES
    block = scene.objects["block"]
    for frame, x in BLOCK_X.items():
        block.location.x = x
        block.keyframe_insert("location", index=0, frame=frame)
    if bad_frame is not None:
        camera = scene.objects["camera"]
        z = camera.location.z
        for frame, value in ((bad_frame - 1, z), (bad_frame, float("nan")), (bad_frame + 1, z)):
            camera.location.z = value
            camera.keyframe_insert("location", index=2, frame=frame)
        _constant_interpolation(camera)
    scene.frame_set(FRAMES[0])
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return path


def _constant_interpolation(obj):
    """Every keyframe of the object CONSTANT (bpy 5.0 keeps F-curves in action layers/channelbags)."""
    action = obj.animation_data.action
    curves = list(getattr(action, "fcurves", []) or [])
    for layer in getattr(action, "layers", []):
        for strip in layer.strips:
            for bag in strip.channelbags:
                curves += list(bag.fcurves)
    for curve in curves:
        for point in curve.keyframe_points:
            point.interpolation = 'CONSTANT'


def _block_mask(blend, shape):
    """Pixels covered by the block at any of the frames (its projected bounding box, one pixel wider)."""
    from bpy_extras.object_utils import world_to_camera_view
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    scene = bpy.context.scene
    block = scene.objects["block"]
    height, width = shape
    mask = np.zeros(shape, dtype=bool)
    for frame in range(FRAMES[0], FRAMES[1] + 1):
        scene.frame_set(frame)
        points = [world_to_camera_view(scene, scene.camera, block.matrix_world @ v.co) for v in block.data.vertices]
        columns = [p.x * width for p in points]
        rows = [(1.0 - p.y) * height for p in points]
        mask[max(int(min(rows)) - 1, 0):int(max(rows)) + 2, max(int(min(columns)) - 1, 0):int(max(columns)) + 2] = True
    return mask


@pytest.fixture(scope="module")
def animation(tmp_path_factory):
    """The animated .blend and its frames rendered locally by `render --frames`."""
    folder = tmp_path_factory.mktemp("farm")
    blend = _save_animated_cornell_box(folder / "animated.blend")
    local = subprocess.run([sys.executable, "-m", "adaptive_ppm_addon", "render", str(blend), "--frames",
                            f"{FRAMES[0]}-{FRAMES[1]}", "-o", str(folder / "local" / "frame_####.exr"), *QUICK],
                           env=_environment(), capture_output=True, text=True, timeout=600)
    assert local.returncode == 0, local.stdout + local.stderr
    frames = {frame: rgba(read_exr(folder / "local" / f"frame_{frame:04d}.exr"))
              for frame in range(FRAMES[0], FRAMES[1] + 1)}
    return blend, frames, folder


def _assert_same_as_local(output_folder, local_frames):
    for frame, expected in local_frames.items():
        output = output_folder / f"frame_{frame:04d}.exr"
        assert output.is_file() and output.with_suffix(".png").is_file(), f"frame {frame} is missing"
        image = rgba(read_exr(output))
        assert image.tobytes() == expected.tobytes(), f"frame {frame} differs from the local render"
    assert not list(output_folder.glob(".*partial*")), "a temporary file was left behind"


def test_frames_on_two_workers_match_local_render_and_a_rerun_skips_them(animation):
    blend, local_frames, folder = animation
    out = folder / "farm"
    run = _farm(blend, "--frames", f"{FRAMES[0]}-{FRAMES[1]}", "-o", out / "frame_####.exr", *QUICK)
    assert run.returncode == 0, run.stdout + run.stderr
    assert f"{FRAMES[1]}/{FRAMES[1]} frames" in run.stdout, "the progress bar counts the frames"
    assert "dashboard" in run.stdout
    _assert_same_as_local(out, local_frames)
    reported = {int(line.split("frame ")[1].split(":")[0]): line.split("sha256 ")[1].rstrip(")")
                for line in run.stdout.splitlines() if "sha256" in line}
    for frame in local_frames:
        assert farm.sha256(out / f"frame_{frame:04d}.exr").startswith(reported[frame])

    # The frames differ where the block moved, by more than they differ elsewhere (noise, light).
    first, last = local_frames[FRAMES[0]][..., :3], local_frames[FRAMES[1]][..., :3]
    change = np.abs(first - last).sum(axis=-1)
    mask = _block_mask(blend, change.shape)
    assert 0 < mask.mean() < 0.6
    assert change[mask].mean() > 3 * change[~mask].mean(), (change[mask].mean(), change[~mask].mean())

    modified = {path: path.stat().st_mtime_ns for path in out.iterdir()}
    again = _farm(blend, "--frames", f"{FRAMES[0]}-{FRAMES[1]}", "-o", out / "frame_####.exr", *QUICK)
    assert again.returncode == 0, again.stdout + again.stderr
    assert f"skipped {len(local_frames)} frame(s)" in again.stdout
    assert {path: path.stat().st_mtime_ns for path in out.iterdir()} == modified, "a rerun rewrote outputs"


def test_a_worker_killed_mid_frame_loses_nothing(animation):
    blend, local_frames, folder = animation
    out = folder / "killed"
    command = [sys.executable, "-m", "adaptive_ppm_addon", "farm", *TWO_WORKERS, str(blend),
               "--frames", f"{FRAMES[0]}-{FRAMES[1]}", "-o", str(out / "frame_####.exr"), *QUICK]
    process = subprocess.Popen(command, env=_environment(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True)
    lines, killed = [], None
    try:
        for line in process.stdout:
            lines.append(line)
            if killed is None and "rendering on" in line:
                # The worker has just started this frame's render process: kill it, and with it the render.
                killed = (int(line.split("frame ")[1].split(":")[0]), int(line.rsplit("pid ", 1)[1].rstrip(")\n")))
                os.kill(killed[1], signal.SIGKILL)
        process.wait(timeout=600)
    finally:
        if process.poll() is None:
            process.kill()
    said = "".join(lines)
    assert process.returncode == 0, said
    frame, pid = killed
    started = [line for line in lines if f"frame {frame}: rendering on" in line]
    assert len(started) == 2 and f"pid {pid})" not in started[1], f"frame {frame} was not retried elsewhere:\n{said}"
    _assert_same_as_local(out, local_frames)


def test_a_bad_frame_ends_the_job_with_its_number_and_the_engine_message(tmp_path):
    blend = _save_animated_cornell_box(tmp_path / "bad.blend", bad_frame=3)
    run = _farm(blend, "--frames", "1-4", "-o", tmp_path / "out" / "frame_####.exr", *QUICK)
    assert run.returncode == 1, run.stdout + run.stderr
    message = run.stderr.strip().splitlines()[-1]
    assert message.startswith("adaptive_ppm: frame 3: ") and "not finite" in message, run.stdout + run.stderr
    assert run.stdout.count("frame 3: rendering on") == 1, "a bad frame is not retried"
    assert not (tmp_path / "out" / "frame_0003.exr").exists()


def test_any_error_of_a_frame_task_is_one_line_with_the_frame(animation, tmp_path):
    # A folder where frame 4's PNG goes: its rename into place fails in the worker (an OSError,
    # not the engine's FrameFailed), which must end the job like any other bad frame.
    blend, _, _ = animation
    out = tmp_path / "out"
    (out / "frame_0004.png").mkdir(parents=True)
    run = _farm(blend, "--frames", "4-4", "-o", out / "frame_####.exr", *QUICK)
    assert run.returncode == 1, run.stdout + run.stderr
    assert "Traceback" not in run.stdout + run.stderr, run.stdout + run.stderr
    message = run.stderr.strip().splitlines()[-1]
    assert message.startswith("adaptive_ppm: frame 4: IsADirectoryError: ") and "frame_0004.png" in message, \
        run.stdout + run.stderr
    assert not (out / "frame_0004.exr").exists()
    assert not list(out.glob(".*partial*")), "the task's temporary files were left behind"


def test_still_split_merge_noise_falls_by_the_part_count(tmp_path):
    """Two split stills of K parts each (seeds 10.. and 20..): the spread of the 2K parts gives
    one part's noise variance, the difference of the two merges the merged noise variance.
    Their ratio is K (independent parts, equal photon weights), within a tolerance from the
    spread of that ratio over blocks of pixels. The diffuse box: seen through the glass sphere,
    the light makes single-pixel outliers whose variance estimates from 8 samples are too rough."""
    k = 4
    blend = _save_animated_cornell_box(tmp_path / "still.blend", diffuse=True)
    options = ["--frame", "1", "--passes", "2", "--photons", "4000", "--resolution", "32x32", "--no-png"]
    merged, parts = [], []
    for seed in (10, 20):
        output = tmp_path / f"still_{seed}.exr"
        run = _farm(blend, "--still-split", k, "-o", output, "--seed", seed, *options)
        assert run.returncode == 0, run.stdout + run.stderr
        spec, pixels = still_merge.read_rgba(output)
        assert spec.get_string_attribute("adaptive_ppm:seeds") == ",".join(str(seed + i) for i in range(k))
        stats = json.loads(spec.get_string_attribute("adaptive_ppm:stats"))
        assert stats["photons_emitted"] == k * 2 * 4000 and stats["passes"] == k * 2
        part_images = [still_merge.read_rgba(path)[1] for path in still_merge.part_paths(output, k)]
        # The merge is the photon-weighted mean of the parts (here equal weights).
        np.testing.assert_allclose(pixels, np.mean(np.asarray(part_images, dtype=np.float64), axis=0),
                                   rtol=1e-6, atol=1e-7)
        merged.append(pixels[..., :3].astype(np.float64))
        parts += [image[..., :3].astype(np.float64) for image in part_images]
    part_variance = np.var(np.asarray(parts), axis=0, ddof=1).sum(axis=-1)          # per pixel
    merged_variance = (0.5 * (merged[0] - merged[1]) ** 2).sum(axis=-1)
    # Blocks of 4x4 pixels: the ratio of block means, and its spread over the blocks.
    blocks = lambda image: image.reshape(8, 4, 8, 4).mean(axis=(1, 3)).ravel()  # noqa: E731
    part_blocks, merged_blocks = blocks(part_variance), blocks(merged_variance)
    lit = (part_blocks > 0) & (merged_blocks > 0)
    ratio = part_blocks[lit].sum() / merged_blocks[lit].sum()
    log_ratios = np.log(part_blocks[lit] / merged_blocks[lit])
    tolerance = 4 * log_ratios.std(ddof=1) / np.sqrt(lit.sum())
    assert abs(np.log(ratio) - np.log(k)) < tolerance, (ratio, np.exp(tolerance))
    assert np.exp(tolerance) < 2, "too noisy an estimate to tell K from 1"


def test_the_merged_stills_png_is_the_exr_through_the_view_transform(empty_file, tmp_path):
    # The PNG beside a merged still is written by the `render` command's own function.
    import OpenImageIO as oiio
    linear = np.zeros((4, 8, 4), np.float32)
    linear[..., :3] = np.linspace(0.0, 1.0, 8, dtype=np.float32)[None, :, None]
    linear[..., 3] = 1.0
    exr, png = tmp_path / "merged.exr", tmp_path / "merged.png"
    out = oiio.ImageOutput.create(str(exr))
    assert out.open(str(exr), oiio.ImageSpec(8, 4, 4, oiio.FLOAT)) and out.write_image(linear)
    out.close()
    empty_file.view_settings.view_transform = 'Standard'
    empty_file.render.dither_intensity = 0.0
    empty_file.render.image_settings.file_format = 'OPEN_EXR'
    still_merge.save_display_png(exr, png, empty_file)
    shown = oiio.ImageBuf(str(png)).get_pixels(oiio.UINT8)
    srgb = np.where(linear[..., :3] <= 0.0031308, 12.92 * linear[..., :3],
                    1.055 * linear[..., :3] ** (1 / 2.4) - 0.055)
    assert np.abs(shown[..., :3].astype(int) - np.round(255 * srgb)).max() <= 1
    assert empty_file.render.image_settings.file_format == 'OPEN_EXR', "the scene's output format was not restored"
    assert str(exr) not in [image.filepath for image in bpy.data.images], "the loaded EXR was not removed"
    assert not list(tmp_path.glob(".*partial*")), "a temporary file was left behind"


def test_the_add_on_and_the_render_command_do_not_import_dask():
    check = ("import sys, bpy, adaptive_ppm_addon, adaptive_ppm_addon.headless, adaptive_ppm_addon.farm\n"
             "adaptive_ppm_addon.register()\n"
             "loaded = sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed'))\n"
             "assert not loaded, loaded\n")
    run = subprocess.run([sys.executable, "-c", check], env=_environment(), capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
