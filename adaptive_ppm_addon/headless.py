"""Rendering without the user interface: shared by the `blender -b -P` script and `python -m`.

In a Blender binary (a classic add-on, Blender 3.4+):
    blender -b scene.blend -P adaptive_ppm_addon/headless.py -- [--beta 0.7 --passes 100
        --photons 100000 --output out.exr ...]
With the bpy module:
    python -m adaptive_ppm_addon render [scene.blend] -o out.exr [options]
Without a .blend, the built-in Cornell box is rendered. Both render the current
frame, write the output (EXR, or any format by its extension) and, beside an
EXR, a PNG through the scene's view transform. Exit status 1 with a message
when the render failed.

Only the standard library is imported at the top: run as a script by Blender,
this file first puts the checkout on sys.path, then imports the add-on.
"""
import argparse
import atexit
import importlib
import os
import sys
from pathlib import Path

ADDON_PACKAGE = "adaptive_ppm_addon"
ENGINE_ID = 'ADAPTIVE_PPM'


def _number(kind, lowest=None, above=None, below=None):
    """An argparse type: `kind` within bounds, said in the error (Blender would clamp silently)."""
    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {'an integer' if kind is int else 'a number'}, got {text!r}")
        bounds = [(lowest is not None and not value >= lowest, f">= {lowest}"),
                  (above is not None and not value > above, f"> {above}"),
                  (below is not None and not value < below, f"< {below}")]
        if any(broken for broken, _ in bounds):
            said = " and ".join(text for broken, text in bounds if broken)
            raise argparse.ArgumentTypeError(f"{text} is out of range (must be {said})")
        return value
    return parse


def add_render_options(parser):
    """The options, named like scene.adaptive_ppm settings."""
    parser.add_argument("-o", "--output", required=True, type=_output_path,
                        help="output file: " + ", ".join(OUTPUT_FORMATS))
    alpha_choice = parser.add_mutually_exclusive_group()
    alpha_choice.add_argument("--beta", type=_number(float, lowest=0.0),
                              help="adaptive alpha strength (0 = standard PPM)")
    alpha_choice.add_argument("--alpha", type=_number(float, above=0.0, below=1.0),
                              help="fixed alpha for every pixel (alpha mode FIXED)")
    parser.add_argument("--passes", type=_number(int, lowest=0), help="number of passes (0 = until the time limit)")
    parser.add_argument("--photons", type=_number(int, lowest=1), help="photons per pass")
    parser.add_argument("--time-limit", type=_number(float, lowest=0.0), help="seconds (0 = no limit)")
    parser.add_argument("--seed", type=_number(int, lowest=0))
    parser.add_argument("--direct-light", choices=("sampled", "photons"),
                        help="direct light by light sampling (default) or from photons only")
    parser.add_argument("--threads", type=_number(int, lowest=0), help="0 = all cores")
    parser.add_argument("--resolution", type=_resolution, metavar="WxH", help="e.g. 640x480 (percentage 100)")
    parser.add_argument("--frame", type=int, help="frame to render (default: the current frame)")
    parser.add_argument("--maps", action="store_true",
                        help="add the per-pixel passes (alpha, radius, gradient, photon count); "
                             "an EXR output becomes multilayer")
    parser.add_argument("--no-png", action="store_true", help="do not write the PNG beside an EXR")
    return parser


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
    if width <= 0 or height <= 0:
        raise argparse.ArgumentTypeError(f"resolution must be positive, got {text!r}")
    return width, height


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
    if args.beta is not None:
        settings.beta = args.beta
        settings.alpha_mode = 'ADAPTIVE'
    if args.alpha is not None:
        settings.alpha = args.alpha
        settings.alpha_mode = 'FIXED'
    for option, setting in (("passes", "passes"), ("photons", "photons_per_pass"),
                            ("time_limit", "time_limit"), ("seed", "seed"), ("threads", "threads")):
        value = getattr(args, option)
        if value is not None:
            setattr(settings, setting, value)
    if args.direct_light is not None:
        settings.direct_light = args.direct_light.upper()
    if args.resolution is not None:
        scene.render.resolution_x, scene.render.resolution_y = args.resolution
        scene.render.resolution_percentage = 100
    if args.frame is not None:
        scene.frame_set(args.frame)
    if args.maps:
        for view_layer in scene.view_layers:
            for prop in ("use_pass_alpha", "use_pass_radius", "use_pass_gradient", "use_pass_photon_count"):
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


def _save_display_png(scene, png_path):
    """The render result through the scene's view transform, as an 8-bit PNG."""
    import bpy
    settings = scene.render.image_settings
    saved = (getattr(settings, "media_type", None), settings.file_format, settings.color_depth)
    if saved[0] is not None:
        settings.media_type = 'IMAGE'
    settings.file_format = 'PNG'
    settings.color_depth = '8'
    try:
        bpy.data.images["Render Result"].save_render(str(png_path), scene=scene)
    finally:
        if saved[0] is not None:
            settings.media_type = saved[0]
        settings.file_format, settings.color_depth = saved[1], saved[2]


def render_scene(scene, args):
    """Render the current frame of `scene` to args.output; returns the process exit status."""
    import bpy
    output = Path(args.output).resolve()
    output.parent.mkdir(parents=True, exist_ok=True)
    apply_options(scene, args)
    _set_output_format(scene, output, args.maps)
    scene.render.filepath = str(output)
    scene.render.use_file_extension = False
    if output.exists():
        output.unlink()

    engine = _engine_module()
    engine.last_render_stats.clear()
    window_scene = bpy.context.window.scene if bpy.context.window else None
    if window_scene is not None and window_scene != scene:
        bpy.context.window.scene = scene
    try:
        bpy.ops.render.render(write_still=True, scene=scene.name)
    except RuntimeError as error:  # Blender refused (no camera, ...) or the engine reported an error
        message = str(error).replace("Error: ", "").strip()
        print(f"adaptive_ppm: render failed: {message}", file=sys.stderr)
        return 1
    stats = dict(engine.last_render_stats)
    if "error" in stats or not output.exists():
        print(f"adaptive_ppm: render failed: {stats.get('error', 'no output was written')}", file=sys.stderr)
        return 1
    written = [str(output)]
    if output.suffix.lower() == ".exr" and not args.no_png:
        png = output.with_suffix(".png")
        _save_display_png(scene, png)
        written.append(str(png))
    print(f"adaptive_ppm: {stats.get('passes', 0)} passes, {stats.get('photons_emitted', 0):,} photons "
          f"in {stats.get('render_seconds', 0.0):.2f} s; wrote {', '.join(written)}", flush=True)
    return 0


def run_in_blender(argv):
    """Entry of `blender -b [file.blend] -P headless.py -- [options]`."""
    import bpy
    arguments = argv[argv.index("--") + 1:] if "--" in argv else []
    parser = add_render_options(argparse.ArgumentParser(
        prog="blender -b scene.blend -P adaptive_ppm_addon/headless.py --",
        description="Render the open .blend (or the built-in Cornell box) with Adaptive PPM."))
    args = parser.parse_args(arguments)
    ensure_addon_enabled()
    scene = bpy.context.scene
    if not bpy.data.filepath:
        scene = _build_builtin_scene()
    return render_scene(scene, args)


BUILTIN_RESOLUTION = (512, 512)


def _build_builtin_scene():
    """The built-in Cornell box at 512x512 (the same from both entries; --resolution overrides)."""
    import bpy
    builtin_scene = importlib.import_module(_engine_module().__package__ + ".builtin_scene")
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
    args = parser.parse_args(argv)

    import bpy
    if args.blend and not os.path.isfile(args.blend):
        parser.error(f"no such .blend file: {args.blend}")
    ensure_addon_enabled()  # before opening: a file whose engine is ADAPTIVE_PPM finds it registered
    if args.blend:
        bpy.ops.wm.open_mainfile(filepath=os.path.abspath(args.blend))
        ensure_addon_enabled()  # opening a file may reset the add-ons to the file's preferences
    scene = bpy.context.scene if args.blend else _build_builtin_scene()
    return render_scene(scene, args)


if __name__ == "__main__" and not __package__:
    # Run as a script by `blender -P`: import the add-on from the checkout this file is in.
    sys.exit(run_in_blender(sys.argv))
