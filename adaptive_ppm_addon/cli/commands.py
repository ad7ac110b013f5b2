"""`python -m adaptive_ppm_addon` (bpy module): its commands, `render` (headless.py) and `farm` (farm.py)."""
import argparse
import os

from . import farm, headless  # farm imports Dask only when a farm runs
from .registered_addon import ensure_addon_enabled


def run_module(argv=None):
    """Entry of `python -m adaptive_ppm_addon render [scene.blend] -o out.exr [options]` and of
    `python -m adaptive_ppm_addon farm ...` (bpy module)."""
    parser = argparse.ArgumentParser(prog="python -m adaptive_ppm_addon",
                                     description="Adaptive PPM renders with the bpy module.")
    commands = parser.add_subparsers(dest="command", required=True)
    render = headless.add_render_options(commands.add_parser(
        "render", help="render a .blend (or the built-in Cornell box) to a file"))
    render.add_argument("blend", nargs="?", help=".blend file (default: the built-in Cornell box)")
    farm_parser = farm.add_farm_options(commands.add_parser(
        "farm", help="render frames (or a split still) on a Dask cluster"))
    args = parser.parse_args(argv)
    if args.command == "farm":
        return farm.run(farm_parser, args)

    import bpy
    if args.blend and not os.path.isfile(args.blend):
        parser.error(f"no such .blend file: {args.blend}")
    ensure_addon_enabled()  # before opening: a file whose engine is ADAPTIVE_PPM finds it registered
    headless.check_options(render, args)
    if args.blend:
        bpy.ops.wm.open_mainfile(filepath=os.path.abspath(args.blend))
        ensure_addon_enabled()  # opening a file may reset the add-ons to the file's preferences
    scene = bpy.context.scene if args.blend else headless.build_builtin_scene()
    return headless.render_scene(scene, args)
