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


def settings_of(final_gather=False, photons=None, **kw):
    """native.Settings with final gathering or not, photons_per_pass `photons` (None: the default)."""
    settings = native.Settings(indirect_light='FINAL_GATHER' if final_gather else 'PHOTONS', **kw)
    if photons:
        settings.photons_per_pass = photons
    return settings


@pytest.mark.parametrize("photons, prompt_cancel", [(None, False), (MANY_BATCHES, False), (None, True)])
@pytest.mark.parametrize("final_gather", [False, True])
@pytest.mark.parametrize("width, height", [(4, 4), (24, 16)])
def test_the_per_pixel_size_is_what_a_renderer_holds(width, height, final_gather, photons, prompt_cancel):
    # Before its first pass a Renderer holds only its per-pixel state (the photon buffers are
    # empty): its measured bytes per pixel are the figure the estimate reads. 64 bytes; 124 when the
    # pass's sums are kept per pixel (passes of several photon batches, or prompt cancel); none more
    # with final gathering (its points and their sums live per tile).
    spec = scenes.cornell_box()
    settings = settings_of(final_gather, photons, prompt_cancel=prompt_cancel)
    renderer = native.Renderer(spec.native_scene(), spec.native_camera(width, height), settings)
    stats = renderer.stats()
    assert stats["state_bytes"] == width * height * stats["state_bytes_per_pixel"]
    assert render_memory.native_state_bytes_per_pixel(renderer.settings) == stats["state_bytes_per_pixel"]
    assert stats["state_bytes_per_pixel"] == (124 if photons or prompt_cancel else 64)
    estimating = settings_of(final_gather, photons, prompt_cancel=prompt_cancel, error_estimate=True)
    assert render_memory.native_state_bytes_per_pixel(estimating) > stats["state_bytes_per_pixel"]
    assert (render_memory.required_bytes(width, height, settings) - render_memory.required_bytes(0, 0, settings)
            == width * height * (stats["state_bytes_per_pixel"] + render_memory.IMAGE_BYTES_PER_PIXEL)
            + render_memory.tile_buffers_bytes(width, height, settings))


@pytest.mark.parametrize("photons", [2000, MANY_BATCHES])
@pytest.mark.parametrize("final_gather", [False, True])
def test_a_pass_keeps_no_visible_point_per_pixel(final_gather, photons):
    # A pass's visible points (and, with one batch, its sums) live a few rows at a time, in one buffer
    # per thread: two images of one width (wider than a tile, so one row per tile) and different heights
    # differ after a pass by their per-pixel state alone. (Photons do not depend on the camera, nor does
    # their grid's size.)
    width, held = 3000, {}
    settings = settings_of(final_gather, photons, threads=1, initial_radius=0.05)
    for height in (8, 40):
        spec = scenes.cornell_box()
        renderer = native.Renderer(spec.native_scene(), spec.native_camera(width, height), settings)
        assert renderer.run_pass()
        held[height] = renderer.stats()["state_bytes"]
    assert held[40] - held[8] == 32 * width * native.state_bytes_per_pixel(settings)


@pytest.mark.parametrize("width, height", [(24, 16), (24, 200), (3000, 16)])
def test_the_tile_buffer_is_what_a_pass_adds_without_photons(width, height):
    # Direct light only traces no photons: after a pass on one thread the renderer holds its
    # per-pixel state and one tile buffer, of the size the memory check reads: whole rows of about
    # 2048 pixels (one row at least, the image's rows at most).
    spec = scenes.cornell_box()
    settings = native.Settings(max_bounces=0, threads=1)
    renderer = native.Renderer(spec.native_scene(), spec.native_camera(width, height), settings)
    assert renderer.run_pass()
    assert renderer.stats()["state_bytes"] == (width * height * native.state_bytes_per_pixel(settings)
                                               + native.tile_buffer_bytes(width, height, settings))
    rows = min(height, max(1, 2048 // width))
    # A visible point and the pass's sums per pixel of a tile; final gathering adds a second point, and
    # passes whose sums are kept per pixel keep them there instead.
    per_pixel = native.tile_buffer_bytes(1, 1)
    point = native.tile_buffer_bytes(1, 1, settings_of(final_gather=True, direct_light='SAMPLED')) - per_pixel
    kept_per_pixel = [settings_of(photons=MANY_BATCHES), settings_of(prompt_cancel=True)]
    sums = per_pixel - native.tile_buffer_bytes(1, 1, kept_per_pixel[0])
    assert point > 0 and sums > 0
    assert native.tile_buffer_bytes(width, height) == rows * width * per_pixel
    for kept in kept_per_pixel:
        assert native.tile_buffer_bytes(width, height, kept) == rows * width * point
        assert native.state_bytes_per_pixel(kept) == native.state_bytes_per_pixel() + sums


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
    estimate = render_memory.required_bytes(size, size, renderer.settings)
    assert held <= estimate < 3 * held + size * size * 1024


def test_shortage_says_what_it_would_need():
    arrays, settings = {"resolution": (20000, 20000), "crop": None}, native.Settings()
    needed = render_memory.required_bytes(20000, 20000, settings)
    assert render_memory.shortage(arrays, settings, available=needed) is None
    message = render_memory.shortage(arrays, settings, available=needed // 2)
    assert f"{needed / 2**30:.1f} GiB" in message and "20000x20000" in message
    # A border region allocates only its pixels.
    border = {"resolution": (20000, 20000), "crop": (0, 0, 100, 50)}
    assert render_memory.region_size(border) == (100, 50)
    assert render_memory.shortage(border, settings, available=needed // 2) is None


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
