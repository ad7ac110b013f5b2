"""If this fails, frames rendered on a Dask cluster (`python -m adaptive_ppm_addon
farm`, a real LocalCluster of worker processes) are missing, differ from a local `render` of the
same frame, are lost when a worker dies, or a bad frame is not reported."""
import importlib.util
import os
import signal
import subprocess
import sys

import bpy
import numpy as np
import pytest

from conftest import ROOT, read_exr, rgba, scenes

pytest.importorskip("distributed")

from adaptive_ppm_addon import builtin_scene  # noqa: E402
from adaptive_ppm_addon.cli import farm, output_files  # noqa: E402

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
    if importlib.util.find_spec("bokeh") is None:
        assert "the Dask dashboard is off: bokeh is not installed" in run.stdout, run.stdout
        assert "Dask dashboard at" not in run.stdout, "a dashboard link without the dashboard"
    else:
        assert "Dask dashboard at http" in run.stdout, run.stdout
    _assert_same_as_local(out, local_frames)
    reported = {int(line.split("frame ")[1].split(":")[0]): line.split("sha256 ")[1].rstrip(")")
                for line in run.stdout.splitlines() if "sha256" in line}
    for frame in local_frames:
        assert output_files.sha256(out / f"frame_{frame:04d}.exr").startswith(reported[frame])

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


# A cluster started apart from the farm, as a user's would be: it prints its scheduler's address
# and its workers' pids, and runs until its standard input closes.
CLUSTER_SCRIPT = """
import os, sys
from distributed import Client, LocalCluster
cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                       dashboard_address=None, memory_limit=0)
client = Client(cluster)
print(cluster.scheduler_address, *client.run(os.getpid).values(), flush=True)
sys.stdin.read()
client.close()
cluster.close()
"""


def test_frames_on_a_running_scheduler_render_on_its_workers_and_overwrite_renders_them_again(animation):
    blend, local_frames, folder = animation
    cluster = subprocess.Popen([sys.executable, "-c", CLUSTER_SCRIPT], env=_environment(), stdin=subprocess.PIPE,
                               stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        address, *worker_pids = cluster.stdout.readline().split()
        assert address.startswith("tcp://127.0.0.1:"), address
        out = folder / "scheduler"
        arguments = ["--frames", f"{FRAMES[0]}-{FRAMES[1]}", "-o", out / "frame_####.exr", *QUICK]
        runs = []
        for extra in ([], ["--overwrite"]):
            run = subprocess.run([sys.executable, "-m", "adaptive_ppm_addon", "farm", str(blend), "--scheduler",
                                  address, *map(str, arguments), *extra], env=_environment(),
                                 capture_output=True, text=True, timeout=600)
            assert run.returncode == 0, run.stdout + run.stderr
            runs.append(run.stdout)
            _assert_same_as_local(out, local_frames)
            rendered_by = {line.rsplit("pid ", 1)[1].rstrip(")") for line in run.stdout.splitlines()
                           if "rendering on" in line}
            assert rendered_by == set(worker_pids), f"not rendered by the given cluster's worker:\n{run.stdout}"
        assert "skipped" not in runs[1] and f"{len(local_frames)} frame(s) rendered" in runs[1], \
            "--overwrite renders frames whose outputs exist"
    finally:
        cluster.stdin.close()
        try:
            cluster.wait(timeout=60)
        except subprocess.TimeoutExpired:
            cluster.kill()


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


def test_the_add_on_and_the_render_command_do_not_import_dask():
    check = ("import sys, bpy, adaptive_ppm_addon, adaptive_ppm_addon.cli.headless, adaptive_ppm_addon.cli.farm\n"
             "adaptive_ppm_addon.register()\n"
             "loaded = sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed'))\n"
             "assert not loaded, loaded\n")
    run = subprocess.run([sys.executable, "-c", check], env=_environment(), capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
