"""The Adaptive PPM RenderEngine: export, then progressive passes streamed into the render result.

Render loop (one call of render() per view layer and frame):
  export the evaluated scene -> native Scene, Camera, Renderer
  repeat: run one pass in a worker thread (it releases the GIL) while this
          thread polls Esc (is_cancelled) and the time limit; stream the image
          when the refresh scheduler says so; update progress and stats
  until the pass count or time limit is reached or the user pressed Esc;
  then write the image and the per-pixel map passes and end the result.
Time comes from RenderLoop.clock (time.perf_counter), so that tests can drive
the stop conditions and the streaming decisions with a fake clock.
"""
import threading
import time
import traceback

import bpy
import numpy as np

from . import blender_passes, cryptomatte, denoising, oidn, render_memory
from .noise_threshold import ErrorTrend
from .export import ExportError, export_scene
from .export.world_bake import stopped_by
from .render_settings import native_settings, needs_error_estimate
from .engine_id import ENGINE_ID  # noqa: F401  (the add-on's modules take it from here)
from .native_module import NativeModuleMissing, import_native
from .refresh_scheduler import RefreshScheduler
from .viewport import ViewportRendering


# Per-pixel maps of the engine offered as render passes:
# (view_layer.adaptive_ppm property, pass name, Renderer method).
MAP_PASSES = (
    ("use_pass_alpha", "Adaptive Alpha", "alpha"),
    ("use_pass_radius", "Radius", "radius"),
    ("use_pass_gradient", "Relative Gradient", "s"),
    ("use_pass_photon_count", "Photon Count", "photon_count"),
    ("use_pass_error", "Error", "error"),
)

# test_break() and the time limit are polled this often while a pass runs.
CANCEL_POLL_SECONDS = 0.05
# With the bpy module (background, no binary) nothing shows update_stats, so a
# progress line is printed at most this often; Blender's binary prints its own.
PRINT_INTERVAL_SECONDS = 1.0

# stats() of the last finished render plus what this loop did (render_seconds,
# streaming_seconds, refresh_passes: the pass count at each image refresh, the
# final image last; cancelled, discarded_pass: the pass Esc or the time limit
# stopped and dropped, 0 if none; stop_reason: 'passes', 'time_limit',
# 'noise_threshold' or 'cancelled'; blender_passes: the names of Blender's passes
# written (blender_passes.py), comma-separated; error_history: [passes, seconds,
# relative error] after each pass, with a Noise Threshold; export_seconds), for
# scripts and tests: the engine instance itself is freed when the render ends.
last_render_stats = {}
# Set True (scripts, tests) to keep the ExportedScene of the last render in
# last_export and the native Settings it rendered with in last_settings; off by
# default, as the export holds the scene's arrays in memory.
keep_last_export = False
last_export = None
last_settings = None


def enabled_map_passes(view_layer):
    layer_settings = getattr(view_layer, "adaptive_ppm", None)
    if layer_settings is None:
        return []
    return [(name, method) for prop, name, method in MAP_PASSES if getattr(layer_settings, prop)]


def write_pass(render_pass, pixels):
    """Copy a float32 image (rows bottom-up) into a render pass, numpy straight into its buffer.

    foreach_set of the flat buffer takes about 5 ms at 1080p in Blender 4.x/5.x. Blender 3.x
    refuses it (it wants one sequence per pixel) and takes the (pixels, channels) array instead:
    22 ms at 1080p in Debian's 3.4, where assigning that array to `rect` took 1.1 s (measured
    in `blender -b`).
    """
    try:
        render_pass.rect.foreach_set(pixels.reshape(-1))
    except (TypeError, ValueError):
        render_pass.rect.foreach_set(pixels.reshape(-1, render_pass.channels))


def _photon_words(stats, passes):
    """The progress line's photon part: how many, the share a pixel gathered (low means photons spent where
    no one looks), and the radius rule's state, or why there is none."""
    emitted = stats.get('photons_emitted', 0)
    if passes and not emitted:
        return "No photons (direct light only)"
    words = f"Photons {emitted:,} ({stats.get('photon_use', 0.0):.0%} used)"
    if not stats.get('photons_used', 0):
        # After passes that gathered none, the engine traces a probe only (photon_allocation.h).
        probe = f" ({stats.get('photons_last_pass', 0):,} a pass)" if stats.get('probing') else ""
        return words + " | No photons gathered yet" + probe
    return words + f" | Mean alpha {stats.get('mean_alpha', float('nan')):.3f} | mu {stats.get('mu', float('nan')):.4g}"


def _format_seconds(seconds):
    minutes, seconds = divmod(max(seconds, 0.0), 60.0)
    return f"{int(minutes):02d}:{seconds:05.2f}"


class _PassRunner:
    """Runs Renderer.run_pass() in a worker thread so the caller can poll for Esc and the time limit."""

    def __init__(self, renderer):
        self.renderer = renderer

    def run(self, should_cancel, should_finish):
        """One pass; True if it was kept. should_cancel() true: the pass is cancelled and
        discarded (False), or, if its sweep has begun (a pass of one photon batch), kept when
        the sweep ends. should_finish() true: it ends at its next photon batch and is kept."""
        outcome = {}

        def work():
            try:
                outcome["completed"] = self.renderer.run_pass()
            except BaseException as error:  # re-raised in the render thread
                outcome["error"] = error

        worker = threading.Thread(target=work, name="adaptive-ppm-pass", daemon=True)
        worker.start()
        cancelled = finishing = False
        try:
            while worker.is_alive():
                worker.join(CANCEL_POLL_SECONDS)
                if cancelled or not worker.is_alive():
                    continue
                if should_cancel():
                    self.renderer.cancel()
                    cancelled = True
                elif not finishing and should_finish():
                    self.renderer.finish_pass()  # holds until this pass ends, even if it has not begun yet
                    finishing = True
        except BaseException:
            # A check that raised: the pass must not go on tracing after render() has returned.
            self.renderer.cancel()
            worker.join()
            raise
        if "error" in outcome:
            raise outcome["error"]
        # What the pass did, not what was asked: a cancel() that comes as the pass completes
        # (it is counted already) does not discard it.
        return bool(outcome.get("completed"))


class RenderLoop:
    """What the engine does, apart from its registration: mixed into a RenderEngine.
    (Blender cannot register a subclass of a registered RenderEngine class; a variant
    of the engine, e.g. in a test, mixes this into its own RenderEngine instead.)"""

    # Seconds, for the time limit, the streaming budget and the progress line; a test's
    # engine replaces it with a fake clock.
    clock = staticmethod(time.perf_counter)

    # Since Blender 4.4 an engine whose __init__ takes no arguments silently renders nothing.
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.renderer = None  # the native Renderer while render() runs
        self.running_pass = 0  # the number of the pass in the worker thread, 0 between passes
        self._open_result = None  # the RenderResult begun and not yet ended, while render() runs

    def is_cancelled(self):
        """Whether the user pressed Esc: the one place the render loop asks Blender.
        (A Python subclass cannot override test_break itself: RNA functions come first.)"""
        return self.test_break()

    def image_error(self, renderer):
        """The image's estimated error after a pass (Renderer.error_estimate()): the one place the loop
        reads it, so that a test can play an error sequence against the real loop."""
        return renderer.error_estimate()

    def update_render_passes(self, scene=None, renderlayer=None):
        self.register_pass(scene, renderlayer, "Combined", 4, "RGBA", 'COLOR')
        for name, _ in enabled_map_passes(renderlayer):
            self.register_pass(scene, renderlayer, name, 1, "X", 'VALUE')
        for name, channels, channel_ids, kind in denoising.data_passes(scene.adaptive_ppm, renderlayer.adaptive_ppm):
            self.register_pass(scene, renderlayer, name, channels, channel_ids, kind)
        for name, channels, channel_ids, kind, _ in blender_passes.enabled(renderlayer):
            self.register_pass(scene, renderlayer, name, channels, channel_ids, kind)

    def _fail(self, message):
        """Report a render that cannot happen: Blender shows it; scripts find it in last_render_stats."""
        self.report({'ERROR'}, message)
        last_render_stats["error"] = message

    def render(self, depsgraph):
        # An exception escaping render() is not only a traceback: with write_still, bpy 5.0.1 then
        # segfaults writing the still (BKE_image_render_write_exr, measured). So whatever fails
        # unexpectedly ends the result it opened, keeping the passes done so far, and is reported.
        self._open_result = None
        try:
            self._render(depsgraph)
        except Exception as error:  # noqa: BLE001 (anything else here is a defect: said, not crashed on)
            traceback.print_exc()
            if self._open_result is not None:
                try:
                    self.end_result(self._open_result)
                except Exception:  # noqa: BLE001 (the report below is what matters now)
                    traceback.print_exc()
            self.renderer = None
            self._fail(f"Adaptive PPM failed ({type(error).__name__}: {error}). This is a defect in Adaptive "
                       "PPM; the console has the traceback")
        finally:
            self._open_result = None

    def _render(self, depsgraph):
        global last_export, last_settings
        last_render_stats.clear()
        last_export = last_settings = None
        scene = depsgraph.scene
        settings = scene.adaptive_ppm
        if settings.passes == 0 and settings.time_limit <= 0.0 and settings.noise_threshold <= 0.0:
            self._fail("Adaptive PPM: set Passes, a Time Limit or a Noise Threshold (all are 0)")
            return
        try:
            native = import_native()
            with stopped_by(self.is_cancelled):  # Esc ends a world's bake (seconds) too
                exported = export_scene(depsgraph, native)
        except (ExportError, NativeModuleMissing) as error:
            self._fail(str(error))
            return
        if keep_last_export:
            last_export = exported
        unwritten = blender_passes.not_written(depsgraph.view_layer)
        if unwritten:
            exported.report.warn(f"Passes not written by Adaptive PPM: {', '.join(unwritten)}")
        last_render_stats["export_warnings"] = exported.report.messages()
        for message in exported.report.messages_to_say():  # once per render job, not per frame
            self.report({'WARNING'}, message)

        map_pass_count = (len(enabled_map_passes(depsgraph.view_layer))
                          + denoising.memory_map_passes(settings, depsgraph.view_layer.adaptive_ppm)
                          + blender_passes.memory_map_passes(depsgraph.view_layer))
        error_estimate = needs_error_estimate(settings, depsgraph.view_layer.adaptive_ppm)
        engine_settings = native_settings(native, settings, scene.render.film_transparent, error_estimate)
        too_large = render_memory.shortage(exported.camera_arrays, engine_settings, map_pass_count)
        if too_large:  # refused before Renderer(...) allocates (std::bad_alloc would crash Blender)
            self._fail(too_large)
            return
        if keep_last_export:
            last_settings = engine_settings
        try:
            renderer = native.Renderer(
                native.Scene(**exported.scene_arrays),
                native.Camera(**exported.camera_arrays),
                engine_settings)
        except ValueError as error:
            self._fail(f"Adaptive PPM cannot render this scene: {error}")
            return
        except MemoryError:  # std::bad_alloc: the memory went elsewhere after shortage() said it fits
            self._fail(render_memory.allocation_failed(exported.camera_arrays, engine_settings, map_pass_count))
            return
        self._render_passes(renderer, depsgraph.view_layer, settings, exported, depsgraph.scene.world)

    # -- the progressive loop ---------------------------------------------------
    def _render_passes(self, renderer, view_layer, settings, exported, world):
        self.renderer = renderer
        width, height = renderer.width, renderer.height
        map_passes = enabled_map_passes(view_layer)
        for name, _ in map_passes:
            self.add_pass(name, 1, "X", layer=view_layer.name)
        denoising_passes = denoising.data_passes(settings, view_layer.adaptive_ppm)
        for name, channels, channel_ids, _ in denoising_passes:
            self.add_pass(name, channels, channel_ids, layer=view_layer.name)
        passes_asked = blender_passes.enabled(view_layer)
        for name, channels, channel_ids, _, _ in passes_asked:
            self.add_pass(name, channels, channel_ids, layer=view_layer.name)
        result = self._open_result = self.begin_result(0, 0, width, height, layer=view_layer.name)
        if (result.resolution_x, result.resolution_y) != (width, height):
            self._fail(f"Adaptive PPM: render result is {result.resolution_x}x"
                       f"{result.resolution_y} but the camera region is {width}x{height}")
            self.end_result(result, cancel=True)
            self._open_result = None
            return
        layer = result.layers[0]
        # The buffers touched now rather than at the first refresh: their first write costs a 1080p
        # refresh 20-50 ms more than the next ones (page faults, measured), and the refresh budget
        # plans the next refreshes from that cost. So does Blender's first merge of the result's
        # passes (update_result): with the data passes on, Blender 3.4's first refresh at 960x540
        # held the next ones off for 17 passes.
        combined_pixels = np.full((height, width, 4), 0.0, dtype=np.float32)
        write_pass(layer.passes["Combined"], combined_pixels)
        if passes_asked or denoising_passes or map_passes:
            self.update_result(result)

        def stream():
            renderer.image(combined_pixels, bottom_up=True)
            write_pass(layer.passes["Combined"], combined_pixels)
            self.update_result(result)

        target_passes, time_limit = settings.passes, settings.time_limit
        trend = ErrorTrend(settings.noise_threshold)
        runner = _PassRunner(renderer)
        start = self.clock()
        scheduler = RefreshScheduler(self.clock, min_interval=settings.refresh_interval)
        refresh_passes = []
        last_print = -float("inf")
        self.update_stats("", "Adaptive PPM: exported %d objects, %d triangles in %.2f s"
                          % (exported.object_count, exported.triangle_count, exported.seconds))

        def time_is_up():
            return time_limit > 0.0 and self.clock() - start >= time_limit

        def pass_count_reached():
            return target_passes > 0 and renderer.passes >= target_passes

        def time_is_up_in_a_later_pass():
            # A pass running at the time limit is dropped, unless it is the first: that one ends
            # at its next photon batch and is kept, so that the render has an image.
            return renderer.passes > 0 and time_is_up()

        def time_is_up_in_the_first_pass():
            return renderer.passes == 0 and time_is_up()

        cancelled = False
        discarded_pass = 0
        while True:
            if self.is_cancelled():
                cancelled = True
                break
            self.running_pass = renderer.passes + 1
            try:
                kept = runner.run(lambda: self.is_cancelled() or time_is_up_in_a_later_pass(),
                                  time_is_up_in_the_first_pass)
            except MemoryError:  # a pass's photon buffers did not fit: no image, said like a refusal
                self._fail(render_memory.allocation_failed(exported.camera_arrays, renderer.settings,
                                                           len(map_passes)))
                self.end_result(result, cancel=True)
                self._open_result = None
                self.renderer = None
                return
            finally:
                self.running_pass = 0
            if not kept:
                discarded_pass = renderer.passes + 1
                cancelled = self.is_cancelled()
                break
            if self.is_cancelled():  # Esc during a sweep, which ran to its end: the pass is kept, the render ends
                cancelled = True
                break
            if trend.active:
                trend.record(renderer.passes, self.clock() - start, self.image_error(renderer))
            if trend.reached() or pass_count_reached() or time_is_up():
                break
            if scheduler.due():
                with scheduler.refreshing():
                    stream()
                refresh_passes.append(renderer.passes)
            last_print = self._report_progress(renderer, target_passes, time_limit, trend, start, last_print)

        # Final image and maps: also after Esc, the image of the passes done so far.
        with scheduler.refreshing():
            for name, method in map_passes:
                values = np.zeros((height, width), dtype=np.float32)
                getattr(renderer, method)(values, bottom_up=True)
                write_pass(layer.passes[name], values)
            stream()
        refresh_passes.append(renderer.passes)
        self._report_progress(renderer, target_passes, time_limit, trend, start, -float("inf"), final=True)
        render_seconds = self.clock() - start
        passes_written = self._write_blender_passes(renderer, view_layer, world, exported, layer, passes_asked)
        denoise_stats = self._denoise(renderer, settings, layer, denoising_passes, combined_pixels, cancelled)
        if denoise_stats.get("denoised"):
            self.update_result(result)
        self.end_result(result)
        self._open_result = None
        self.renderer = None

        stats = dict(last_render_stats)
        stats.update(renderer.stats())
        stop_reason = ('cancelled' if cancelled else 'noise_threshold' if trend.reached()
                       else 'passes' if pass_count_reached() else 'time_limit')
        if trend.active:
            stats["error_history"] = [list(record) for record in trend.history]
        stats["blender_passes"] = ", ".join(passes_written)
        stats.update(render_seconds=render_seconds, streaming_seconds=scheduler.spent,
                     refresh_passes=refresh_passes, cancelled=cancelled, discarded_pass=discarded_pass,
                     stop_reason=stop_reason, export_seconds=exported.seconds, **denoise_stats)
        last_render_stats.clear()
        last_render_stats.update(stats)
        exporter_warned_no_light = not exported.light_count and not exported.has_emission
        # An empty view layer renders the world, as the user asked: the engine's "no triangles"
        # and "no light" (it counts what photons can land on) would only mislead.
        empty_view_layer = exported.object_count == 0
        for warning in stats.get("warnings", []):
            if (exporter_warned_no_light or empty_view_layer) and "no light" in warning:
                continue  # said already, before rendering
            if empty_view_layer and "no triangles" in warning:
                continue
            self.report({'WARNING'}, f"Adaptive PPM: {warning}")

    def _write_blender_passes(self, renderer, view_layer, world, exported, layer, passes):
        """After the last pass (also after Esc: 16 camera rays a pixel, and an empty Depth would read as
        "at the camera"): Blender's passes asked for, and Cryptomatte's metadata. Returns the names
        written. If they fail, the render keeps its image and says why."""
        if not passes:
            return []
        self.update_stats("", "Adaptive PPM: data passes")
        try:
            written = blender_passes.trace(renderer, view_layer, world, passes)
            for name, pixels in written.items():
                write_pass(layer.passes[name], pixels)
            # The layers' metadata goes on the whole render's result (get_result), as Cycles puts it:
            # end_result merges a result's passes into it, not its metadata.
            whole_result = self.get_result()
            for layer_name, _, _ in cryptomatte.enabled(view_layer):
                names = exported.cryptomatte_names.get(layer_name, ())
                for key, value in cryptomatte.metadata(view_layer.name, layer_name, names).items():
                    whole_result.stamp_data_add_field(key, value)
            return list(written)
        except Exception as error:  # noqa: BLE001 (whatever failed, the image stands and the render ends)
            self.report({'WARNING'}, f"Adaptive PPM: the data passes failed ({type(error).__name__}: {error}); "
                                     "they are left empty")
            return []
        finally:
            self.update_stats(*self._status)

    def _denoise(self, renderer, settings, layer, denoising_passes, combined_pixels, cancelled):
        """After the last pass: the denoising passes asked for, and Combined denoised if Denoise is on.
        Returns what it did, for last_render_stats. After Esc, or before any pass, nothing is done:
        the user asked to stop, and the raw image is kept."""
        # What ran, for last_render_stats: the guides' camera paths, the filter.
        nothing = {"denoised": False, "denoise_guides_traced": False, "denoise_prefilter": None}
        if not (settings.use_denoising or denoising_passes):
            return nothing
        if cancelled or renderer.passes == 0:
            return {**nothing, "denoise_message": "not denoised: the render was stopped"}
        start = self.clock()
        self.update_stats("", "Adaptive PPM: denoising")
        try:
            return self._denoise_now(renderer, settings, layer, denoising_passes, combined_pixels, start)
        except Exception as error:  # noqa: BLE001 (whatever failed, the raw image stands and the render ends)
            message = f"denoising failed ({type(error).__name__}: {error}); the image is left as rendered"
            self.report({'WARNING'}, f"Adaptive PPM: {message}")
            return {**nothing, "denoise_message": message, "denoise_seconds": self.clock() - start}
        finally:
            memory, info = getattr(self, "_status", ("", ""))
            self.update_stats(memory, info)

    def _denoise_now(self, renderer, settings, layer, denoising_passes, combined_pixels, start):
        albedo, normal = denoising.features(renderer)
        names = {name for name, *_ in denoising_passes}
        if denoising.NORMAL_PASS[0] in names:
            write_pass(layer.passes[denoising.NORMAL_PASS[0]], normal)
            write_pass(layer.passes[denoising.ALBEDO_PASS[0]], albedo)
        if denoising.NOISY_PASS[0] in names:
            write_pass(layer.passes[denoising.NOISY_PASS[0]], combined_pixels)
        done = {"denoised": False, "denoise_guides_traced": True, "denoise_prefilter": None}
        if settings.use_denoising:
            reason = oidn.unavailable_reason()
            if reason:
                self.report({'WARNING'}, f"Adaptive PPM: {reason}")
                done["denoise_message"] = reason
            else:
                image = denoising.denoised(combined_pixels, albedo, normal, settings.denoising_prefilter,
                                           threads=settings.threads)
                write_pass(layer.passes["Combined"], image)
                done["denoised"] = True
                done["denoise_prefilter"] = settings.denoising_prefilter
                memory, info = getattr(self, "_status", ("", ""))
                self._status = (memory, f"{info} | Denoised")
        done["denoise_seconds"] = self.clock() - start
        return done

    def _report_progress(self, renderer, target_passes, time_limit, trend, start, last_print, final=False):
        elapsed = self.clock() - start
        passes = renderer.passes
        fractions = []
        remaining = []
        if trend.active:
            fractions.append(trend.fraction_done())
            to_go = trend.seconds_to_threshold()
            if to_go is not None:
                remaining.append(to_go)
        if target_passes > 0:
            fractions.append(passes / target_passes)
            if passes:
                remaining.append(elapsed / passes * (target_passes - passes))
        if time_limit > 0.0:
            fractions.append(elapsed / time_limit)
            remaining.append(time_limit - elapsed)
        fraction = min(max(fractions), 1.0) if fractions else 0.0
        self.update_progress(1.0 if final else fraction)

        stats = renderer.stats()
        of_total = f"/{target_passes}" if target_passes > 0 else ""
        error = f"{trend.words()} | " if trend.active else ""
        info = (f"Pass {passes}{of_total} | {error}{_photon_words(stats, passes)} | "
                f"Elapsed {_format_seconds(elapsed)} | "
                f"Remaining {_format_seconds(min(remaining)) if remaining and not final else '--'}")
        memory = f"Mem: {stats.get('state_bytes', 0) / 2**20:.1f} MiB"
        self._status = (memory, info)  # what the status line says, restored after denoising
        last_render_stats["progress_line"] = info
        now = self.clock()
        due = final or now - last_print >= PRINT_INTERVAL_SECONDS
        # In background mode Blender's binary prints every update_stats(): at most one line a second too.
        if due or not bpy.app.background:
            self.update_stats(memory, info)
        if bpy.app.background and due:
            if not bpy.app.binary_path:
                print(f"Adaptive PPM | {info}", flush=True)
            return now
        return last_print


class AdaptivePPMRenderEngine(ViewportRendering, RenderLoop, bpy.types.RenderEngine):
    bl_idname = ENGINE_ID
    bl_label = "Adaptive PPM"
    bl_use_preview = False
    bl_use_shading_nodes_custom = False  # the standard shader nodes (Principled, Diffuse, Glass, ...)
    bl_use_postprocess = True
    bl_use_eevee_viewport = True  # Material Preview shading through EEVEE; Rendered shading is ours


classes = (AdaptivePPMRenderEngine,)
