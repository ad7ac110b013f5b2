"""Rendering across machines on Dask distributed: `python -m adaptive_ppm_addon farm ...`.

    python -m adaptive_ppm_addon farm scene.blend --frames 1-100 -o out/frame_####.exr
        [--scheduler tcp://host:8786] [--overwrite] [render options of `render`]
    python -m adaptive_ppm_addon farm scene.blend --still-split 4 -o out/still.exr [options]

Each frame is one Dask task: a worker process opens the .blend with the bpy module and
renders that frame with the `render` command's own code (headless.render_scene), to a
temporary name beside the output, then renames it into place: a file with the final name
is always complete. The task returns the EXR's SHA-256 and the render stats. Without
--scheduler a LocalCluster runs on this machine; with it, the workers of that cluster
render, and the output path must be on storage they all share.

--still-split K renders the current frame (or --frame) as K independent renders with the
seeds seed, seed+1, ..., merges them per pixel weighted by their photon counts (their passes if
none traced photons; still_merge.py) and writes the K seeds and the summed stats into the merged
EXR's metadata.

Faults: Dask reschedules the task of a worker that died (up to the scheduler's
`distributed.scheduler.allowed-failures`, then the job ends with KilledWorker); a frame whose
render fails (the engine's error) raises FrameFailed, which is not retried: the job stops
with the frame number and the engine's message. Any other error of a task (a rename into place
that fails, ...) stops it the same way, in one line naming the frame. A rerun skips frames whose
outputs exist.

Only the standard library is imported at the top: dask and distributed are imported when a
farm runs, so the add-on inside Blender never needs them.
"""
import argparse
import contextlib
import json
import logging
import os
import sys
import tempfile
import threading
import time
import uuid
from pathlib import Path

from . import headless, still_merge
from .output_files import (complete, discard, expected_outputs, frame_path, partial_name, png_beside,
                           remove_partials, sha256, write_json)
from .registered_addon import engine_module, ensure_addon_enabled

# A worker renders one frame at a time, with cores / workers render threads. On the team's
# 2-core machine one worker of two threads was as fast as two of one thread on 4 heavy frames
# (26.4 s against 28.0 s, means of 3 runs at a load average of 9, spread +-5 s: the render
# throughput is the same) and faster on 8 light ones (16.9 s against 19.9 s: one bpy start-up
# instead of two), so the default is one.
LOCAL_WORKERS = 1
LOG_TOPIC = "adaptive_ppm.farm"


class FrameFailed(Exception):
    """A frame could not be rendered (bad scene, unwritable output): not worth a retry."""

    def __init__(self, frame, message):
        super().__init__(frame, message)
        self.frame, self.message = frame, message

    def __str__(self):
        return f"frame {self.frame}: {self.message}"


def _positive(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}")
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected 1 or more, got {value}")
    return value


def add_farm_options(parser):
    headless.add_render_options(parser)
    parser.add_argument("blend", help=".blend file, on storage the workers share")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="a running Dask scheduler (tcp://host:8786); default: a LocalCluster on this machine")
    parser.add_argument("--local-workers", type=_positive, default=LOCAL_WORKERS,
                        help=f"worker processes of the LocalCluster (default {LOCAL_WORKERS}); each renders one "
                             "frame at a time with cores/workers threads unless --threads is given")
    parser.add_argument("--still-split", type=_positive, metavar="K",
                        help="render the frame as K independent renders (seeds seed..seed+K-1) and merge them")
    parser.add_argument("--overwrite", action="store_true", help="render frames whose outputs exist already")
    return parser


# --- in the worker --------------------------------------------------------------------------

@contextlib.contextmanager
def _captured_output():
    """File descriptors 1 and 2 into a temporary file (Blender prints its reports there, not
    through sys.stdout); yields a function returning what was written so far."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as log:
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)
        try:
            yield lambda: (log.flush(), log.seek(0), log.read().decode(errors="replace"))[2]
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])


def _failure_message(engine_stats, log_text):
    """The engine's own message if it reported one, else the last error line that was printed."""
    if engine_stats.get("error"):
        return engine_stats["error"]
    lines = [line.strip() for line in log_text.splitlines() if line.strip()]
    said = [line for line in lines if line.startswith("adaptive_ppm:") or "Error" in line]
    return (said or lines or ["the render failed without a message"])[-1].removeprefix("adaptive_ppm: ")


def _say(message):
    """A line for the farm's log, sent to the client (which prints it)."""
    try:
        from distributed import get_worker
        get_worker().log_event(LOG_TOPIC, message)
    except (ImportError, ValueError):  # not in a Dask worker (called directly)
        pass


def _open_blend(blend):
    import bpy
    ensure_addon_enabled()
    bpy.ops.wm.open_mainfile(filepath=blend)
    ensure_addon_enabled()  # opening a file may reset the add-ons
    return bpy.context.scene


def _plain(stats):
    keep = ("passes", "photons_emitted", "render_seconds", "stop_reason", "seed")
    return {key: (value.item() if hasattr(value, "item") else value) for key, value in stats.items() if key in keep}


RESULT_MARK = "adaptive_ppm farm result: "


def render_in_this_process(blend, frame, output, render_argv, seed_offset=None, png=True):
    """Render one frame with the `render` command's code (headless.render_scene) in this
    process's main thread (bpy opens files only there); returns {"status", "message", "seed", "stats"}."""
    parser = headless.add_render_options(argparse.ArgumentParser(prog="farm frame"))
    args = parser.parse_args([*render_argv, "--frame", str(frame), "-o", str(output), *([] if png else ["--no-png"])])
    with _captured_output() as printed:
        scene = _open_blend(blend)
        if seed_offset is not None:
            args.seed = (args.seed if args.seed is not None else scene.adaptive_ppm.seed) + seed_offset
        seed = args.seed if args.seed is not None else scene.adaptive_ppm.seed
        engine = engine_module()
        status = headless.render_scene(scene, args)
        stats = dict(engine.last_render_stats)
        log_text = printed()
    return {"status": status, "message": _failure_message(stats, log_text) if status else "", "seed": seed,
            "stats": _plain(stats)}


def _die_with_the_worker():
    """In the render process, before exec: SIGKILL it when the worker that started it dies."""
    import ctypes
    import signal
    PR_SET_PDEATHSIG = 1
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)


def render_task(blend, frame, output, render_argv, seed_offset=None, png=True):
    """A Dask task: render `frame` of `blend` with the `render` options `render_argv` to
    `output` (no '#'), through a temporary name, then rename. seed_offset: the seed is the
    options' (or the scene's) seed plus this (a part of a split still). Returns the frame,
    output, SHA-256, seed and stats.

    The render runs in a child process of the worker: bpy loads files only on a process's main
    thread, and a Dask task runs on a worker thread (bpy.ops.wm.open_mainfile crashes there)."""
    import socket
    import subprocess
    output = Path(output)
    partial = partial_name(output)
    job = json.dumps({"blend": blend, "frame": frame, "output": str(partial), "render_argv": render_argv,
                      "seed_offset": seed_offset, "png": png})
    environment = dict(os.environ)
    checkout = str(Path(__file__).resolve().parents[2])
    environment["PYTHONPATH"] = os.pathsep.join(filter(None, [checkout, environment.get("PYTHONPATH")]))
    _say(f"frame {frame}{_part_said(seed_offset)}: rendering on {socket.gethostname()} (worker pid {os.getpid()})")
    run = subprocess.run([sys.executable, "-m", f"{__package__}.farm", "--render-frame", job],
                         capture_output=True, text=True, env=environment, preexec_fn=_die_with_the_worker)
    said = [line[len(RESULT_MARK):] for line in run.stdout.splitlines() if line.startswith(RESULT_MARK)]
    if not said:
        discard(partial, png_beside(partial))
        last = (run.stderr.strip().splitlines() or run.stdout.strip().splitlines() or ["no output"])[-1]
        raise FrameFailed(frame, f"the render process ended with status {run.returncode} ({last})")
    result = json.loads(said[-1])
    if result["status"]:
        discard(partial, png_beside(partial))
        raise FrameFailed(frame, result["message"])
    try:
        if png:
            os.replace(png_beside(partial), png_beside(output))
        os.replace(partial, output)  # last: the EXR's final name says every output is complete
    except BaseException:
        discard(partial, png_beside(partial))
        raise
    return {"frame": frame, "output": str(output), "sha256": sha256(output), "seed": result["seed"],
            "stats": result["stats"]}


def _part_said(seed_offset):
    return "" if seed_offset is None else f" part {seed_offset + 1}"


# --- on the client --------------------------------------------------------------------------

def _dashboard_available():
    import importlib.util
    return importlib.util.find_spec("bokeh") is not None


def _let_spawned_workers_import_bpy():
    """Worker processes start with this process's sys.path (multiprocessing's spawn copies it).
    Imported bpy puts its scripts/modules first, whose pure-Python `bpy` package would then
    shadow the real module in the workers ("No module named '_bpy'"): move it last. Here bpy is
    loaded already, and nothing else of that folder shares a name with a module on the path."""
    shadowing = [entry for entry in sys.path if (Path(entry or ".") / "bpy" / "__init__.py").is_file()]
    for entry in shadowing:
        sys.path.remove(entry)
        sys.path.append(entry)


def _local_cluster(workers, stream):
    from distributed import LocalCluster
    _let_spawned_workers_import_bpy()
    dashboard = _dashboard_available()
    # processes=True: each worker is its own process. dashboard_address ":0": any free port (the
    # scheduler serves HTTP even without bokeh, and 8787 may be taken). memory_limit=0: the
    # nanny must not restart a worker in the middle of a large frame for its memory share.
    # silence_logs: a failed frame is said once, by the farm, not with the workers' tracebacks.
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, memory_limit=0,
                           dashboard_address=":0", silence_logs=logging.CRITICAL)
    if not dashboard:
        print("adaptive_ppm: the Dask dashboard is off: bokeh is not installed (pip install 'bokeh>=3.1')",
              file=stream)
    return cluster


class ProgressBar:
    """`[#####.....] 5/10 frames  elapsed 00:42  left ~00:42` on one line (a line per update when
    the stream is not a terminal)."""

    WIDTH = 30

    def __init__(self, total, stream, unit="frames"):
        self.total, self.stream, self.unit = total, stream, unit
        self.done = 0
        self.lock = threading.Lock()  # the workers' lines arrive on the Dask client's thread
        self.start = time.monotonic()
        self.interactive = stream.isatty()

    @staticmethod
    def _clock(seconds):
        minutes, seconds = divmod(int(round(seconds)), 60)
        hours, minutes = divmod(minutes, 60)
        return f"{hours}:{minutes:02d}:{seconds:02d}" if hours else f"{minutes:02d}:{seconds:02d}"

    def text(self):
        elapsed = time.monotonic() - self.start
        filled = self.WIDTH * self.done // max(self.total, 1)
        left = self._clock(elapsed / self.done * (self.total - self.done)) if self.done else "--:--"
        return (f"[{'#' * filled}{'.' * (self.WIDTH - filled)}] {self.done}/{self.total} {self.unit}  "
                f"elapsed {self._clock(elapsed)}  left ~{left}")

    def advance(self):
        self.done += 1
        self.show()

    def show(self):
        with self.lock:
            self.stream.write(("\r" if self.interactive else "") + self.text() + ("" if self.interactive else "\n"))
            self.stream.flush()

    def say(self, line):
        """A log line above the bar."""
        with self.lock:
            self.stream.write(("\r\033[K" if self.interactive else "") + line + "\n")
            if self.interactive:
                self.stream.write(self.text())
            self.stream.flush()

    def close(self):
        if self.interactive:
            self.stream.write("\n")
            self.stream.flush()


# Options of `render` that the farm sets per task itself.
PER_TASK_OPTIONS = {"help", "output", "frame", "frames", "no_png"}


def _task_options(args, threads):
    """The `render` options given, as a command line for each task (the frame and output are
    set per task). Walks the `render` parser's own options, so one added there comes along."""
    options = []
    for action in headless.add_render_options(argparse.ArgumentParser())._actions:
        value = getattr(args, action.dest, None)
        if action.dest in PER_TASK_OPTIONS or value is None or value is False:
            continue
        flag = action.option_strings[-1]
        if value is True:
            options.append(flag)
        else:
            options += [flag, "x".join(map(str, value)) if isinstance(value, tuple) else str(value)]
    if args.threads is None and threads:
        options += ["--threads", str(threads)]
    return options


def _check_farm_options(parser, args):
    if args.still_split and args.frames is not None:
        parser.error("argument --still-split: it splits one frame (--frame N or the current frame), not --frames")
    if args.still_split and Path(args.output).suffix.lower() != ".exr":
        parser.error("argument --still-split: the merged image is an EXR: give an .exr output")
    if args.still_split and (args.denoise or args.denoise_prefilter):
        parser.error("argument --still-split: the parts are merged after rendering and --denoise (or "
                     "--denoise-prefilter) would "
                     "denoise each part; render the split without it and denoise the merged still "
                     "(the compositor's Denoise node)")
    if args.still_split and args.noise_threshold:
        parser.error("argument --still-split: each part would stop at the noise threshold by itself, and the "
                     "merged still would be finer than asked; give --passes or --time-limit for the parts")
    if args.still_split and args.maps:
        parser.error("argument --still-split: the per-pixel maps (--maps) are not merged; render without them")


def run(parser, args, stream=None):
    """The farm command; returns the exit status."""
    stream = stream or sys.stdout
    blend = Path(args.blend)
    if not blend.is_file():
        parser.error(f"no such .blend file: {args.blend}")
    _check_farm_options(parser, args)
    ensure_addon_enabled()  # the option ranges are those of the registered add-on
    headless.check_options(parser, args)
    try:
        scene = _open_blend(str(blend.resolve()))  # a file that cannot open fails here, before any cluster
    except RuntimeError as error:
        print(f"adaptive_ppm: cannot open {blend}: {str(error).strip().splitlines()[-1]}", file=sys.stderr)
        return 1
    if args.frames is None and args.frame is None:
        args.frame = scene.frame_current
    try:
        import dask
        from distributed import Client
    except ImportError as error:
        print(f"adaptive_ppm: the farm needs Dask: {error} (pip install -r requirements.txt)", file=sys.stderr)
        return 1

    cluster = None
    # A frame whose worker died is rendered again, on up to 3 more workers (Dask's default, said
    # here for the LocalCluster; a running scheduler has its own setting), then KilledWorker.
    with dask.config.set({"distributed.scheduler.allowed-failures": 3}):
        if args.scheduler:
            client = Client(args.scheduler)
            threads = None  # a worker machine's own default (the scene's threads setting)
        else:
            cluster = _local_cluster(args.local_workers, stream)
            client = Client(cluster)
            threads = max(1, (os.cpu_count() or 1) // args.local_workers)
        try:
            if client.dashboard_link and (args.scheduler or _dashboard_available()):
                print(f"adaptive_ppm: Dask dashboard at {client.dashboard_link}", file=stream, flush=True)
            options = _task_options(args, threads)
            if args.still_split:
                return run_split(client, args, options, stream)
            return _run_frames(client, args, options, stream)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()


def run_tasks(client, jobs, stream, unit):
    """Submit (key, function, arguments) jobs, show progress and the workers' log lines; returns
    ({key: result}, None) or (partial results, error line) at the first failure (the rest is cancelled)."""
    from distributed import as_completed
    from distributed.scheduler import KilledWorker
    bar = ProgressBar(len(jobs), stream, unit)
    client.subscribe_topic(LOG_TOPIC, lambda event: bar.say(f"adaptive_ppm: {event[1]}"))
    futures = {client.submit(function, *arguments, key=f"{key}-{uuid.uuid4().hex[:8]}", pure=False, retries=0): key
               for key, function, arguments in jobs}
    bar.show()
    results, failure = {}, None
    try:
        for future in as_completed(futures):
            key = futures[future]
            try:
                result = future.result()
            except FrameFailed as error:
                failure = f"adaptive_ppm: {error}"
            except KilledWorker as error:
                failure = f"adaptive_ppm: {key}: every worker that rendered it died, not retried again ({error})"
            except Exception as error:  # any other error of the task (e.g. the rename into place): one line too
                said = " ".join(str(error).split()) or "no message"
                failure = f"adaptive_ppm: {key}: {type(error).__name__}: {said}"
            if failure:
                break
            results[key] = result
            stats = result["stats"]
            bar.say(f"adaptive_ppm: {key}: {stats.get('passes', 0)} passes, {stats.get('photons_emitted', 0):,} "
                    f"photons in {stats.get('render_seconds', 0.0):.2f} s; wrote {result['output']} "
                    f"(sha256 {result['sha256'][:16]})")
            bar.advance()
    finally:
        bar.close()
        if failure:
            client.cancel(list(futures))
        client.unsubscribe_topic(LOG_TOPIC)
    return results, failure


def _run_frames(client, args, options, stream):
    template = Path(args.output).resolve()
    png = template.suffix.lower() == ".exr" and not args.no_png
    jobs, skipped = [], []
    for frame in headless.frame_numbers(args, args.frame):  # run() set args.frame unless --frames
        output = frame_path(template, frame)
        if not args.overwrite and complete(expected_outputs(output, png)):
            skipped.append(frame)
            continue
        jobs.append((f"frame {frame}", render_task,
                     (str(Path(args.blend).resolve()), frame, str(output), options, None, png)))
    if skipped:
        print(f"adaptive_ppm: skipped {len(skipped)} frame(s) whose outputs exist ({_ranges(skipped)}); "
              "--overwrite renders them again", file=stream, flush=True)
    if not jobs:
        return 0
    results, failure = run_tasks(client, jobs, stream, "frames")
    for result in results.values():
        remove_partials(Path(result["output"]).parent, Path(result["output"]).stem)
    if failure:
        print(failure, file=sys.stderr, flush=True)
        return 1
    print(f"adaptive_ppm: {len(results)} frame(s) rendered", file=stream, flush=True)
    return 0


def _ranges(frames):
    """[1, 2, 3, 7] -> '1-3, 7'."""
    spans, start = [], None
    for index, frame in enumerate(frames):
        if start is None:
            start = frame
        if index + 1 == len(frames) or frames[index + 1] != frame + 1:
            spans.append(f"{start}-{frame}" if frame != start else f"{frame}")
            start = None
    return ", ".join(spans)


def run_split(client, args, options, stream):
    """Render the K parts on the cluster (reusing finished ones), merge, write; the exit status."""
    import bpy
    output = Path(args.output).resolve()
    png = png_beside(output)
    outputs = [output] if args.no_png else [output, png]
    if not args.overwrite and complete(outputs):
        print(f"adaptive_ppm: {output} exists; --overwrite renders it again", file=stream, flush=True)
        return 0
    blend = str(Path(args.blend).resolve())
    parts, jobs = {}, []
    for index, path in enumerate(still_merge.part_paths(output, args.still_split)):
        record = path.with_suffix(".json")
        if not args.overwrite and complete([path, record]):
            parts[index] = json.loads(record.read_text())
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        jobs.append((f"part {index + 1}", render_task, (blend, args.frame, str(path), options, index, False)))
    if parts:
        print(f"adaptive_ppm: reusing {len(parts)} finished part(s) in {still_merge.part_paths(output, 1)[0].parent}",
              file=stream, flush=True)
    if jobs:
        results, failure = run_tasks(client, jobs, stream, "parts")
        for key, result in results.items():
            write_json(Path(result["output"]).with_suffix(".json"), result)
            parts[int(key.split()[1]) - 1] = result
        if failure:
            print(failure, file=sys.stderr, flush=True)
            return 1
    ordered = [parts[index] for index in range(args.still_split)]
    specs_and_images = [still_merge.read_rgba(part["output"]) for part in ordered]
    stats = still_merge.combined_stats(ordered)
    pixels = still_merge.merge([image for _, image in specs_and_images], stats["part_photons_emitted"],
                               stats["part_passes"])
    still_merge.write_merged(output, specs_and_images[0][0], pixels, stats)
    written = [str(output)]
    if not args.no_png:
        still_merge.save_merged_png(output, png, bpy.context.scene)
        written.append(str(png))
    print(f"adaptive_ppm: merged {len(ordered)} parts (seeds {stats['seeds'][0]}-{stats['seeds'][-1]}), "
          f"{stats['photons_emitted']:,} photons; wrote {', '.join(written)}", file=stream, flush=True)
    return 0


if __name__ == "__main__" and len(sys.argv) == 3 and sys.argv[1] == "--render-frame":
    # The render process of one task (render_task): the job as JSON, the result as one line.
    job = json.loads(sys.argv[2])
    outcome = render_in_this_process(job["blend"], job["frame"], job["output"], job["render_argv"],
                                     job["seed_offset"], job["png"])
    print(RESULT_MARK + json.dumps(outcome), flush=True)
