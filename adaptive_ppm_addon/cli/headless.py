"""The `render` command: rendering without the user interface, shared by the `blender -b -P` script
(adaptive_ppm_addon/headless.py starts it) and `python -m`.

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

Only the standard library and this package are imported at the top: the add-on is reached
through its registered copy (registered_addon.py).
"""
import argparse
import re
import sys
from pathlib import Path

from ..engine_id import ENGINE_ID
from ..oidn import PREFILTERS
from .output_files import (OUTPUT_FORMATS, OutputUnwritable, frame_path, png_beside, prepare_output,
                           save_display_png, set_output_format)
from .registered_addon import addon_module, engine_module, ensure_addon_enabled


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
    parser.add_argument("--denoise-prefilter", choices=[name.lower() for name in PREFILTERS],
                        help="how the denoiser treats its guides, as Cycles' Prefilter (default: the scene's; "
                             "implies --denoise)")
    parser.add_argument("--no-png", action="store_true", help="do not write the PNG beside an EXR")
    return parser


# Options that set a scene.adaptive_ppm property of the same meaning: option -> property.
SETTING_OPTIONS = {"beta": "beta", "alpha": "alpha", "passes": "passes", "photons": "photons_per_pass",
                   "time_limit": "time_limit", "noise_threshold": "noise_threshold", "seed": "seed",
                   "threads": "threads"}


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
    if args.denoise or args.denoise_prefilter:
        settings.use_denoising = True
    if args.denoise_prefilter is not None:
        settings.denoising_prefilter = args.denoise_prefilter.upper()
    if args.maps:
        for view_layer in scene.view_layers:
            for prop, _, _ in addon_module("engine").MAP_PASSES:
                setattr(view_layer.adaptive_ppm, prop, True)


def frame_numbers(args, current_frame):
    """The frames to render (of `render` and `farm`): --frames A-B, else --frame, else current_frame."""
    if args.frames is not None:
        return list(range(args.frames[0], args.frames[1] + 1))
    return [args.frame if args.frame is not None else current_frame]


def render_scene(scene, args):
    """Render the frame(s) of `scene` to args.output; returns the process exit status."""
    template = Path(args.output).resolve()
    frames = frame_numbers(args, scene.frame_current)
    try:
        prepare_output(frame_path(template, frames[0]))
    except OutputUnwritable as error:
        print(f"adaptive_ppm: {error}", file=sys.stderr)
        return 1
    apply_options(scene, args)
    set_output_format(scene, template, args.maps)
    scene.render.use_file_extension = False
    # One job for all frames: each warning of the export is said once (export/report.py).
    with addon_module("export.report").render_job.hold():
        for frame in frames:
            status = _render_frame(scene, args, frame, frame_path(template, frame))
            if status:
                return status
    return 0


def _render_frame(scene, args, frame, output):
    import bpy
    try:
        prepare_output(output)
    except OutputUnwritable as error:
        print(f"adaptive_ppm: {error}", file=sys.stderr)
        return 1
    scene.frame_set(frame)
    scene.render.filepath = str(output)
    engine = engine_module()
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
        png = png_beside(output)
        save_display_png(scene, png)
        written.append(str(png))
    frame_said = f"frame {frame}: " if args.frames is not None else ""
    print(f"adaptive_ppm: {frame_said}{stats.get('passes', 0)} passes, {stats.get('photons_emitted', 0):,} photons "
          f"in {stats.get('render_seconds', 0.0):.2f} s; wrote {', '.join(written)}", flush=True)
    return 0


# Blender's own render options. Placed after `-P headless.py` (before `--`), Blender runs
# them once the script has returned: the script then only sets the scene up.
BLENDER_RENDER_OPTIONS = ("-a", "--render-anim", "-f", "--render-frame")


def _blender_renders_after_this_script(argv, script):
    """Whether Blender's -a/-f follow `-P <script>` on Blender's part of the command line."""
    blender_part = argv[:argv.index("--")] if "--" in argv else argv
    for index, option in enumerate(blender_part[:-1]):
        if option in ("-P", "--python") and Path(blender_part[index + 1]).resolve() == Path(script).resolve():
            return any(later in BLENDER_RENDER_OPTIONS for later in blender_part[index + 2:])
    return False


def set_up_for_blender_render(parser, scene, args):
    """Engine, options and output for Blender's own -a/-f: '#' in the output name is its frame number."""
    if args.frame is not None or args.frames is not None:
        parser.error("with Blender's -a or -f, choose frames with Blender's options (-s, -e, -f), "
                     "not --frame/--frames")
    apply_options(scene, args)
    set_output_format(scene, Path(args.output), args.maps)
    scene.render.filepath = str(Path(args.output).resolve())
    scene.render.use_file_extension = False


def run_in_blender(argv, script):
    """Entry of `blender -b [file.blend] -P <script> -- [options]` (script: the launcher,
    adaptive_ppm_addon/headless.py); with Blender's -a or -f after `-P <script>`, Blender renders
    and this only sets the scene up (returns None)."""
    import bpy
    arguments = argv[argv.index("--") + 1:] if "--" in argv else []
    parser = add_render_options(argparse.ArgumentParser(
        prog="blender -b scene.blend -P adaptive_ppm_addon/headless.py [-a | -f N] --",
        description="Render the open .blend (or the built-in Cornell box) with Adaptive PPM."))
    args = parser.parse_args(arguments)
    ensure_addon_enabled()
    check_options(parser, args)
    if _blender_renders_after_this_script(argv, script):
        if not bpy.data.filepath:
            parser.error("Blender's -a and -f render the open .blend: give one (blender -b scene.blend ...)")
        set_up_for_blender_render(parser, bpy.context.scene, args)
        return None
    scene = bpy.context.scene
    if not bpy.data.filepath:
        scene = build_builtin_scene()
    return render_scene(scene, args)


BUILTIN_RESOLUTION = (512, 512)


def build_builtin_scene():
    """The built-in Cornell box at 512x512 (the same from both entries; --resolution overrides)."""
    import bpy
    builtin_scene = addon_module("builtin_scene")
    scene = builtin_scene.cornell_box_scene()
    scene.render.resolution_x, scene.render.resolution_y = BUILTIN_RESOLUTION
    scene.render.resolution_percentage = 100
    if bpy.context.window is not None:
        bpy.context.window.scene = scene
    return scene
