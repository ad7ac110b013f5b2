"""If this fails, the Rendered viewport keeps showing an old image after the scene or the view
changed, re-reads meshes whose geometry did not change, or leaves worker threads or memory
behind when it stops. The session is driven as Blender drives view_update: from inside a
depsgraph update, with the real depsgraph; the view is the scene camera's (the window test
in tests/window drives a real viewport)."""
import threading
import time

import bpy
import numpy as np
import pytest

from adaptive_ppm_addon import viewport as viewport_module
from adaptive_ppm_addon.viewport import ViewportSession, region_view
from conftest import build, scenes

WAIT_SECONDS = 120  # a safety net for a hung worker, not a speed requirement


def _camera_view(scene, width, height):
    depsgraph = bpy.context.evaluated_depsgraph_get()
    camera = scene.camera
    projection = camera.evaluated_get(depsgraph).calc_matrix_camera(depsgraph, x=width, y=height)
    return region_view(width, height, camera.matrix_world.inverted(), projection)


def _worker_threads():
    return [t for t in threading.enumerate() if t.name == "adaptive-ppm-viewport"]


class Viewport:
    """A ViewportSession fed by depsgraph updates, as Blender feeds an engine's view_update."""

    def __init__(self, scene, width=64, height=48):
        self.scene = scene
        self.redraws = 0
        self.session = ViewportSession(request_redraw=self._redraw)
        self.view = _camera_view(scene, width, height)
        bpy.app.handlers.depsgraph_update_post.append(self._on_update)
        self.session.update(bpy.context.evaluated_depsgraph_get(), self.view)

    def _redraw(self):
        self.redraws += 1

    def _on_update(self, scene, depsgraph):
        self.session.update(depsgraph, self.view)

    def change(self, edit):
        edit()
        bpy.context.evaluated_depsgraph_get()  # evaluates: Blender calls view_update from here

    def image(self, passes=1):
        """The latest image once it has `passes` passes (draw_image, as view_draw asks)."""
        deadline = time.monotonic() + WAIT_SECONDS
        while True:
            image, done = self.session.draw_image(self.view, self.scene)
            if image is not None and done >= passes:
                return image
            assert self.session.error is None, self.session.error
            assert time.monotonic() < deadline, "no viewport image"
            time.sleep(0.01)

    def finished_image(self):
        """The image once the worker has stopped by itself, with Viewport Passes passes exactly
        (it must not go past them on the way)."""
        deadline = time.monotonic() + WAIT_SECONDS
        self.image(passes=1)
        worker = self.session.worker
        while worker.running:
            assert worker.latest()[1] <= self.session.passes, "the viewport ran past Viewport Passes"
            assert time.monotonic() < deadline, "the viewport worker did not stop by itself"
            time.sleep(0.005)
        assert worker.error is None, worker.error
        image, passes = self.session.draw_image(self.view, self.scene)
        assert passes == self.session.passes == self.scene.adaptive_ppm.viewport_passes
        return image

    def close(self):
        if self._on_update in bpy.app.handlers.depsgraph_update_post:  # a file load drops it
            bpy.app.handlers.depsgraph_update_post.remove(self._on_update)
        self.session.stop()


@pytest.fixture
def viewport(empty_file):
    scene = build(scenes.cornell_box(glass_sphere=False), 8, 8, viewport_photons_per_pass=5000,
                  viewport_passes=0, threads=0)
    opened = Viewport(scene)
    yield opened
    opened.close()


def test_the_viewport_renders_its_view_and_refines_it(viewport):
    first = viewport.image(passes=1)
    assert first.shape == (48, 64, 4) and (first[..., :3].sum(axis=-1) > 0).mean() > 0.8
    later = viewport.image(passes=4)
    assert not np.array_equal(first, later), "later passes refine the image"
    assert viewport.redraws >= 4, "the worker asks for a redraw after each pass"


def _move_block():
    bpy.data.objects["block"].location.x -= 0.3


def _tint_a_material():
    material = bpy.data.objects["block"].active_material
    bsdf = next(n for n in material.node_tree.nodes if n.type == 'BSDF_DIFFUSE' or n.type == 'BSDF_PRINCIPLED')
    bsdf.inputs["Color" if bsdf.type == 'BSDF_DIFFUSE' else "Base Color"].default_value = (0.1, 0.9, 0.1, 1.0)


def _dim_the_light():
    for obj in bpy.data.objects:
        if obj.type == 'LIGHT':
            obj.data.energy *= 0.5
        elif obj.active_material is not None and "light" in obj.name:
            for node in obj.active_material.node_tree.nodes:
                if node.type == 'EMISSION':
                    node.inputs["Strength"].default_value *= 0.5


def _tint_the_world():
    background = next(n for n in bpy.context.scene.world.node_tree.nodes if n.type == 'BACKGROUND')
    background.inputs["Color"].default_value = (0.3, 0.1, 0.1, 1.0)


def _change_beta():
    bpy.context.scene.adaptive_ppm.beta = 2.5  # tags no depsgraph update: the next view_draw sees it


@pytest.fixture
def stopping_viewport(empty_file):
    """A viewport whose worker stops after 3 passes: images of equal pass counts compare."""
    scene = build(scenes.cornell_box(glass_sphere=False), 8, 8, viewport_photons_per_pass=5000,
                  viewport_passes=3, threads=0)
    opened = Viewport(scene)
    yield opened
    opened.close()


def test_a_session_with_viewport_passes_n_stops_after_n_passes(stopping_viewport):
    image = stopping_viewport.finished_image()  # asserts the pass count and that it never went past it
    assert image.shape == (48, 64, 4)
    assert stopping_viewport.session.draw_image(stopping_viewport.view, stopping_viewport.scene)[1] == 3


def test_a_restart_without_an_edit_gives_the_same_image(stopping_viewport):
    # The control of the edits below: the seed is fixed, so a restarted accumulation of the same
    # scene and view repeats its image bit for bit, and an image that differs after an edit
    # differs by the edit. (A view change and back: two restarts, the scene untouched.)
    before = stopping_viewport.finished_image()
    width, height, view_matrix, window_matrix = stopping_viewport.view
    moved = np.array(view_matrix)
    moved[2, 3] -= 0.2
    restarts = stopping_viewport.session.restarts
    stopping_viewport.view = region_view(width, height, moved, window_matrix)
    assert not np.array_equal(stopping_viewport.finished_image(), before), "the moved view renders differently"
    stopping_viewport.view = region_view(width, height, view_matrix, window_matrix)
    after = stopping_viewport.finished_image()
    assert stopping_viewport.session.restarts == restarts + 2
    assert np.array_equal(after, before), "the same scene and view restarted render a different image"


@pytest.mark.parametrize("edit", [_move_block, _tint_a_material, _dim_the_light, _tint_the_world, _change_beta])
def test_a_change_restarts_the_accumulation_without_reading_meshes_again(stopping_viewport, edit):
    viewport = stopping_viewport
    before = viewport.finished_image()
    restarts, reads = viewport.session.restarts, viewport.session.geometry.reads
    viewport.change(edit)
    after = viewport.finished_image()
    assert viewport.session.restarts > restarts, "the accumulation restarts"
    assert viewport.session.geometry.reads == reads, "no mesh is read again for this change"
    assert not np.array_equal(before, after), "the edit does not reach the image"
    # The whole edit, not part of it: the image is the one a viewport opened on the edited scene renders.
    fresh = Viewport(viewport.scene)
    try:
        assert np.array_equal(after, fresh.finished_image()), "the restarted image is not that of the edited scene"
    finally:
        fresh.close()


def _tag_the_scene():
    bpy.context.scene.update_tag()  # as a setting changed in a panel does: view_update sees the scene


def _viewport_photons():
    bpy.context.scene.adaptive_ppm.viewport_photons_per_pass = 3000


@pytest.mark.parametrize("setting, value", [("photons_per_pass", 12345), ("passes", 7), ("time_limit", 3.5),
                                            ("refresh_interval", 2.5)])
def test_a_final_render_setting_leaves_the_viewport_running(viewport, setting, value):
    viewport.image(passes=2)
    restarts, worker = viewport.session.restarts, viewport.session.worker
    viewport.change(lambda: (setattr(bpy.context.scene.adaptive_ppm, setting, value), _tag_the_scene()))
    viewport.image(passes=3)  # view_draw also compares the settings
    assert (viewport.session.restarts, viewport.session.worker) == (restarts, worker), \
        f"{setting} is not read by the viewport render, yet it restarted"


@pytest.mark.parametrize("edit", [_viewport_photons, _change_beta])
def test_a_viewport_setting_changed_in_a_panel_restarts_it(viewport, edit):
    viewport.image(passes=2)
    restarts = viewport.session.restarts
    viewport.change(lambda: (edit(), _tag_the_scene()))
    viewport.image(passes=1)
    assert viewport.session.restarts > restarts


def test_a_geometry_edit_reads_that_mesh_again(viewport):
    viewport.image(passes=1)
    reads = viewport.session.geometry.reads
    restarts = viewport.session.restarts

    def squash_block():
        mesh = bpy.data.objects["block"].data
        coordinates = np.empty(3 * len(mesh.vertices), np.float32)
        mesh.vertices.foreach_get("co", coordinates)
        mesh.vertices.foreach_set("co", coordinates * np.float32(0.5))
        mesh.update()
    viewport.change(squash_block)
    assert viewport.session.restarts > restarts
    assert viewport.session.geometry.reads == reads + 1, "exactly the edited mesh is read again"


def test_a_view_change_restarts_on_the_same_exported_scene(viewport):
    viewport.image(passes=2)
    exported, restarts = viewport.session.exported, viewport.session.restarts
    width, height, view_matrix, window_matrix = viewport.view
    moved = np.array(view_matrix)
    moved[2, 3] -= 0.2  # the user dollies the view; the scene is untouched
    viewport.view = region_view(width, height, moved, window_matrix)
    image = viewport.image(passes=1)
    assert viewport.session.restarts == restarts + 1
    assert viewport.session.exported is exported, "a view change exports nothing"
    assert image.shape == (48, 64, 4)


def test_twenty_start_stop_cycles_leave_no_thread_and_no_memory(empty_file):
    scene = build(scenes.cornell_box(glass_sphere=False), 8, 8, viewport_photons_per_pass=2000,
                  viewport_passes=0, threads=0)

    def cycle():
        opened = Viewport(scene, width=320, height=240)  # about 17 MB of renderer state each
        opened.image(passes=1)
        opened.close()
        assert not _worker_threads(), "stop() ends the worker"

    def resident_bytes():
        with open("/proc/self/statm") as statm:
            return int(statm.read().split()[1]) * 4096

    for _ in range(3):  # allocator warm-up
        cycle()
    start = resident_bytes()
    for _ in range(20):
        cycle()
    grown = resident_bytes() - start
    # A renderer left behind per cycle would grow 20 renderer states (the coarse pass's is 1/16 of one).
    # Under 2 states: less than a tenth of a state lost per cycle, while the allocator may keep a freed
    # state or so for reuse.
    import adaptive_ppm_native as native
    state = native.state_bytes_per_pixel(native.Settings(prompt_cancel=True)) * 320 * 240  # as the viewport's
    assert grown < 2 * state, f"resident memory grew by {grown / 2**20:.0f} MiB over 20 cycles " \
                              f"(a renderer's state is {state / 2**20:.0f} MiB)"


def test_stop_ends_a_running_pass_and_later_updates_do_nothing(viewport):
    viewport.image(passes=1)
    assert _worker_threads()
    viewport.session.stop()
    assert not _worker_threads()
    viewport.change(_move_block)
    assert viewport.session.worker is None and not _worker_threads()
    assert viewport.session.draw_image(viewport.view, viewport.scene) == (None, 0)


def test_the_first_image_is_a_coarse_pass_then_full_resolution_follows(viewport):
    from adaptive_ppm_addon.viewport import START_DIVISOR, ViewportWorker
    import adaptive_ppm_native as native
    session = viewport.session
    made, images = [], []

    def make_renderer(divisor):
        width, height = 64 // divisor, 48 // divisor
        keywords = dict(session.camera_keywords, resolution=(width, height))
        made.append(divisor)
        return native.Renderer(session.native_scene, native.Camera(**keywords), session.settings)

    worker = ViewportWorker(make_renderer, 3, lambda image, passes: images.append((image, passes)))
    deadline = time.monotonic() + WAIT_SECONDS
    while worker.running and time.monotonic() < deadline:
        time.sleep(0.01)
    assert worker.error is None, worker.error
    assert made == [START_DIVISOR, 1]
    shapes = [(image.shape, passes) for image, passes in images]
    assert shapes == [((12, 16, 4), 0), ((48, 64, 4), 1), ((48, 64, 4), 2), ((48, 64, 4), 3)]


def test_a_worker_that_fails_asks_for_a_redraw_that_shows_its_error(viewport):
    # A renderer that cannot be made (here: a camera of zero width, as an out-of-memory one would be)
    # ends the worker with its error, and it asks for a redraw at once: the viewport says it without
    # waiting for the user to move.
    from adaptive_ppm_addon.viewport import ViewportWorker
    import adaptive_ppm_native as native
    session = viewport.session
    images = []

    def make_renderer(divisor):
        keywords = dict(session.camera_keywords, resolution=(0, 48))
        return native.Renderer(session.native_scene, native.Camera(**keywords), session.settings)

    worker = ViewportWorker(make_renderer, 3, lambda image, passes: images.append((image, passes)))
    deadline = time.monotonic() + WAIT_SECONDS
    while worker.running and time.monotonic() < deadline:
        time.sleep(0.01)
    assert isinstance(worker.error, ValueError) and "camera.resolution" in str(worker.error), worker.error
    assert images == [(None, 0)]


def test_opening_a_file_stops_the_viewport(viewport):
    viewport.image(passes=1)
    assert _worker_threads()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert viewport.session.stopped and not _worker_threads()


def test_an_unusable_view_is_said_and_a_good_one_clears_it(viewport):
    viewport.image(passes=1)
    width, height, view_matrix, window_matrix = viewport.view
    viewport.view = region_view(0, height, view_matrix, window_matrix)  # a collapsed region
    assert viewport.session.draw_image(viewport.view, viewport.scene) == (None, 0)
    assert "empty" in viewport.session.error and not _worker_threads()
    viewport.change(_move_block)  # a scene change while the view is still unusable
    assert viewport.session.worker is None
    viewport.view = region_view(width, height, view_matrix, window_matrix)
    viewport.image(passes=1)  # asserts that no error is left
    assert viewport.session.error is None


class CallsBackBeforeItIsRecorded(viewport_module.ViewportWorker):
    """A worker whose first image reaches the session before its constructor returns: the order a
    fast first pass can take, made certain (its thread's callback has begun when __init__ returns)."""

    def __init__(self, make_renderer, passes, on_image):
        called = threading.Event()

        def on_image_first(image, count):
            called.set()
            on_image(image, count)
        super().__init__(make_renderer, passes, on_image_first)
        called.wait(WAIT_SECONDS)


def test_the_worker_can_stop_its_own_session(empty_file, monkeypatch):
    # Blender may free the engine while the worker holds its redraw request: stop() then runs
    # on the worker thread and must not wait for itself, even when that comes before the session
    # has recorded the worker (it then ran on forever, and its thread aborted the interpreter at exit).
    monkeypatch.setattr(viewport_module, "ViewportWorker", CallsBackBeforeItIsRecorded)
    scene = build(scenes.cornell_box(glass_sphere=False), 8, 8, viewport_photons_per_pass=2000,
                  viewport_passes=0, threads=0)
    holder = {}
    session = holder["session"] = ViewportSession(request_redraw=lambda: holder["session"].stop())
    session.update(bpy.context.evaluated_depsgraph_get(), _camera_view(scene, 32, 24))
    deadline = time.monotonic() + WAIT_SECONDS
    while not session.stopped and time.monotonic() < deadline:
        time.sleep(0.01)
    assert session.stopped
    while _worker_threads() and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not _worker_threads(), "the worker ended after stopping itself"
