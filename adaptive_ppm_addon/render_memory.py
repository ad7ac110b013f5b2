"""Whether a render fits in memory, checked before the native Renderer allocates anything.

An impossible resolution (20000x20000 needs over 40 GiB) would otherwise raise
std::bad_alloc inside Renderer(...) and take Blender down with it. The render
loop asks shortage() first and reports its message instead of rendering.

The sizes are the engine's, per pixel of the render region (the border crop,
if any), plus a fixed allowance for one batch of photons and each thread's tile
buffer; the tests hold them against what a real Renderer reports
(stats()["state_bytes_per_pixel"] and stats()["state_bytes"]). The state per
pixel is the engine's own figure (adaptive_ppm_native.state_bytes_per_pixel():
PixelStatistics, the error estimate's sums, and the pass's sums when a pass has
several photon batches or prompt_cancel), read for the render's own native
Settings, not copied, so it cannot drift; so is the tile buffer
(tile_buffer_bytes(width, height, settings)). A pass takes no per-pixel scratch.
"""
import os

from .native_module import import_native

# Photons are gathered in batches of 2^18 whatever the pass size: those photons
# and their hash grid (71 MiB measured at photons_per_pass >= 2^18), with margin.
NATIVE_PHOTON_BATCH_BYTES = 96 * 2**20
# float32 RGBA: the render loop's image, Blender's Combined pass, and the copy
# Blender makes to write the file.
IMAGE_BYTES_PER_PIXEL = 3 * 16
# Each per-pixel map pass: float32 in the render result and the loop's copy.
MAP_PASS_BYTES_PER_PIXEL = 2 * 4

GIB = 2**30


def region_size(camera_arrays):
    """(width, height) the Renderer allocates for: the border crop if any, else the frame."""
    crop = camera_arrays.get("crop")
    if crop is not None:
        x_min, y_min, x_max, y_max = crop
        return x_max - x_min, y_max - y_min
    return tuple(camera_arrays["resolution"])


def native_state_bytes_per_pixel(settings):
    """What a native Renderer of these settings (native.Settings) holds per pixel whatever the pass
    (the engine's own sizes: more with the error estimate, passes of several photon batches or
    prompt cancel)."""
    return import_native().state_bytes_per_pixel(settings)


def tile_buffers_bytes(width, height, settings):
    """The tile buffers of a width x height render: one per thread (the engine takes every core by default)."""
    return (os.cpu_count() or 1) * import_native().tile_buffer_bytes(width, height, settings)


def required_bytes(width, height, settings, map_passes=0):
    """Bytes a render of width x height pixels with these native.Settings and `map_passes` map passes
    needs at its peak."""
    per_pixel = (native_state_bytes_per_pixel(settings) + IMAGE_BYTES_PER_PIXEL + MAP_PASS_BYTES_PER_PIXEL * map_passes)
    return width * height * per_pixel + NATIVE_PHOTON_BATCH_BYTES + tile_buffers_bytes(width, height, settings)


def available_bytes(meminfo="/proc/meminfo"):
    """MemAvailable of the Linux kernel in bytes; None where it is not known (then nothing is checked)."""
    try:
        with open(meminfo, encoding="ascii") as lines:
            for line in lines:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024  # the kernel counts kB
    except (OSError, ValueError, IndexError):
        pass
    return None


def shortage(camera_arrays, settings, map_passes=0, available=None):
    """A message for the user if a render of these native.Settings cannot fit in the available
    memory, else None. `available` defaults to what the machine has now."""
    width, height = region_size(camera_arrays)
    needed = required_bytes(width, height, settings, map_passes)
    if available is None:
        available = available_bytes()
    if available is None or needed <= available:
        return None
    return (f"Adaptive PPM: {width}x{height} pixels need about {needed / GIB:.1f} GiB of memory, "
            f"but only {available / GIB:.1f} GiB is available: lower the resolution "
            f"(or Resolution %) or render a border region")


def allocation_failed(camera_arrays, settings, map_passes=0):
    """The message for a render whose memory ran out although shortage() let it start (another
    program took the memory, or the process is limited below what the machine has)."""
    width, height = region_size(camera_arrays)
    needed = required_bytes(width, height, settings, map_passes)
    return (f"Adaptive PPM: out of memory for {width}x{height} pixels (about {needed / GIB:.1f} GiB needed): "
            f"lower the resolution (or Resolution %), render a border region or free memory")
