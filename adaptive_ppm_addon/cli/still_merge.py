"""A still across workers (`farm --still-split K`): K independent renders of one frame with the
seeds seed, seed+1, ..., seed+K-1, merged per pixel as their mean weighted by the photons each
emitted (by the passes each ran if none emitted photons). The renders are independent, so the
merge keeps one render's bias and divides its variance by about K (measure/still_split.py measures
it).

The parts stay in `<output stem>.parts/` beside the output, each with a JSON file of its seed and
stats, so a rerun reuses finished parts. The merged EXR carries the seeds and the summed stats
in its header: `adaptive_ppm:seeds` ("3,4,5,6") and `adaptive_ppm:stats` (JSON).

OpenImageIO reads the EXRs here and writes them (output_files.write_exr), imported only when
called, on the client.
"""
import json

from .output_files import save_display_png, write_exr


def part_paths(output, count):
    folder = output.with_name(output.stem + ".parts")
    return [folder / f"part_{index + 1}_of_{count}.exr" for index in range(count)]


def read_rgba(path):
    import OpenImageIO as oiio
    buffer = oiio.ImageBuf(str(path))
    if buffer.has_error:
        raise OSError(f"cannot read {path}: {buffer.geterror()}")
    return buffer.spec(), buffer.get_pixels(oiio.FLOAT)


def merge(images, photons, passes):
    """Per-pixel mean of the images weighted by the photons each render emitted (float64 sums), or by the
    passes each ran where none emitted any (Max Bounces 0 with sampled direct light: no photons are
    traced, and each pass is one light sample a pixel)."""
    import numpy as np
    weights = np.asarray(photons, dtype=np.float64)
    if weights.sum() <= 0:
        weights = np.asarray(passes, dtype=np.float64)
    if weights.sum() <= 0:
        raise ValueError("the parts ran no pass: nothing to merge")
    total = sum(weight * np.asarray(image, dtype=np.float64) for weight, image in zip(weights, images))
    return (total / weights.sum()).astype(np.float32)


def combined_stats(parts):
    """Seeds and stats of the parts, and their sums, for the merged file's header."""
    return {
        "parts": len(parts),
        "seeds": [part["seed"] for part in parts],
        "photons_emitted": sum(part["stats"].get("photons_emitted", 0) for part in parts),
        "passes": sum(part["stats"].get("passes", 0) for part in parts),
        "render_seconds": sum(part["stats"].get("render_seconds", 0.0) for part in parts),
        "part_photons_emitted": [part["stats"].get("photons_emitted", 0) for part in parts],
        "part_passes": [part["stats"].get("passes", 0) for part in parts],
    }


def write_merged(path, spec_of_part, pixels, stats):
    """The merged image as a float EXR, its parts' seeds and summed stats in the header."""
    write_exr(path, pixels, spec_of_part, {"adaptive_ppm:seeds": ",".join(str(seed) for seed in stats["seeds"]),
                                           "adaptive_ppm:stats": json.dumps(stats)})


def save_merged_png(exr, png, scene):
    """The merged EXR as the `render` command's PNG beside it (bpy on the client)."""
    import bpy
    image = bpy.data.images.load(str(exr), check_existing=False)
    try:
        save_display_png(scene, png, image)
    finally:
        bpy.data.images.remove(image)
