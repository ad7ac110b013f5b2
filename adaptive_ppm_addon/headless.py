"""Rendering without the user interface: shared by the `blender -b -P` script and `python -m`.

In a Blender binary (a classic add-on, Blender 3.4+):
    blender -b scene.blend -P adaptive_ppm_addon/headless.py -- [--beta 0.7 --passes 100
        --photons 100000 --output out.exr ...]
    (or with Blender's own -a / -f after the script: it sets the scene up, Blender renders)
With the bpy module:
    python -m adaptive_ppm_addon render [scene.blend] -o out.exr [options]
Without a .blend, the built-in Cornell box is rendered. Both render the current
frame (or --frame N, or --frames A-B in one process; '#' in the output name
becomes the frame number, as in Blender), write the output (EXR, or any format
by its extension) and, beside an EXR, a PNG through the scene's view transform.
Options are checked against the ranges of the scene.adaptive_ppm settings
(exit status 2 with the valid range, where Blender would clamp silently); a
render that cannot happen exits with status 1 and a one-line message.

Only the standard library is imported at the top: run as a script by Blender,
this file first puts the checkout on sys.path, then imports the add-on.
"""
import argparse
import atexit
import importlib
import os
import re
import sys
from pathlib import Path

ADDON_PACKAGE = "adaptive_ppm_addon"
ENGINE_ID = 'ADAPTIVE_PPM'


def _number(kind):
    """An argparse type: an int or a float (its range is checked later, against the settings)."""
    def parse(text):
        try:
            return kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {'an integer' if kind is int else 'a number'}, got {text!r}")
    return parse


def add_render_options(parser):
    """The options, named like scene.adaptive_ppm settings."""
    parser.add_argument("-o", "--output", required=True, type=_output_path,
                        help="output file: " + ", ".join(OUTPUT_FORMATS) + "; '#' in the name becomes the "
                             "frame number (frame_####.exr: frame_0002.exr)")
    alpha_choice = parser.add_mutually_exclusive_group()
    alpha_choice.add_argument("--beta", type=_number(float), help="adaptive alpha strength (0 = standard PPM)")
    alpha_choice.add_argument("--alpha", type=_number(float), help="fixed alpha for every pixel (alpha mode FIXED)")
    parser.add_argument("--passes", type=_number(int),
                        help="number of passes (0 = until the time limit; with only --time-limit given: 0)")
    parser.add_argument("--photons", type=_number(int), help="photons per pass")
    parser.add_argument("--time-limit", type=_number(float),
                        help="seconds (0 = no limit); alone, it renders for this long whatever the pass count")
    parser.add_argument("--noise-threshold", type=_number(float),
                        help="stop once the estimated relative error is below this (0 = off); --passes and "
                             "--time-limit still stop it if they come first (Render > Sampling > Noise Threshold)")
    parser.add_argument("--seed", type=_number(int))
    parser.add_argument("--direct-light", choices=("sampled", "photons"),
                        help="direct light by light sampling (default) or from photons only")
    parser.add_argument("--indirect-light", choices=("photons", "final_gather"),
                        help="indirect light from the photons around each pixel (default) or by final "
                             "gathering (needs sampled direct light)")
    parser.add_argument("--threads", type=_number(int), help="0 = all cores")
    parser.add_argument("--resolution", type=_resolution, metavar="WxH", help="e.g. 640x480 (percentage 100)")
    frames = parser.add_mutually_exclusive_group()
    frames.add_argument("--frame", type=_number(int), help="frame to render (default: the current frame)")
    frames.add_argument("--frames", type=_frame_range, metavar="A-B",
                        help="render frames A to B in one process (the output name needs '#')")
    parser.add_argument("--maps", action="store_true",
                        help="add the per-pixel passes (alpha, radius, gradient, photon count, error); "
                             "the EXR output becomes multilayer (EXR only)")
    parser.add_argument("--denoise", action="store_true",
                        help="denoise the final image with OpenImageDenoise, guided by the engine's albedo and "
                             "normal (Render > Sampling > Denoise)")
    parser.add_argument("--no-png", action="store_true", help="do not write the PNG beside an EXR")
    return parser


# Options that set a scene.adaptive_ppm property of the same meaning: option -> property.
SETTING_OPTIONS = {"beta": "beta", "alpha": "alpha", "passes": "passes", "photons": "photons_per_pass",
                   "time_limit": "time_limit", "noise_threshold": "noise_threshold", "seed": "seed",
                   "threads": "threads"}


# Output file extensions and their Blender file formats.
OUTPUT_FORMATS = {".exr": 'OPEN_EXR', ".png": 'PNG', ".tif": 'TIFF', ".tiff": 'TIFF', ".jpg": 'JPEG', ".jpeg": 'JPEG'}


def _output_path(text):
    if Path(text).suffix.lower() not in OUTPUT_FORMATS:
        raise argparse.ArgumentTypeError(
            f"unsupported output extension {Path(text).suffix!r} (use {', '.join(OUTPUT_FORMATS)})")
    return text


def _resolution(text):
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"resolution must be WIDTHxHEIGHT, got {text!r}")
    return width, height


def _frame_range(text):
    match = re.fullmatch(r"(-?\d+)-(-?\d+)", text.strip())
    if match is None or int(match[1]) > int(match[2]):
        raise argparse.ArgumentTypeError(f"expected FIRST-LAST with FIRST <= LAST, e.g. 1-250, got {text!r}")
    return int(match[1]), int(match[2])


def _shown(value):
    return str(value) if isinstance(value, int) else f"{value:.6g}"


def _range_text(prop):
    """'0.01 to 0.99' or '>= 0' for an RNA int or float property (no upper bound said if it is none)."""
    if prop.type == 'FLOAT':
        low, high = (float(f"{bound:.6g}") for bound in (prop.hard_min, prop.hard_max))  # float32 to as written
        return f">= {_shown(low)}" if high >= 3.0e38 else f"{_shown(low)} to {_shown(high)}"
    return f"{prop.hard_min} to {prop.hard_max}"


def check_options(parser, args):
    """Refuse what Blender would clamp or drop silently (parser.error: exit status 2).
    The ranges are those of the property definitions, read from the registered add-on."""
    import bpy
    settings_properties = bpy.types.Scene.bl_rna.properties["adaptive_ppm"].fixed_type.properties
    checks = [(f"--{option.replace('_', '-')}", getattr(args, option), settings_properties[name])
              for option, name in SETTING_OPTIONS.items()]
    render_properties = bpy.types.RenderSettings.bl_rna.properties
    if args.resolution is not None:
        checks += [("--resolution", args.resolution[0], render_properties["resolution_x"]),
                   ("--resolution", args.resolution[1], render_properties["resolution_y"])]
    frame_property = bpy.types.Scene.bl_rna.properties["frame_current"]
    checks += [("--frame", args.frame, frame_property)]
    if args.frames is not None:
        checks += [("--frames", frame, frame_property) for frame in args.frames]
    for option, value, prop in checks:
        if value is not None and not prop.hard_min <= value <= prop.hard_max:
            parser.error(f"argument {option}: {_shown(value)} is out of range ({prop.name}: {_range_text(prop)})")
    if args.indirect_light == "final_gather" and args.direct_light == "photons":
        parser.error("argument --indirect-light: final_gather reads the photons beside sampled direct light; "
                     "with --direct-light photons the photons carry all the light")
    output = Path(args.output)
    if args.maps and output.suffix.lower() != ".exr":
        parser.error(f"argument --maps: the per-pixel passes need an .exr output (layers of a multilayer "
                     f"EXR); {output.suffix} has no room for them")
    if args.frames is not None and args.frames[0] != args.frames[1] and "#" not in output.name:
        parser.error("argument --frames: put '#' in the output name where the frame number goes "
                     "(e.g. frame_####.exr), else every frame overwrites one file")


def _registered_engine():
    import bpy
    return any(getattr(e, "bl_idname", None) == ENGINE_ID and getattr(e, "is_registered", False)
               for e in bpy.types.RenderEngine.__subclasses__())


def _engine_module():
    """The engine module of whichever copy of the add-on is registered (extension or checkout)."""
    import bpy
    for engine_class in bpy.types.RenderEngine.__subclasses__():
        if getattr(engine_class, "bl_idname", None) == ENGINE_ID and getattr(engine_class, "is_registered", False):
            return sys.modules[engine_class.__module__]
    raise RuntimeError("the Adaptive PPM engine is not registered")


def _addon_module(name):
    """A module of the registered copy of the add-on, e.g. "export.report"."""
    return importlib.import_module(_engine_module().__package__ + "." + name)


def ensure_addon_enabled():
    """Enable the add-on: an installed copy (extension or classic) if there is one, else this checkout."""
    if _registered_engine():
        return
    import addon_utils
    installed = [m.__name__ for m in addon_utils.modules()
                 if m.__name__ == ADDON_PACKAGE or m.__name__.endswith(".adaptive_ppm")]
    for module_name in installed:
        addon_utils.enable(module_name, default_set=False)
        if _registered_engine():
            return
    checkout = str(Path(__file__).resolve().parent.parent)
    if checkout not in sys.path:
        sys.path.insert(0, checkout)
    package = importlib.import_module(ADDON_PACKAGE)
    package.register()
    # The bpy 4.2 module crashes at exit while Python classes (panels, engines) are
    # registered; Blender 3.4 may have unregistered them itself by then.
    atexit.register(lambda: package.unregister() if _registered_engine() else None)


def apply_options(scene, args):
    settings = scene.adaptive_ppm
    scene.render.engine = ENGINE_ID
    for option, setting in SETTING_OPTIONS.items():
        value = getattr(args, option)
        if value is not None:
            setattr(settings, setting, value)
    if args.direct_light is not None:
        settings.direct_light = args.direct_light.upper()
    if args.indirect_light is not None:
        settings.indirect_light = args.indirect_light.upper()
    if args.beta is not None:
        settings.alpha_mode = 'ADAPTIVE'
    if args.alpha is not None:
        settings.alpha_mode = 'FIXED'
    if (args.time_limit or args.noise_threshold) and args.passes is None:
        # "render for this long", "render to this error": the scene's pass count must not stop it first
        settings.passes = 0
    if args.resolution is not None:
        scene.render.resolution_x, scene.render.resolution_y = args.resolution
        scene.render.resolution_percentage = 100
    if args.denoise:
        settings.use_denoising = True
    if args.maps:
        for view_layer in scene.view_layers:
            for prop, _, _ in _addon_module("engine").MAP_PASSES:
                setattr(view_layer.adaptive_ppm, prop, True)


def _set_output_format(scene, path, multilayer):
    settings = scene.render.image_settings
    suffix = path.suffix.lower()
    if suffix == ".exr":
        if multilayer:
            if hasattr(settings, "media_type"):  # Blender 5.0: set before the file format
                settings.media_type = 'MULTI_LAYER_IMAGE'
            settings.file_format = 'OPEN_EXR_MULTILAYER'
        else:
            if hasattr(settings, "media_type"):
                settings.media_type = 'IMAGE'
            settings.file_format = 'OPEN_EXR'
        settings.color_depth = '32'
        settings.exr_codec = 'ZIP'
    else:
        settings.file_format = OUTPUT_FORMATS[suffix]


def save_display_png(scene, png_path, image=None):
    """`image` (default: the render result) through the scene's view transform, as an 8-bit PNG
    (of `render`, and of `farm --still-split` for its merged EXR)."""
    import bpy
    image = image if image is not None else bpy.data.images["Render Result"]
    settings = scene.render.image_settings
    saved = (getattr(settings, "media_type", None), settings.file_format, settings.color_depth)
    if saved[0] is not None:
        settings.media_type = 'IMAGE'
    settings.file_format = 'PNG'
    settings.color_depth = '8'
    try:
        image.save_render(str(png_path), scene=scene)
    finally:
        if saved[0] is not None:
            settings.media_type = saved[0]
        settings.file_format, settings.color_depth = saved[1], saved[2]


def frame_numbers(args, current_frame):
    """The frames to render (of `render` and `farm`): --frames A-B, else --frame, else current_frame."""
    if args.frames is not None:
        return list(range(args.frames[0], args.frames[1] + 1))
    return [args.frame if args.frame is not None else current_frame]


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


class OutputUnwritable(Exception):
    """The output cannot be written there; the message says why, in one line."""


def _prepare_output(path):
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


def render_scene(scene, args):
    """Render the frame(s) of `scene` to args.output; returns the process exit status."""
    template = Path(args.output).resolve()
    frames = frame_numbers(args, scene.frame_current)
    try:
        _prepare_output(frame_path(template, frames[0]))
    except OutputUnwritable as error:
        print(f"adaptive_ppm: {error}", file=sys.stderr)
        return 1
    apply_options(scene, args)
    _set_output_format(scene, template, args.maps)
    scene.render.use_file_extension = False
    # One job for all frames: each warning of the export is said once (export/report.py).
    with _addon_module("export.report").render_job.hold():
        for frame in frames:
            status = _render_frame(scene, args, frame, frame_path(template, frame))
            if status:
                return status
    return 0


def _render_frame(scene, args, frame, output):
    import bpy
    try:
        _prepare_output(output)
    except OutputUnwritable as error:
        print(f"adaptive_ppm: {error}", file=sys.stderr)
        return 1
    scene.frame_set(frame)
    scene.render.filepath = str(output)
    engine = _engine_module()
    engine.last_render_stats.clear()
    window_scene = bpy.context.window.scene if bpy.context.window else None
    if window_scene is not None and window_scene != scene:
        bpy.context.window.scene = scene
    try:
        bpy.ops.render.render(write_still=True, scene=scene.name)
    except RuntimeError:
        # Blender refused (no camera, ...) or the engine reported an error: in
        # background mode Blender has printed the reports already ("Error: ...").
        return 1
    stats = dict(engine.last_render_stats)
    if "error" in stats:
        return 1  # reported by the engine, and printed by Blender
    if not output.exists():
        print(f"adaptive_ppm: render failed: no output was written to {output}", file=sys.stderr)
        return 1
    written = [str(output)]
    if output.suffix.lower() == ".exr" and not args.no_png:
        png = output.with_suffix(".png")
        save_display_png(scene, png)
        written.append(str(png))
    frame_said = f"frame {frame}: " if args.frames is not None else ""
    print(f"adaptive_ppm: {frame_said}{stats.get('passes', 0)} passes, {stats.get('photons_emitted', 0):,} photons "
          f"in {stats.get('render_seconds', 0.0):.2f} s; wrote {', '.join(written)}", flush=True)
    return 0


# Blender's own render options. Placed after `-P headless.py` (before `--`), Blender runs
# them once the script has returned: the script then only sets the scene up.
BLENDER_RENDER_OPTIONS = ("-a", "--render-anim", "-f", "--render-frame")


def _blender_renders_after_this_script(argv):
    """Whether Blender's -a/-f follow `-P <this file>` on Blender's part of the command line."""
    blender_part = argv[:argv.index("--")] if "--" in argv else argv
    this_file = Path(__file__).resolve()
    for index, option in enumerate(blender_part[:-1]):
        if option in ("-P", "--python") and Path(blender_part[index + 1]).resolve() == this_file:
            return any(later in BLENDER_RENDER_OPTIONS for later in blender_part[index + 2:])
    return False


def set_up_for_blender_render(parser, scene, args):
    """Engine, options and output for Blender's own -a/-f: '#' in the output name is its frame number."""
    if args.frame is not None or args.frames is not None:
        parser.error("with Blender's -a or -f, choose frames with Blender's options (-s, -e, -f), "
                     "not --frame/--frames")
    apply_options(scene, args)
    _set_output_format(scene, Path(args.output), args.maps)
    scene.render.filepath = str(Path(args.output).resolve())
    scene.render.use_file_extension = False


def run_in_blender(argv):
    """Entry of `blender -b [file.blend] -P headless.py -- [options]`; with Blender's -a or -f
    after `-P headless.py`, Blender renders and this only sets the scene up (returns None)."""
    import bpy
    arguments = argv[argv.index("--") + 1:] if "--" in argv else []
    parser = add_render_options(argparse.ArgumentParser(
        prog="blender -b scene.blend -P adaptive_ppm_addon/headless.py [-a | -f N] --",
        description="Render the open .blend (or the built-in Cornell box) with Adaptive PPM."))
    args = parser.parse_args(arguments)
    ensure_addon_enabled()
    check_options(parser, args)
    if _blender_renders_after_this_script(argv):
        if not bpy.data.filepath:
            parser.error("Blender's -a and -f render the open .blend: give one (blender -b scene.blend ...)")
        set_up_for_blender_render(parser, bpy.context.scene, args)
        return None
    scene = bpy.context.scene
    if not bpy.data.filepath:
        scene = _build_builtin_scene()
    return render_scene(scene, args)


BUILTIN_RESOLUTION = (512, 512)


def _build_builtin_scene():
    """The built-in Cornell box at 512x512 (the same from both entries; --resolution overrides)."""
    import bpy
    builtin_scene = _addon_module("builtin_scene")
    scene = builtin_scene.cornell_box_scene()
    scene.render.resolution_x, scene.render.resolution_y = BUILTIN_RESOLUTION
    scene.render.resolution_percentage = 100
    if bpy.context.window is not None:
        bpy.context.window.scene = scene
    return scene


def run_module(argv=None):
    """Entry of `python -m adaptive_ppm_addon render [scene.blend] -o out.exr [options]` (bpy module)."""
    parser = argparse.ArgumentParser(prog="python -m adaptive_ppm_addon",
                                     description="Adaptive PPM renders with the bpy module.")
    commands = parser.add_subparsers(dest="command", required=True)
    render = add_render_options(commands.add_parser(
        "render", help="render a .blend (or the built-in Cornell box) to a file"))
    render.add_argument("blend", nargs="?", help=".blend file (default: the built-in Cornell box)")
    from . import farm  # imports Dask only when a farm runs
    farm_parser = farm.add_farm_options(commands.add_parser(
        "farm", help="render frames (or a split still) on a Dask cluster"))
    args = parser.parse_args(argv)
    if args.command == "farm":
        return farm.run(farm_parser, args)

    import bpy
    if args.blend and not os.path.isfile(args.blend):
        parser.error(f"no such .blend file: {args.blend}")
    ensure_addon_enabled()  # before opening: a file whose engine is ADAPTIVE_PPM finds it registered
    check_options(render, args)
    if args.blend:
        bpy.ops.wm.open_mainfile(filepath=os.path.abspath(args.blend))
        ensure_addon_enabled()  # opening a file may reset the add-ons to the file's preferences
    scene = bpy.context.scene if args.blend else _build_builtin_scene()
    return render_scene(scene, args)


if __name__ == "__main__" and not __package__:
    # Run as a script by `blender -P`: import the add-on from the checkout this file is in.
    status = run_in_blender(sys.argv)
    if status is not None:  # None: Blender's own -a/-f render next
        sys.exit(status)
