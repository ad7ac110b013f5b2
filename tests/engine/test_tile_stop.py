"""If these fail, Noise Threshold's per-tile stop (Settings.tile_stop_threshold, error_estimate.h) does not do
what it says: tiles stop before their estimate exists, a stopped tile's pixels go on changing or read other
than the render had when it stopped, the tiles stopped depend on the thread count, or a render with nothing
lit never ends its tiles."""
import numpy as np
import pytest

import ppm_testlib
from ppm_testlib import SceneBuilder, camera, centered_quad, frame_looking, ppm, read_image, read_map

RES = 64
TILE = 16
MIN_PASSES = 16  # error_estimate.h, kTileStopMinPasses


def settings(**kw):
    """The tile stop reads the error estimate's sums, which a Renderer keeps only when asked."""
    return ppm_testlib.settings(error_estimate=True, **kw)


def view_camera():
    return camera(frame_looking((0, 0, 5), (0, 0, -1)), (RES, RES), projection="ORTHOGRAPHIC", ortho_scale=3.0)


def penumbra_scene(lit=True, power=150.0):
    """A plane under an area light with a square between them: a shadow and its penumbra across some tiles,
    flat light on others (tiles of unequal noise)."""
    b = SceneBuilder()
    m = b.material("DIFFUSE", color=(0.8, 0.8, 0.8))
    b.mesh(*centered_quad((0, 0, 0), (3, 0, 0), (0, 3, 0)), m)
    b.mesh(*centered_quad((-0.4, 0.3, 0.6), (0.35, 0, 0), (0, 0.35, 0)), m)
    if lit:
        b.light("AREA", frame_looking((0.0, 0.0, 1.5), (0, 0, -1)), power, area_size=(0.8, 0.8))
    return b.build()


def renderer(scene, threshold, threads=0, seed=3):
    return ppm.Renderer(scene, view_camera(), settings(photons_per_pass=20000, seed=seed, threads=threads,
                                                       tile_stop_threshold=threshold))


def tiles_of(image):
    """(tiles down, tiles across, TILE, TILE, ...) views of an image."""
    return image.reshape(RES // TILE, TILE, RES // TILE, TILE, *image.shape[2:]).swapaxes(1, 2)


def test_the_threshold_is_validated():
    for bad in (-0.01, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="tile_stop_threshold"):
            ppm.Renderer(penumbra_scene(), view_camera(), settings(tile_stop_threshold=bad))


def test_no_tile_stops_before_the_estimate_then_a_stopped_tile_keeps_the_image_it_had():
    # A threshold every tile meets: nothing stops before pass 16; after it, every tile has stopped, and
    # the image, its alpha and its error map stay what an unstopped render had at pass 16.
    scene = penumbra_scene()
    tiled, uniform = renderer(scene, 10.0), renderer(scene, 0.0)
    for n in range(1, MIN_PASSES):
        assert tiled.run_pass() and uniform.run_pass()
        assert tiled.stats()["tiles_stopped"] == 0, n
    assert tiled.run_pass() and uniform.run_pass()
    stats = tiled.stats()
    assert stats["tiles"] == (RES // TILE) ** 2 and stats["tiles_stopped"] == stats["tiles"]
    for _ in range(8):
        assert tiled.run_pass()
    assert tiled.stats()["camera_rays"] == stats["camera_rays"]  # no camera path after the stop
    assert np.array_equal(read_image(tiled), read_image(uniform))
    assert np.array_equal(read_map(tiled, "error"), read_map(uniform, "error"))
    assert tiled.error_estimate() == uniform.error_estimate()


def run_and_record(scene, threshold, threads, passes):
    """The tiles stopped after each pass, and each pass's image."""
    r = renderer(scene, threshold, threads)
    stopped, images = [], []
    for _ in range(passes):
        assert r.run_pass()
        stopped.append(r.stats()["tiles_stopped"])
        images.append(read_image(r))
    return r, stopped, images


def threshold_below_the_image_at_the_first_stop(scene, factor=0.3):
    """A threshold under the image's relative error at pass 16 (measured: at 0.3 of it, no tile stops at
    pass 16, 9 of the 16 by pass 48)."""
    probe = renderer(scene, 0.0)
    for _ in range(MIN_PASSES):
        probe.run_pass()
    return factor * probe.error_estimate()["relative"]


def test_tiles_of_unequal_noise_stop_apart_and_stopped_ones_stand_still():
    scene = penumbra_scene()
    r, stopped, images = run_and_record(scene, threshold_below_the_image_at_the_first_stop(scene), 0, 48)
    assert 0 < stopped[-1] < r.stats()["tiles"], stopped
    # After each pass, the tiles that no longer change (their pixels equal to the last image's) are
    # exactly the tiles stopped by then: a stopped tile stands still, a running one moves on.
    last = tiles_of(images[-1])
    for n, image in enumerate(images[:-1], start=1):
        standing = np.all(tiles_of(image) == last, axis=(2, 3, 4)).sum()
        assert standing == stopped[n - 1], (n, standing, stopped)


def test_the_tiles_stopped_do_not_depend_on_the_thread_count():
    scene = penumbra_scene()
    threshold = threshold_below_the_image_at_the_first_stop(scene)
    _, stopped_1, images_1 = run_and_record(scene, threshold, 1, 40)
    _, stopped_2, images_2 = run_and_record(scene, threshold, 2, 40)
    assert stopped_1 == stopped_2 and stopped_1[-1] > 0
    assert np.array_equal(images_1[-1], images_2[-1])


def test_while_nothing_is_lit_no_tile_stops():
    # Photons may still find what is dark so far: a render with nothing lit stops no tile (Passes and
    # Time Limit end it).
    r = renderer(penumbra_scene(lit=False), 0.01)
    for _ in range(MIN_PASSES + 4):
        assert r.run_pass()
    assert r.stats()["tiles_stopped"] == 0 and r.stats()["tiles_lit"] == 0


def test_unlit_tiles_stop_once_every_lit_one_has():
    # A camera that sees the plane in its left quarter only: the other tiles see the black world.
    scene = penumbra_scene()
    cam = camera(frame_looking((3.75, 0, 5), (0, 0, -1)), (RES, RES), projection="ORTHOGRAPHIC", ortho_scale=3.0)
    r = ppm.Renderer(scene, cam, settings(photons_per_pass=20000, seed=3, tile_stop_threshold=0.005))
    history = []
    for _ in range(MIN_PASSES + 32):  # (measured: the lit tiles stop at about pass 32)
        assert r.run_pass()
        s = r.stats()
        history.append((s["tiles_stopped"], s["tiles_lit"]))
    lit = history[-1][1]
    assert 0 < lit < r.stats()["tiles"], history
    # No unlit tile stops while a lit one runs: the count passes the lit tiles' only when all have.
    assert all(stopped <= lit or stopped == r.stats()["tiles"] for stopped, _ in history), history
    assert history[-1][0] == r.stats()["tiles"], history


def test_the_tiles_stopped_do_not_depend_on_the_brightness():
    # The rule is relative: the same scene 10^5 times brighter, at the same threshold, stops the same
    # tiles at about the same passes (the plan's kappa scales with 1 / brightness, and must be found
    # there too; measured: a search that never looked below kappa 1/4 stopped no tile in 40 passes).
    # Not bitwise: float32 rounding moves a tile whose plan is at the edge by a pass.
    histories = []
    for power in (150.0, 1.5e7):
        scene = penumbra_scene(power=power)
        threshold = threshold_below_the_image_at_the_first_stop(scene)
        _, stopped, _ = run_and_record(scene, threshold, 0, 40)
        histories.append(stopped)
    dim, bright = histories
    first_stop = lambda h: next(n for n, count in enumerate(h) if count > 0)
    assert dim[-1] > 0 and bright[-1] > 0, histories
    assert first_stop(dim) == first_stop(bright) and abs(dim[-1] - bright[-1]) <= 1, histories
