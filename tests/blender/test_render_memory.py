"""If this fails, an impossible resolution crashes Blender again (std::bad_alloc in Renderer(...),
then a segfault), or the memory estimate no longer covers what the engine allocates."""
import bpy
import numpy as np
import pytest

import adaptive_ppm_native as native
from adaptive_ppm_addon import engine, render_memory
from conftest import build, scenes

# 65536 is Blender's largest resolution: 4.3e9 pixels need over a terabyte.
IMPOSSIBLE = 65536


MANY_BATCHES = native.PHOTON_BATCH + 1  # a pass of two batches keeps its sums per pixel


@pytest.mark.parametrize("photons", [None, MANY_BATCHES])
@pytest.mark.parametrize("final_gather", [False, True])
@pytest.mark.parametrize("width, height", [(4, 4), (24, 16)])
def test_the_per_pixel_size_is_what_a_renderer_holds(width, height, final_gather, photons):
    # Before its first pass a Renderer holds only its per-pixel state (the photon buffers are
    # empty): its measured bytes per pixel are the figure the estimate reads. 64 bytes, more with
    # passes of several photon batches (their sums), none more with final gathering (its points
    # and their sums live per tile).
    spec = scenes.cornell_box()
    settings = native.Settings(indirect_light='FINAL_GATHER' if final_gather else 'PHOTONS', error_estimate=False)
    if photons:
        settings.photons_per_pass = photons
    renderer = native.Renderer(spec.native_scene(), spec.native_camera(width, height), settings)
    stats = renderer.stats()
    assert stats["state_bytes"] == width * height * stats["state_bytes_per_pixel"]
    assert render_memory.native_state_bytes_per_pixel(False, photons) == stats["state_bytes_per_pixel"]
    assert stats["state_bytes_per_pixel"] == (64 if photons is None else 124)
    assert (render_memory.native_state_bytes_per_pixel(True, photons)
            > render_memory.native_state_bytes_per_pixel(False, photons))
    assert (render_memory.required_bytes(width, height, final_gather=final_gather, error_estimate=False,
                                         photons_per_pass=photons)
            - render_memory.required_bytes(0, 0, final_gather=final_gather, error_estimate=False,
                                           photons_per_pass=photons)) == width * height * (
        stats["state_bytes_per_pixel"] + render_memory.IMAGE_BYTES_PER_PIXEL) + render_memory.tile_buffers_bytes(
            width, height, final_gather, photons)


@pytest.mark.parametrize("photons", [2000, MANY_BATCHES])
@pytest.mark.parametrize("final_gather", [False, True])
def test_a_pass_keeps_no_visible_point_per_pixel(final_gather, photons):
    # A pass's visible points (and, with one batch, its sums) live a few rows at a time, in one buffer
    # per thread: two images of one width (wider than a tile, so one row per tile) and different heights
    # differ after a pass by their per-pixel state alone. (Photons do not depend on the camera, nor does
    # their grid's size.)
    width, held = 3000, {}
    for height in (8, 40):
        spec = scenes.cornell_box()
        settings = native.Settings(photons_per_pass=photons, threads=1, initial_radius=0.05,
                                   indirect_light='FINAL_GATHER' if final_gather else 'PHOTONS')
        renderer = native.Renderer(spec.native_scene(), spec.native_camera(width, height), settings)
        assert renderer.run_pass()
        held[height] = renderer.stats()["state_bytes"]
    assert held[40] - held[8] == 32 * width * native.state_bytes_per_pixel(photons_per_pass=photons)


@pytest.mark.parametrize("width, height", [(24, 16), (24, 200), (3000, 16)])
def test_the_tile_buffer_is_what_a_pass_adds_without_photons(width, height):
    # Direct light only traces no photons: after a pass on one thread the renderer holds its
    # per-pixel state and one tile buffer, of the size the memory check reads: whole rows of about
    # 2048 pixels (one row at least, the image's rows at most).
    spec = scenes.cornell_box()
    renderer = native.Renderer(spec.native_scene(), spec.native_camera(width, height),
                               native.Settings(max_bounces=0, threads=1))
    assert renderer.run_pass()
    assert renderer.stats()["state_bytes"] == (width * height * native.state_bytes_per_pixel()
                                               + native.tile_buffer_bytes(width, height))
    rows = min(height, max(1, 2048 // width))
    # A visible point and the pass's sums per pixel of a tile; final gathering adds a second point, and
    # passes of several batches keep their sums per pixel instead.
    per_pixel = native.tile_buffer_bytes(1, 1)
    point = native.tile_buffer_bytes(1, 1, True) - per_pixel
    sums = per_pixel - native.tile_buffer_bytes(1, 1, photons_per_pass=MANY_BATCHES)
    assert point > 0 and sums > 0
    assert native.tile_buffer_bytes(width, height) == rows * width * per_pixel
    assert native.tile_buffer_bytes(width, height, True) == rows * width * (per_pixel + point)
    assert native.tile_buffer_bytes(width, height, False, MANY_BATCHES) == rows * width * point
    assert native.state_bytes_per_pixel(False, MANY_BATCHES) == native.state_bytes_per_pixel(False) + sums


@pytest.mark.parametrize("final_gather", [False, True])
@pytest.mark.parametrize("size", [32, 128])
def test_the_estimate_covers_what_a_renderer_holds_after_a_pass(size, final_gather):
    # One million photons per pass: more than one gather batch, so the photon memory is at its bound
    # (with final gathering, the caustic photons' own grid too).
    spec = scenes.cornell_box()
    renderer = native.Renderer(spec.native_scene(), spec.native_camera(size, size),
                               native.Settings(photons_per_pass=1_000_000, threads=2,
                                               indirect_light='FINAL_GATHER' if final_gather else 'PHOTONS'))
    assert renderer.run_pass()
    image = np.zeros((size, size, 4), np.float32)  # the render loop's own buffer
    held = renderer.stats()["state_bytes"] + image.nbytes
    estimate = render_memory.required_bytes(size, size, final_gather=final_gather)
    assert held <= estimate < 3 * held + size * size * 1024


def test_shortage_says_what_it_would_need():
    arrays = {"resolution": (20000, 20000), "crop": None}
    needed = render_memory.required_bytes(20000, 20000)
    assert render_memory.shortage(arrays, available=needed) is None
    message = render_memory.shortage(arrays, available=needed // 2)
    assert f"{needed / 2**30:.1f} GiB" in message and "20000x20000" in message
    # A border region allocates only its pixels.
    border = {"resolution": (20000, 20000), "crop": (0, 0, 100, 50)}
    assert render_memory.region_size(border) == (100, 50)
    assert render_memory.shortage(border, available=needed // 2) is None


def test_available_memory_is_read_from_meminfo(tmp_path):
    meminfo = tmp_path / "meminfo"
    meminfo.write_text("MemTotal:       16000000 kB\nMemFree:         1000000 kB\nMemAvailable:    8000000 kB\n")
    assert render_memory.available_bytes(str(meminfo)) == 8000000 * 1024
    assert render_memory.available_bytes(str(tmp_path / "absent")) is None
    assert render_memory.available_bytes() > 0  # this machine's, read from /proc/meminfo


def test_an_impossible_resolution_is_refused_in_blender_before_allocating(empty_file, tmp_path):
    scene = build(scenes.cornell_box(), IMPOSSIBLE, IMPOSSIBLE, passes=1, photons_per_pass=100)
    scene.render.filepath = str(tmp_path / "big.exr")
    engine.last_render_stats.clear()
    try:
        bpy.ops.render.render(write_still=True)
    except RuntimeError as error:  # the engine's self.report({'ERROR'}) fails the operator
        assert "GiB" in str(error)
    assert "GiB of memory" in engine.last_render_stats["error"]
    assert f"{IMPOSSIBLE}x{IMPOSSIBLE}" in engine.last_render_stats["error"]
    assert not (tmp_path / "big.exr").exists()
