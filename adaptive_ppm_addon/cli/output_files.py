"""The command line's output files: their names (frames, the PNG beside an EXR, temporary
partial names), making sure they can be written, and writing them so that a file with its final
name is always complete (written under a partial name, then renamed into place)."""
import contextlib
import hashlib
import json
import os
import re
import uuid
from pathlib import Path

# Output file extensions and their Blender file formats.
OUTPUT_FORMATS = {".exr": 'OPEN_EXR', ".png": 'PNG', ".tif": 'TIFF', ".tiff": 'TIFF', ".jpg": 'JPEG', ".jpeg": 'JPEG'}


# --- names ------------------------------------------------------------------------------------

def frame_path(template, frame):
    """The output of one frame (of `render` and `farm`), by Blender's '#' rule (BLI_path_frame)
    without bpy: the last run of '#' in the file name becomes the frame number, zero-padded to the
    run's length after any minus sign (C's "%.*d": -5 in '####' is -0005). A file name without
    '#' is the path as given (Blender would append digits; --frames asks for a '#')."""
    template = Path(template)
    runs = list(re.finditer(r"#+", template.name))
    if not runs:
        return template
    run = runs[-1]
    number = f"{'-' if frame < 0 else ''}{abs(frame):0{len(run[0])}d}"
    return template.with_name(template.name[:run.start()] + number + template.name[run.end():])


def png_beside(output):
    """The display PNG written beside an EXR output."""
    return Path(output).with_suffix(".png")


def expected_outputs(output, png):
    return [output, png_beside(output)] if png else [output]


def complete(outputs):
    """Outputs are complete when they all exist: they appear only by rename after a full write."""
    return all(path.is_file() and path.stat().st_size > 0 for path in outputs)


def partial_name(output):
    """A temporary name beside `output`, unique to this process and call (hidden, same suffix)."""
    output = Path(output)
    return output.with_name(f".{output.stem}.partial-{os.getpid()}-{uuid.uuid4().hex[:8]}{output.suffix}")


def glob_escape(text):
    return re.sub(r"([*?\[])", r"[\1]", text)


# --- clean-up ---------------------------------------------------------------------------------

def discard(*paths):
    """Remove files that may or may not exist (partial outputs of a failed write)."""
    for path in paths:
        with contextlib.suppress(OSError):
            Path(path).unlink()


def remove_partials(folder, stem):
    """Partial files of any process for the output named `stem` in `folder` (after a task retried),
    the PNG written beside a partial EXR through its own partial name ("..stem.partial-A.partial-B") too."""
    for pattern in (f".{glob_escape(stem)}.partial-*", f"..{glob_escape(stem)}.partial-*"):
        discard(*Path(folder).glob(pattern))


@contextlib.contextmanager
def written_through_partial(path):
    """Yields a partial name to write to; renamed to `path` when the block ends, removed if it raises."""
    partial = partial_name(path)
    try:
        yield partial
        os.replace(partial, path)
    except BaseException:
        discard(partial)
        raise


# --- checks and writers -----------------------------------------------------------------------

class OutputUnwritable(Exception):
    """The output cannot be written there; the message says why, in one line."""


def prepare_output(path):
    """Make the folder and check the file can be written, before rendering; remove an old file
    (its absence after the render tells that nothing was written)."""
    folder = path.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        blocking = next((p for p in [folder, *folder.parents] if p.exists() and not p.is_dir()), folder)
        raise OutputUnwritable(f"cannot write {path}: {blocking} is a file, not a folder")
    except OSError as error:
        raise OutputUnwritable(f"cannot create the folder {folder}: {error.strerror}")
    if path.is_dir():
        raise OutputUnwritable(f"cannot write {path}: it is a folder")
    try:
        with open(path, "ab"):
            pass
        path.unlink()
    except OSError as error:
        raise OutputUnwritable(f"cannot write {path}: {error.strerror}")


def set_output_format(scene, path, multilayer):
    """Blender's output format for `path` by its extension (EXR: 32-bit float, ZIP; multilayer
    to hold the per-pixel passes)."""
    settings = scene.render.image_settings
    suffix = Path(path).suffix.lower()
    if suffix == ".exr":
        if hasattr(settings, "media_type"):  # Blender 5.0: set before the file format
            settings.media_type = 'MULTI_LAYER_IMAGE' if multilayer else 'IMAGE'
        settings.file_format = 'OPEN_EXR_MULTILAYER' if multilayer else 'OPEN_EXR'
        settings.color_depth = '32'
        settings.exr_codec = 'ZIP'
    else:
        settings.file_format = OUTPUT_FORMATS[suffix]


def save_display_png(scene, png_path, image=None):
    """`image` (default: the render result) through the scene's view transform, as an 8-bit PNG
    (beside the EXR of `render`, and of `farm --still-split` for its merged EXR), through a partial name."""
    import bpy
    image = image if image is not None else bpy.data.images["Render Result"]
    settings = scene.render.image_settings
    saved = (getattr(settings, "media_type", None), settings.file_format, settings.color_depth)
    if saved[0] is not None:
        settings.media_type = 'IMAGE'
    settings.file_format = 'PNG'
    settings.color_depth = '8'
    try:
        with written_through_partial(png_path) as partial:
            image.save_render(str(partial), scene=scene)
    finally:
        if saved[0] is not None:
            settings.media_type = saved[0]
        settings.file_format, settings.color_depth = saved[1], saved[2]


def write_exr(path, pixels, like, attributes):
    """pixels (height, width, channels) float32 as a float EXR (ZIP), with the channel names and
    alpha channel of the OpenImageIO spec `like` and the string `attributes` in its header."""
    import OpenImageIO as oiio
    height, width, channels = pixels.shape
    spec = oiio.ImageSpec(width, height, channels, oiio.FLOAT)
    spec.channelnames = tuple(like.channelnames)
    if like.alpha_channel >= 0:
        spec.alpha_channel = like.alpha_channel
    spec.attribute("compression", "zip")
    for name, value in attributes.items():
        spec.attribute(name, value)
    with written_through_partial(path) as partial:
        out = oiio.ImageOutput.create(str(partial))
        if out is None or not out.open(str(partial), spec):
            raise OSError(f"cannot write {path}: {oiio.geterror()}")
        written = out.write_image(pixels)
        out.close()
        if not written:
            raise OSError(f"cannot write {path}: {oiio.geterror()}")


def write_json(path, data):
    with written_through_partial(path) as partial:
        Path(partial).write_text(json.dumps(data, indent=1))


def sha256(path):
    digest = hashlib.sha256()
    with open(path, "rb") as file:
        for block in iter(lambda: file.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
