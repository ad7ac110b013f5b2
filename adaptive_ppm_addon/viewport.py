"""The Rendered viewport: progressive photon mapping of what a 3D viewport shows.

One ViewportSession per engine instance (Blender makes one engine per viewport in Rendered
shading and frees it when the viewport leaves that mode):
  view_update -> export the changed scene (meshes come from the session's GeometryCache
                 unless their geometry changed) and restart the passes if the export or the
                 settings the viewport reads differ (a final-render setting restarts nothing);
  view_draw   -> if the view (matrices, region size) changed, restart with the new camera on
                 the same native scene; draw the latest image.
The passes run in a ViewportWorker thread (run_pass releases the GIL), which asks for a
redraw after each pass. Every restart starts the accumulation anew.
"""
import threading
import weakref

import numpy as np

from .export import ExportError, export_scene
from .export.geometry_cache import GeometryCache
from .export.view_camera import view_camera_keywords
from .native_module import NativeModuleMissing, import_native
from .render_settings import native_settings_keywords


# The sessions of the viewports in Rendered shading now, for scripts and tests (an engine
# instance itself cannot be reached from Python).
live_sessions = weakref.WeakSet()


# The first image after a change comes from one pass at 1/START_DIVISOR of the region's
# width and height (1/16 of the pixels, drawn scaled up), as Cycles' start resolution; then
# the passes go on at full resolution.
START_DIVISOR = 4


class ViewportWorker:
    """Runs the passes of the view in a thread and keeps the latest image: one coarse pass,
    then passes at full resolution."""

    def __init__(self, make_renderer, passes, on_image):
        self._make_renderer = make_renderer  # divisor -> native Renderer (in this thread)
        self._passes = passes                # 0 = until stopped
        self._on_image = on_image            # called with (image, passes) from the thread; (None, 0) after an error
        self._lock = threading.Lock()
        self._renderer = None                # the one running now
        self._image = None                   # float32 (height, width, 4), rows bottom-up
        self._image_passes = 0               # passes at full resolution in the image (0 = coarse)
        self._stopping = False
        self.error = None
        self._thread = threading.Thread(target=self._run, name="adaptive-ppm-viewport", daemon=True)
        self._thread.start()

    def _stage(self, divisor):
        with self._lock:
            if self._stopping:
                return None
            self._renderer = self._make_renderer(divisor)
            return self._renderer

    def _publish(self, renderer, passes):
        image = np.empty((renderer.height, renderer.width, 4), dtype=np.float32)
        renderer.image(image, bottom_up=True)
        with self._lock:
            self._image, self._image_passes = image, passes
        self._on_image(image, passes)

    def _run(self):
        try:
            coarse = self._stage(START_DIVISOR)
            if coarse is not None and coarse.run_pass():
                self._publish(coarse, 0)
            renderer = self._stage(1)
            while renderer is not None and not self._stopping and (
                    self._passes == 0 or renderer.passes < self._passes):
                if not renderer.run_pass():
                    break  # cancelled by stop()
                self._publish(renderer, renderer.passes)
        except Exception as error:  # shown by the session; the viewport must not die
            self.error = error
            # A redraw shows the error now (the session takes it while drawing), not at the next
            # event in the viewport.
            self._on_image(None, 0)

    def latest(self):
        """(image or None, passes at full resolution in it)."""
        with self._lock:
            return self._image, self._image_passes

    @property
    def running(self):
        return self._thread.is_alive()

    def stop(self):
        """Stop the pass in flight at once and wait for the thread."""
        with self._lock:
            self._stopping = True
            if self._renderer is not None:
                self._renderer.cancel()
        # The worker itself may be the one stopping it: if it held the last reference to the
        # engine (its redraw request), the engine's __del__ runs on this thread.
        if threading.current_thread() is not self._thread:
            self._thread.join()


class ViewportSession:
    """The viewport state of one engine: exported scene, view, worker. Holds no reference to
    the engine (so that Blender's freeing the engine runs its __del__, which calls stop());
    `request_redraw` is called from the worker thread after each pass."""

    def __init__(self, request_redraw):
        self._request_redraw = request_redraw
        # Reentrant: the redraw request may free the engine, whose __del__ stops this session.
        self._redraw_lock = threading.RLock()
        self.geometry = GeometryCache()
        self.native = None
        self.native_scene = None
        self.exported = None
        self.settings = None           # native.Settings of the viewport
        self.settings_key = None       # the scene settings they were made from
        self.passes = 0                # viewport pass limit
        self.view = None               # (width, height, view matrix, window matrix) as tuples
        self.camera_keywords = None
        self.worker = None
        self.error = None              # message shown in the viewport instead of an image
        self.restarts = 0              # accumulations started (for tests and the bench)
        self.stopped = False
        live_sessions.add(self)

    # -- called by the engine ------------------------------------------------------
    def update(self, depsgraph, view):
        """view_update: re-export what the depsgraph says changed and restart. `view` is
        region_view(...) of the viewport's region."""
        if self.stopped:
            return
        updates = list(depsgraph.updates)
        if self.native_scene is not None and not updates:
            return
        self.geometry.forget_objects(
            u.id.name for u in updates if u.is_updated_geometry and type(u.id).__name__ == "Object")
        view_changed = self._set_view(view)
        if self.camera_keywords is None:
            return  # no usable view yet: said in error
        scene = depsgraph.scene
        try:
            self.native = import_native()
            exported = export_scene(depsgraph, self.native, camera_arrays=self.camera_keywords,
                                    geometry_cache=self.geometry)
            if not view_changed and self._rendering_without_error() and \
                    same_scene_arrays(exported.scene_arrays, self.exported.scene_arrays) and \
                    not self._set_settings(scene):
                return  # nothing the viewport renders changed (e.g. a setting of the final render only)
            self._stop_worker()  # before its scene is replaced
            self.exported = exported
            self.native_scene = self.native.Scene(**exported.scene_arrays)
            self._set_settings(scene)
            self.error = None
        except (ExportError, NativeModuleMissing, ValueError) as error:
            self._stop_worker()
            self.native_scene = None
            self.error = str(error)
            return
        self._restart()

    def draw_image(self, view, scene):
        """view_draw, before drawing: restart if the view or the engine's settings changed; the
        image to draw (or None) and the passes in it. (A setting changed from a script tags no
        depsgraph update, so view_update alone would not see it.)"""
        if self.stopped:
            return None, 0
        view_changed = self._set_view(view)
        settings_changed = self.native_scene is not None and self._set_settings(scene)
        if (view_changed or settings_changed) and self.native_scene is not None:
            self._restart()
        if self.worker is None:
            return None, 0
        if self.worker.error is not None and self.error is None:
            self.error = f"Adaptive PPM: {self.worker.error}"
        return self.worker.latest()

    def stop(self):
        """Stop the worker and drop the native state (leaving Rendered mode, a new file)."""
        with self._redraw_lock:
            self.stopped = True
            self._request_redraw = None
        self._stop_worker()
        self.native_scene = None
        self.exported = None
        live_sessions.discard(self)

    # -- inside --------------------------------------------------------------------
    def _rendering_without_error(self):
        return self.native_scene is not None and self.worker is not None and self.worker.error is None

    def _set_settings(self, scene):
        """Take the settings the viewport render reads: the engine's (those of the final render,
        with the viewport's photons) and the viewport's pass count; True if they differ from the
        current ones. The final render's own (its passes, photons, time limit, refresh interval)
        are not read, so changing them restarts nothing."""
        settings = scene.adaptive_ppm
        keywords = native_settings_keywords(settings, scene.render.film_transparent)
        keywords["photons_per_pass"] = settings.viewport_photons_per_pass
        keywords["prompt_cancel"] = True  # a change of the view stops the pass at once, wherever it is
        key = (tuple(sorted(keywords.items())), settings.viewport_passes)
        if key == self.settings_key:
            return False
        self.settings = self.native.Settings(**keywords)
        self.passes = settings.viewport_passes
        self.settings_key = key
        return True

    def _set_view(self, view):
        """Take the region's view; True if it differs from the current one. A view that makes
        no camera (an empty region, a non-finite matrix) is said in `error` and not taken."""
        if view == self.view:
            return False
        try:
            keywords = view_camera_keywords(view[0], view[1], view[2], view[3])
        except ExportError as error:
            self._stop_worker()
            self.view, self.camera_keywords, self.error = view, None, str(error)
            return False
        self.view, self.camera_keywords = view, keywords
        return True

    def _restart(self):
        self._stop_worker()
        if self.camera_keywords is None:
            return  # the region shows nothing usable (said in error)
        native, scene, settings, keywords = self.native, self.native_scene, self.settings, self.camera_keywords
        try:
            camera = native.Camera(**keywords)  # checked here: a bad view is said at once
        except ValueError as error:
            self.error = f"Adaptive PPM cannot render this view: {error}"
            return
        self.error = None  # an earlier view's or worker's error is over

        def make_renderer(divisor):
            if divisor == 1:
                return native.Renderer(scene, camera, settings)
            width, height = keywords["resolution"]
            coarse = dict(keywords, resolution=(max(1, width // divisor), max(1, height // divisor)))
            return native.Renderer(scene, native.Camera(**coarse), settings)
        self.restarts += 1
        # Recorded before its thread can call back (_image_ready waits for this lock): its first redraw may
        # stop this session (Blender freeing the engine), and stop() must find the worker to stop it.
        with self._redraw_lock:
            self.worker = ViewportWorker(make_renderer, self.passes, self._image_ready)

    def _stop_worker(self):
        if self.worker is not None:
            self.worker.stop()
            self.worker = None

    def _image_ready(self, image, passes):
        with self._redraw_lock:
            if self._request_redraw is not None:
                self._request_redraw()


def same_scene_arrays(arrays, other):
    """Whether two exports' scene arrays are equal (then the native scene would be the same)."""
    if arrays.keys() != other.keys():
        return False
    for name, value in arrays.items():
        if value is None or other[name] is None:
            if value is not other[name]:
                return False
            continue
        value, other_value = np.asarray(value), np.asarray(other[name])
        if value.dtype != other_value.dtype or value.shape != other_value.shape:
            return False
        if value.dtype.names is not None:  # records: equal when their bytes are
            if value.tobytes() != other_value.tobytes():
                return False
        elif not np.array_equal(value, other_value):
            return False
    return True


def region_view(width, height, view_matrix, window_matrix):
    """What a viewport shows, as plain values: (width, height, view matrix, window matrix)."""
    return (int(width), int(height), tuple(map(tuple, view_matrix)), tuple(map(tuple, window_matrix)))


def engine_redraw(engine):
    """A request_redraw for ViewportSession that does not keep the engine alive."""
    reference = weakref.ref(engine)

    def request():
        engine_now = reference()
        if engine_now is not None:
            engine_now.tag_redraw()
    return request


class ViewportRendering:
    """view_update and view_draw of the RenderEngine (mixed into its class, like RenderLoop)."""

    def _viewport_session(self):
        session = getattr(self, "viewport_session", None)
        if session is None:
            session = self.viewport_session = ViewportSession(engine_redraw(self))
        return session

    def view_update(self, context, depsgraph):
        self._viewport_session().update(depsgraph, _context_view(context))

    def view_draw(self, context, depsgraph):
        from .viewport_draw import ImageDrawer  # the gpu module: only where there is a window
        session = self._viewport_session()
        drawer = getattr(self, "viewport_drawer", None)
        if drawer is None:
            drawer = self.viewport_drawer = ImageDrawer()
        image, passes = session.draw_image(_context_view(context), depsgraph.scene)
        if session.error:
            self.update_stats("", session.error)
        elif image is not None:
            limit = f"/{session.passes}" if session.passes else ""
            self.update_stats("", f"Adaptive PPM | Pass {passes}{limit}")
        if image is not None:
            drawer.draw(self, depsgraph.scene, image, context.region.width, context.region.height)

    def __del__(self):
        session = getattr(self, "viewport_session", None)
        if session is not None:
            session.stop()
        parent = getattr(super(), "__del__", None)
        if parent is not None:
            parent()


def _context_view(context):
    region, region_data = context.region, context.region_data
    return region_view(region.width, region.height, region_data.view_matrix, region_data.window_matrix)


def stop_all_sessions(*_handler_arguments):
    """Stop every viewport's worker: a file is about to be loaded (its viewports go away; the
    engines' __del__ would stop them too, but only once Python drops the last reference)."""
    for session in list(live_sessions):
        session.stop()


def register():
    import bpy
    bpy.app.handlers.persistent(stop_all_sessions)  # kept across the very file loads it is for
    if stop_all_sessions not in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.append(stop_all_sessions)


def unregister():
    import bpy
    if stop_all_sessions in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.remove(stop_all_sessions)
    stop_all_sessions()
