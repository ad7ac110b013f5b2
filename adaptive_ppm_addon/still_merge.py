"""A still across workers (`farm --still-split K`): K independent renders of one frame with the
seeds seed, seed+1, ..., seed+K-1, merged per pixel as their mean weighted by the photons each
emitted. The renders are independent, so the merge keeps one render's bias and divides its
variance by about K (measure/still_split.py measures it).

The parts stay in `<output stem>.parts/` beside the output, each with a JSON file of its seed and
stats, so a rerun reuses finished parts. The merged EXR carries the seeds and the summed stats
in its header: `adaptive_ppm:seeds` ("3,4,5,6") and `adaptive_ppm:stats` (JSON).

OpenImageIO reads and writes the EXRs; it is imported only here, on the client.
"""
import json
import sys
from pathlib import Path

from . import farm, headless


def part_paths(output, count):
    folder = output.with_name(output.stem + ".parts")
    return [folder / f"part_{index + 1}_of_{count}.exr" for index in range(count)]


def read_rgba(path):
    import OpenImageIO as oiio
    buffer = oiio.ImageBuf(str(path))
    if buffer.has_error:
        raise OSError(f"cannot read {path}: {buffer.geterror()}")
    return buffer.spec(), buffer.get_pixels(oiio.FLOAT)


def merge(images, photons):
    """Per-pixel mean of the images weighted by the photons each render emitted (float64 sums)."""
    import numpy as np
    weights = np.asarray(photons, dtype=np.float64)
    if weights.sum() <= 0:
        raise ValueError("the parts emitted no photons: nothing to merge")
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
    """The merged image as a float EXR (ZIP), through a temporary name."""
    import OpenImageIO as oiio
    height, width, channels = pixels.shape
    spec = oiio.ImageSpec(width, height, channels, oiio.FLOAT)
    spec.channelnames = tuple(spec_of_part.channelnames)
    if spec_of_part.alpha_channel >= 0:
        spec.alpha_channel = spec_of_part.alpha_channel
    spec.attribute("compression", "zip")
    spec.attribute("adaptive_ppm:seeds", ",".join(str(seed) for seed in stats["seeds"]))
    spec.attribute("adaptive_ppm:stats", json.dumps(stats))
    partial = farm._partial_name(path)
    out = oiio.ImageOutput.create(str(partial))
    if out is None or not out.open(str(partial), spec):
        raise OSError(f"cannot write {path}: {oiio.geterror()}")
    written = out.write_image(pixels)
    out.close()
    if not written:
        raise OSError(f"cannot write {path}: {oiio.geterror()}")
    partial.replace(path)


def save_display_png(exr, png, scene):
    """The merged EXR as the `render` command's PNG beside it (bpy on the client), through a temporary name."""
    import bpy
    image = bpy.data.images.load(str(exr), check_existing=False)
    try:
        partial = farm._partial_name(png)
        headless.save_display_png(scene, partial, image)
        partial.replace(png)
    finally:
        bpy.data.images.remove(image)


def run_split(client, args, options, stream):
    """Render the K parts on the cluster (reusing finished ones), merge, write; the exit status."""
    import bpy
    output = Path(args.output).resolve()
    png = farm.png_beside(output)
    outputs = [output] if args.no_png else [output, png]
    if not args.overwrite and farm.complete(outputs):
        print(f"adaptive_ppm: {output} exists; --overwrite renders it again", file=stream, flush=True)
        return 0
    blend = str(Path(args.blend).resolve())
    parts, jobs = {}, []
    for index, path in enumerate(part_paths(output, args.still_split)):
        record = path.with_suffix(".json")
        if not args.overwrite and farm.complete([path, record]):
            parts[index] = json.loads(record.read_text())
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        jobs.append((f"part {index + 1}", farm.render_task, (blend, args.frame, str(path), options, index, False)))
    if parts:
        print(f"adaptive_ppm: reusing {len(parts)} finished part(s) in {part_paths(output, 1)[0].parent}",
              file=stream, flush=True)
    if jobs:
        results, failure = farm.run_tasks(client, jobs, stream, "parts")
        for key, result in results.items():
            farm.write_json(Path(result["output"]).with_suffix(".json"), result)
            parts[int(key.split()[1]) - 1] = result
        if failure:
            print(failure, file=sys.stderr, flush=True)
            return 1
    ordered = [parts[index] for index in range(args.still_split)]
    specs_and_images = [read_rgba(part["output"]) for part in ordered]
    stats = combined_stats(ordered)
    pixels = merge([image for _, image in specs_and_images], stats["part_photons_emitted"])
    write_merged(output, specs_and_images[0][0], pixels, stats)
    written = [str(output)]
    if not args.no_png:
        save_display_png(output, png, bpy.context.scene)
        written.append(str(png))
    print(f"adaptive_ppm: merged {len(ordered)} parts (seeds {stats['seeds'][0]}-{stats['seeds'][-1]}), "
          f"{stats['photons_emitted']:,} photons; wrote {', '.join(written)}", file=stream, flush=True)
    return 0
