"""Worlds baked by Cycles (issue 21 item 1): what the bake costs and how well the baked sky lights a scene,
in one run: `python -m measure.world_bake [--size 256] [--seeds 4] [--passes 32] [--samples 256]
[--worlds ...]`.

The scene is measure.program_scenes' cube and sphere over a floor, its sun light removed and its world
one of sky_worlds(): each Sky Texture type this Blender offers at two sun elevations, and a Mix of two
Backgrounds by a Gradient. For each:
- the bake's time (a separate Blender at the add-on's resolution and samples), and the sun's share of the
  baked world's light: its power against a bake of 8x the samples (the bake's own noise);
- the share of 8 x 8 blocks agreeing with Cycles within 3% plus the noise (measure.block_agreement), our
  --seeds renders of --passes passes against two Cycles seeds of --samples samples.
Prints the load average before and after."""
from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

import bpy  # first: before anything that loads native libraries
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from .block_agreement import render_agreement  # noqa: E402
from .program_scenes import cube_and_sphere_scene, link, node  # noqa: E402
from .machine_load import load_average  # noqa: E402

ELEVATIONS = (15.0, 45.0)


def sky_world(sky_type, elevation_degrees):
    """A world whose Background is a Sky Texture of `sky_type` with the sun at `elevation_degrees`
    (120 degrees round from +X), at Blender's defaults otherwise."""
    world = bpy.data.worlds.new(f"{sky_type} {elevation_degrees:g}")
    world.use_nodes = True
    tree = world.node_tree
    sky = node(tree, "ShaderNodeTexSky", sky_type=sky_type)
    elevation, rotation = math.radians(elevation_degrees), math.radians(120.0)
    if hasattr(sky, "sun_elevation"):
        sky.sun_elevation, sky.sun_rotation = elevation, rotation
    sky.sun_direction = (math.cos(elevation) * math.cos(rotation), math.cos(elevation) * math.sin(rotation),
                         math.sin(elevation))
    link(tree, sky.outputs["Color"], tree.nodes["Background"].inputs["Color"])
    if sky_type in ('NISHITA', 'SINGLE_SCATTERING', 'MULTIPLE_SCATTERING'):
        tree.nodes["Background"].inputs["Strength"].default_value = 0.05  # a sunlit sky's ~50000 lux, exposed
    return world


def gradient_mix_world():
    """A Mix Shader of two Backgrounds (blue above, warm below) by a Gradient Texture's height."""
    world = bpy.data.worlds.new("gradient mix")
    world.use_nodes = True
    tree = world.node_tree
    above, below = tree.nodes["Background"], node(tree, "ShaderNodeBackground")
    above.inputs["Color"].default_value = (0.2, 0.4, 1.0, 1.0)
    below.inputs["Color"].default_value = (1.0, 0.6, 0.3, 1.0)
    coordinate = node(tree, "ShaderNodeTexCoord")
    separate = node(tree, "ShaderNodeSeparateXYZ")
    mix = node(tree, "ShaderNodeMixShader")
    link(tree, coordinate.outputs["Generated"], separate.inputs[0])
    ramp = node(tree, "ShaderNodeMapRange")
    ramp.inputs["From Min"].default_value, ramp.inputs["From Max"].default_value = -0.2, 0.6
    link(tree, separate.outputs["Z"], ramp.inputs["Value"])
    link(tree, ramp.outputs["Result"], mix.inputs["Fac"])
    link(tree, below.outputs[0], mix.inputs[1])
    link(tree, above.outputs[0], mix.inputs[2])
    link(tree, mix.outputs[0], tree.nodes["World Output"].inputs["Surface"])
    return world


def sky_worlds():
    """{name: a function making the world} of every world this command measures."""
    types = [e.identifier for e in bpy.types.ShaderNodeTexSky.bl_rna.properties["sky_type"].enum_items]
    worlds = {f"{t.lower()} {e:g}": (lambda t=t, e=e: sky_world(t, e)) for t in types for e in ELEVATIONS}
    worlds["gradient mix"] = gradient_mix_world
    return worlds


def sky_lit_scene(make_world, size):
    """The cube and sphere over a floor lit by the world alone."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = cube_and_sphere_scene(size)
    bpy.data.objects.remove(bpy.data.objects["sun"])
    scene.world = make_world()
    return scene


def sun_power_spread(world, samples):
    """(bake seconds, |1 - the baked world's power at `samples` / at 8x samples|)."""
    from adaptive_ppm_addon.export.world_bake import BAKE_HEIGHT, BAKE_WIDTH, bake_world
    first = bake_world(world, samples=samples)
    fine = bake_world(world, samples=8 * samples)

    def power(pixels):
        rgb = pixels.rgb.reshape(BAKE_HEIGHT, BAKE_WIDTH, 3).astype(np.float64)
        latitude = (np.arange(BAKE_HEIGHT) + 0.5) / BAKE_HEIGHT * np.pi - np.pi / 2
        return float((rgb.sum(axis=(1, 2)) * np.cos(latitude)).sum())
    return first.seconds, abs(1.0 - power(first.pixels) / power(fine.pixels))


def agreement(make_world, size, seeds, passes, samples, directory):
    return render_agreement(lambda: sky_lit_scene(make_world, size), size, seeds, passes, samples, directory, "")


def main(argv=None) -> None:
    from adaptive_ppm_addon.export.world_bake import BAKE_HEIGHT, BAKE_SAMPLES, BAKE_WIDTH
    worlds = sky_worlds()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--passes", type=int, default=32)
    parser.add_argument("--samples", type=int, default=256)
    parser.add_argument("--worlds", nargs="*", default=list(worlds))
    args = parser.parse_args(argv)
    import adaptive_ppm_addon
    adaptive_ppm_addon.register()
    print(f"Blender {bpy.app.version_string}; bake {BAKE_WIDTH}x{BAKE_HEIGHT}, {BAKE_SAMPLES} samples; "
          f"cube and sphere over a floor lit by the world, {args.size}x{args.size}")
    print(f"load average before: {load_average()}")
    with tempfile.TemporaryDirectory() as directory:
        for name in args.worlds:
            bpy.ops.wm.read_factory_settings(use_empty=True)
            seconds, spread = sun_power_spread(worlds[name](), BAKE_SAMPLES)
            share, report, noise = agreement(worlds[name], args.size, args.seeds, args.passes, args.samples,
                                             Path(directory))
            print(f"{name}: bake {seconds:.2f} s, its power {spread:.2%} from 8x the samples' ; {report}; "
                  f"noise part of the tolerance {noise:.3f} of the signal")
    print(f"load average after: {load_average()}")


if __name__ == "__main__":
    main()
