"""If this fails, a pipeline cannot render without the user interface: the bpy module entry
(`python -m adaptive_ppm_addon render`) or the real `blender -b file.blend -P script` with
Debian's Blender 3.4 (a classic add-on) does not write the image."""
import argparse
import math
import os
import re
import shutil
import subprocess
import sys
import textwrap

import bpy
import numpy as np
import OpenImageIO as oiio
import pytest

from conftest import ROOT, build, read_exr, render_exr, rgba, scenes
from scripted_engine import scripted_engine  # noqa: F401 (fixture)
from test_stop_conditions import QuarterSecondPasses

ADDON_SCRIPT = ROOT / "adaptive_ppm_addon" / "headless.py"
QUICK = ["--passes", "2", "--photons", "5000", "--threads", "1", "--resolution", "24x16", "--seed", "3"]


def _environment():
    environment = dict(os.environ)
    environment["PYTHONPATH"] = str(ROOT) + os.pathsep + environment.get("PYTHONPATH", "")
    return environment


def _check_cornell_image(path, width, height):
    image = rgba(read_exr(path))
    assert image.shape == (height, width, 4)
    assert np.isfinite(image).all() and (image >= 0).all()
    assert (image[..., :3].sum(axis=-1) > 0).mean() > 0.8


def test_module_entry_renders_builtin_cornell_box(tmp_path):
    output = tmp_path / "cornell.exr"
    run = subprocess.run([sys.executable, "-m", "adaptive_ppm_addon", "render", "-o", str(output), *QUICK],
                         cwd=tmp_path, env=_environment(), capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "Pass 2/2" in run.stdout, "progress is printed as it goes"
    # and how many photons were emitted, with the share a pixel gathered (the open box loses some to the world)
    used = re.findall(r"Photons 10,000 \((\d+)% used\)", run.stdout)
    assert used and 0 < int(used[-1]) < 100, run.stdout
    _check_cornell_image(output, 24, 16)
    assert output.with_suffix(".png").stat().st_size > 0, "a PNG through the view transform beside the EXR"


def test_module_entry_direct_light_option(tmp_path):
    # --direct-light reaches the engine: the same seed renders differently with photons only.
    images = {}
    for mode in ("sampled", "photons"):
        output = tmp_path / f"{mode}.exr"
        run = subprocess.run([sys.executable, "-m", "adaptive_ppm_addon", "render", "-o", str(output), "--no-png",
                              "--direct-light", mode, *QUICK], cwd=tmp_path, env=_environment(),
                             capture_output=True, text=True, timeout=300)
        assert run.returncode == 0, run.stdout + run.stderr
        _check_cornell_image(output, 24, 16)
        images[mode] = rgba(read_exr(output))
    assert not np.array_equal(images["sampled"], images["photons"])


@pytest.mark.parametrize("options, said", [
    (["--resolution", "12by4"], "WIDTHxHEIGHT"),
    (["--passes", "-5"], "out of range"),       # Blender would clamp it to 0 silently
    (["--alpha", "1.5"], "out of range"),
    (["--beta", "-1"], "out of range"),
    (["--beta", "1", "--alpha", "0.5"], "not allowed with"),
    (["--direct-light", "both"], "invalid choice"),
    (["--indirect-light", "paths"], "invalid choice"),
    # Final gathering reads the photons beside sampled direct light: with photons only it cannot be.
    (["--indirect-light", "final_gather", "--direct-light", "photons"], "with --direct-light photons"),
])
def test_module_entry_reports_bad_arguments(tmp_path, options, said):
    run = subprocess.run([sys.executable, "-m", "adaptive_ppm_addon", "render", "-o", str(tmp_path / "x.exr"),
                          *options], env=_environment(), capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and said in run.stderr


BLENDER = shutil.which("blender")


def _blend_made_by_the_binary(tmp_path, extra=""):
    """A Cornell box .blend saved by Debian's Blender (a 5.0 file would not open in 3.4); `extra`
    is more Python run before saving."""
    blend = tmp_path / "scene.blend"
    make_blend = textwrap.dedent(f"""
        import sys, bpy
        sys.path.insert(0, {str(ROOT)!r})
        import adaptive_ppm_addon
        adaptive_ppm_addon.register()
        from adaptive_ppm_addon import builtin_scene
        scene = builtin_scene.cornell_box_scene(bpy.context.scene)
        for name in ("Cube", "Light", "Camera"):  # the startup file's objects
            if name in bpy.data.objects:
                bpy.data.objects.remove(bpy.data.objects[name])
        scene.camera = bpy.data.objects["camera"]
        scene.render.resolution_x, scene.render.resolution_y = 20, 20
        """) + textwrap.dedent(extra) + f"\nbpy.ops.wm.save_as_mainfile(filepath={str(blend)!r})\n"
    made = subprocess.run([BLENDER, "-b", "--factory-startup", "--python-exit-code", "1",
                           "--python-expr", make_blend], capture_output=True, text=True, timeout=300)
    assert made.returncode == 0 and blend.exists(), made.stdout + made.stderr
    return blend


@pytest.mark.skipif(BLENDER is None, reason="no `blender` binary on PATH (CI installs Debian's 3.4.1)")
def test_blender_binary_renders_a_saved_blend(tmp_path):
    blend = _blend_made_by_the_binary(tmp_path)
    output = tmp_path / "from_blender.exr"
    run = subprocess.run([BLENDER, "-b", str(blend), "--python-exit-code", "1", "-P", str(ADDON_SCRIPT), "--",
                          "-o", str(output), "--passes", "2", "--photons", "5000", "--threads", "1",
                          "--beta", "0.5"], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "Pass 2/2" in run.stdout
    _check_cornell_image(output, 20, 20)
    assert output.with_suffix(".png").exists()


@pytest.mark.skipif(BLENDER is None, reason="no `blender` binary on PATH")
def test_blender_3_materials_are_said_to_render_as_blender_4s(tmp_path):
    # Issue 22: Blender 3.x's Principled BSDF (Specular 0.5, Sheen, Clearcoat) is another model than 4.x's,
    # which the engine renders: the default cube's material says so, and the version exact materials need.
    blend, output = tmp_path / "startup.blend", tmp_path / "cube.exr"
    saved = subprocess.run([BLENDER, "-b", "--factory-startup", "--python-exit-code", "1", "--python-expr",
                            f"import bpy; bpy.ops.wm.save_as_mainfile(filepath={str(blend)!r})"],
                           capture_output=True, text=True, timeout=300)
    assert saved.returncode == 0 and blend.exists(), saved.stdout + saved.stderr
    run = subprocess.run([BLENDER, "-b", str(blend), "--python-exit-code", "1", "-P", str(ADDON_SCRIPT),
                          "--", "-o", str(output), "--passes", "1", "--photons", "1000", "--resolution", "16x16"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    said = run.stdout + run.stderr
    assert "'Material' (Principled BSDF of Blender 3.x (Specular 0.50) rendered as Blender 4's: exact materials " \
           "need Blender 4.0 or later)" in said, said[-3000:]


@pytest.mark.skipif(BLENDER is None, reason="no `blender` binary on PATH")
def test_blender_3_writes_the_data_passes_under_its_own_names(tmp_path):
    # Issue 22: Blender 3.4 names four of the passes IndexOB, IndexMA, Emit and Env (5.0 spells them
    # out); a compositor or a pipeline reading a 3.4 file finds them there, and Cryptomatte's. The Cornell box's objects
    # get pass indices 1, 2, ... in order; the walls, the light and no world are all in view.
    blend = _blend_made_by_the_binary(tmp_path, extra="""
        from adaptive_ppm_addon import blender_passes
        layer = scene.view_layers[0]
        for prop in blender_passes.PROPERTIES:
            setattr(layer, prop, prop not in ("use_pass_cryptomatte_material", "use_pass_cryptomatte_asset"))
        for index, obj in enumerate(o for o in scene.objects if o.type == 'MESH'):
            obj.pass_index = index + 1
        """)
    output = tmp_path / "passes.exr"
    run = subprocess.run([BLENDER, "-b", str(blend), "--python-exit-code", "1", "-P", str(ADDON_SCRIPT), "--",
                          "-o", str(output), "--maps", *QUICK[:6]], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    parts = read_exr(output)
    channels = {name for part in parts.values() for name in part}
    for name in ("Depth.Z", "Mist.Z", "Position.X", "Normal.Z", "IndexOB.X", "IndexMA.X", "Emit.R", "Env.R"):
        assert any(c.endswith("." + name) for c in channels), (name, sorted(channels))

    def channel(name):
        (values,) = [part[c] for part in parts.values() for c in part if c.endswith("." + name)]
        return values
    indices = set(np.unique(channel("IndexOB.X")).astype(int))
    assert len(indices) >= 4 and 0 not in indices, indices  # a closed box: every pixel meets a wall
    depth = channel("Depth.Z")
    assert np.isfinite(depth).all() and (depth > 0).all() and (depth < 1e9).all()
    assert np.isfinite(channel("Emit.R")).all() and (channel("Emit.R") >= 0).all()
    assert (channel("Env.R") == 0).all()  # the box is closed
    # Cryptomatte: every path meets a wall of the closed box, so the ranks' coverages sum to 1 in each
    # pixel; and the layer is named in the file's metadata, where 3.4's Cryptomatte node finds it.
    coverage = sum(channel(f"CryptoObject{index:02d}.{c}") for index in range(3) for c in "ga")
    np.testing.assert_allclose(coverage, 1.0, atol=1e-5)
    image = oiio.ImageInput.open(str(output))
    metadata = {a.name: a.value for a in image.spec().extra_attribs}
    image.close()
    assert "ViewLayer.CryptoObject" in metadata.values(), sorted(metadata)


@pytest.mark.skipif(BLENDER is None, reason="no `blender` binary on PATH")
def test_blender_3_compiles_node_trees_and_normal_maps(tmp_path):
    # Issue 21: Blender 3.4's nodes (its Noise has no type, its Mix and Map Range their 3.4 sockets) compile
    # into programs, and a tangent-space Normal Map reads 3.4's tangents: no material is named as
    # approximated, and the image is finite.
    blend = _blend_made_by_the_binary(tmp_path, extra="""
        bpy.ops.mesh.primitive_plane_add(size=0.6, location=(0.0, 0.0, 0.3))
        plane = bpy.context.object
        material = bpy.data.materials.new("procedural")
        material.use_nodes = True
        tree = material.node_tree
        principled = tree.nodes["Principled BSDF"]
        noise = tree.nodes.new('ShaderNodeTexNoise')
        ramp = tree.nodes.new('ShaderNodeValToRGB')
        checker = tree.nodes.new('ShaderNodeTexChecker')
        mix = tree.nodes.new('ShaderNodeMix')
        mix.data_type = 'RGBA'
        tree.links.new(noise.outputs["Fac"], ramp.inputs["Fac"])
        tree.links.new(ramp.outputs["Color"], mix.inputs[6])
        tree.links.new(checker.outputs["Color"], mix.inputs[7])
        tree.links.new(mix.outputs[2], principled.inputs["Base Color"])
        map_range = tree.nodes.new('ShaderNodeMapRange')
        tree.links.new(checker.outputs["Fac"], map_range.inputs["Value"])
        tree.links.new(map_range.outputs[0], principled.inputs["Roughness"])
        normal_map = tree.nodes.new('ShaderNodeNormalMap')
        normal_map.inputs["Color"].default_value = (0.7, 0.5, 0.9, 1.0)
        tree.links.new(normal_map.outputs[0], principled.inputs["Normal"])
        plane.data.materials.append(material)
        """)
    output = tmp_path / "procedural.exr"
    run = _blender_render(blend, "-o", str(output), "--passes", "2", "--photons", "2000", "--threads", "1")
    assert run.returncode == 0, run.stdout + run.stderr
    said = run.stdout + run.stderr
    assert "'procedural'" not in said or "Principled BSDF of Blender 3.x" in said, said[-3000:]
    for line in said.splitlines():
        if "'procedural'" in line:  # only 3.x's Principled model may be named for it
            assert "replaced" not in line and "ignored" not in line and "not evaluated" not in line, line
    _check_cornell_image(output, 20, 20)


@pytest.mark.skipif(BLENDER is None, reason="no `blender` binary on PATH")
def test_blender_3_bump_maps_a_displacement(tmp_path):
    # Blender 3.4 keeps the Displacement method in the Cycles settings of the material (Material's own from
    # 4.1): its default, Bump Only, is bump mapping, not named; Displacement Only is named as bump mapped.
    blend = _blend_made_by_the_binary(tmp_path, extra="""
        for index, method in enumerate(('BUMP', 'DISPLACEMENT')):
            bpy.ops.mesh.primitive_plane_add(size=0.3, location=(0.3 * index - 0.15, 0.0, 0.3))
            plane = bpy.context.object
            material = bpy.data.materials.new("displaced " + method.lower())
            material.use_nodes = True
            material.cycles.displacement_method = method
            tree = material.node_tree
            displacement = tree.nodes.new('ShaderNodeDisplacement')
            noise = tree.nodes.new('ShaderNodeTexNoise')
            tree.links.new(noise.outputs["Fac"], displacement.inputs["Height"])
            tree.links.new(displacement.outputs[0], tree.nodes["Material Output"].inputs["Displacement"])
            plane.data.materials.append(material)
        """)
    output = tmp_path / "displaced.exr"
    run = _blender_render(blend, "-o", str(output), "--passes", "2", "--photons", "2000", "--threads", "1")
    assert run.returncode == 0, run.stdout + run.stderr
    said = run.stdout + run.stderr
    # The warning names each material with its notes in parentheses (one level nested: "(Specular 0.50)").
    notes = dict(re.findall(r"'(displaced \w+)' \(((?:[^()]|\([^()]*\))*)\)", said))
    assert "displacement" not in notes.get("displaced bump", "").lower(), notes  # nor "Displacement not evaluated"
    assert "true displacement not done" in notes.get("displaced displacement", ""), said[-3000:]
    assert "not evaluated" not in notes.get("displaced displacement", ""), notes
    _check_cornell_image(output, 20, 20)


@pytest.mark.skipif(BLENDER is None, reason="no `blender` binary on PATH")
def test_blender_3_bakes_a_world_laid_out_as_its_environment_textures_read_it(tmp_path):
    # 3.4's panoramic camera is set otherwise than 5.0's (camera.data.cycles.panorama_type): the bake of a world
    # whose colour is its direction must still be laid out as an Environment Texture reads it, to the
    # tolerance test_world_bake.py derives.
    script = textwrap.dedent(f"""
        import sys
        sys.path[:0] = [{str(ROOT)!r}, {str(ROOT / "tests" / "blender")!r}] + {[p for p in sys.path if p.endswith("site-packages")]!r}
        import numpy as np
        import bpy
        from test_world_bake import LAYOUT_TOLERANCE, direction_world, texel_directions
        from adaptive_ppm_addon.export.world_bake import BAKE_HEIGHT, BAKE_WIDTH, bake_world
        rgb = bake_world(direction_world()).pixels.rgb.reshape(BAKE_HEIGHT, BAKE_WIDTH, 3)
        error = float(np.abs(rgb - (0.5 + 0.5 * texel_directions())).max())
        print("LAYOUT", error, LAYOUT_TOLERANCE)
        """)
    run = subprocess.run([BLENDER, "-b", "--factory-startup", "--python-exit-code", "1", "--python-expr", script],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    error, tolerance = (float(x) for x in re.search(r"LAYOUT (\S+) (\S+)", run.stdout).groups())
    assert error < tolerance, (error, tolerance)


def _cycles_3_render(blend, output, samples, seed=1, bounces=8):
    """Render `blend` with Blender 3.4's own Cycles as measure.cycles sets it (which 3.4's Python, without
    numpy, cannot import) into the EXR `output`."""
    script = textwrap.dedent(f"""
        import bpy
        scene = bpy.context.scene
        scene.render.engine = 'CYCLES'
        c = scene.cycles
        c.device, c.samples, c.seed, c.use_adaptive_sampling, c.use_denoising = 'CPU', {samples}, {seed}, False, False
        c.pixel_filter_type, c.filter_width, c.blur_glossy = 'BOX', 1.0, 0.0
        c.max_bounces = c.diffuse_bounces = c.glossy_bounces = c.transmission_bounces = {bounces}
        c.sample_clamp_direct = c.sample_clamp_indirect = 0.0
        scene.render.image_settings.file_format = 'OPEN_EXR'
        scene.render.filepath, scene.render.use_file_extension = {str(output)!r}, False
        bpy.ops.render.render(write_still=True)
        """)
    run = subprocess.run([BLENDER, "-b", str(blend), "--python-exit-code", "1", "--python-expr", script],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    return rgba(read_exr(output))[..., :3]


@pytest.mark.skipif(BLENDER is None, reason="no `blender` binary on PATH")
def test_blender_3_bakes_a_sky_world_with_its_own_cycles(tmp_path):
    # Issue 21: a Nishita Sky Texture (3.4's) is baked by the binary's own Cycles (the add-on starts it with
    # --factory-startup) and lights a cube on a floor as that Cycles renders it: the image's mean agrees
    # within 3% plus 3 standard errors of the two engines' seed-to-seed spread.
    blend = _blend_made_by_the_binary(tmp_path, extra="""
        import math
        for obj in list(bpy.data.objects):
            bpy.data.objects.remove(obj)
        bpy.ops.mesh.primitive_plane_add(size=8.0)
        bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0.0, 0.0, 0.5))
        camera = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
        camera.location, camera.rotation_euler = (0.0, -5.0, 2.5), (math.radians(68.0), 0.0, 0.0)
        scene.collection.objects.link(camera)
        scene.camera = camera
        world = bpy.data.worlds.new("sky")
        world.use_nodes = True
        sky = world.node_tree.nodes.new('ShaderNodeTexSky')
        sky.sky_type, sky.sun_elevation, sky.sun_rotation = 'NISHITA', math.radians(30.0), math.radians(60.0)
        world.node_tree.links.new(sky.outputs[0], world.node_tree.nodes["Background"].inputs["Color"])
        world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.05
        scene.world = world
        scene.render.resolution_x, scene.render.resolution_y = 32, 32
        """)
    means, said = {"ours": [], "cycles": []}, ""
    for seed in (1, 2):
        output = tmp_path / f"ours_{seed}.exr"
        run = subprocess.run([BLENDER, "-b", str(blend), "--python-exit-code", "1", "-P", str(ADDON_SCRIPT), "--",
                              "-o", str(output), "--no-png", "--passes", "16", "--photons", "20000",
                              "--seed", str(seed)], capture_output=True, text=True, timeout=300)
        assert run.returncode == 0, run.stdout + run.stderr
        said += run.stdout + run.stderr
        means["ours"].append(rgba(read_exr(output))[..., :3].mean())
        means["cycles"].append(_cycles_3_render(blend, tmp_path / f"cycles_{seed}.exr", 64, seed).mean())
    assert "'sky' (evaluated by Cycles into a 1024x512 environment image" in said, said[-3000:]
    assert "could not be baked" not in said, said[-3000:]
    ours, cycles = np.mean(means["ours"]), np.mean(means["cycles"])
    spread = math.sqrt(sum((a - b) ** 2 / 2 for a, b in (means["ours"], means["cycles"])) / 2)
    assert abs(ours - cycles) <= 0.03 * cycles + 3 * spread, (means, spread)


@pytest.mark.skipif(BLENDER is None, reason="no `blender` binary on PATH")
def test_blender_3_voronoi_cells_are_its_own_cycles_cells(tmp_path):
    # Blender 3.4 (as 4.5) hashes Voronoi cells by their float coordinates, 5.0 by their integers: the binary's
    # Voronoi colours (an Emission plane seen from above, each cell one colour) are 3.4's Cycles' own cell for
    # cell. Pixels on cell edges mix two colours in both engines; inside the cells they agree to float rounding
    # (0.002), where another hash would give other colours nearly everywhere.
    blend = _blend_made_by_the_binary(tmp_path, extra="""
        for obj in list(bpy.data.objects):
            bpy.data.objects.remove(obj)
        scene.world = None
        bpy.ops.mesh.primitive_plane_add(size=2.0)
        material = bpy.data.materials.new("cells")
        material.use_nodes = True
        tree = material.node_tree
        for n in list(tree.nodes):
            if n.type != 'OUTPUT_MATERIAL':
                tree.nodes.remove(n)
        emission = tree.nodes.new('ShaderNodeEmission')
        voronoi = tree.nodes.new('ShaderNodeTexVoronoi')
        voronoi.inputs["Scale"].default_value = 3.0
        tree.links.new(voronoi.outputs["Color"], emission.inputs["Color"])
        tree.links.new(emission.outputs[0], tree.nodes["Material Output"].inputs["Surface"])
        bpy.context.object.data.materials.append(material)
        camera = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
        camera.data.type, camera.data.ortho_scale, camera.location = 'ORTHO', 2.0, (0.0, 0.0, 3.0)
        scene.collection.objects.link(camera)
        scene.camera = camera
        scene.render.resolution_x, scene.render.resolution_y = 48, 48
        """)
    output = tmp_path / "ours.exr"
    run = subprocess.run([BLENDER, "-b", str(blend), "--python-exit-code", "1", "-P", str(ADDON_SCRIPT), "--",
                          "-o", str(output), "--no-png", "--passes", "16", "--photons", "1000"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "'cells'" not in run.stdout + run.stderr, (run.stdout + run.stderr)[-2000:]
    ours = rgba(read_exr(output))[..., :3]
    cycles = _cycles_3_render(blend, tmp_path / "cycles.exr", 16, bounces=0)
    agree = (np.abs(ours - cycles) <= 0.002).all(axis=-1)
    assert agree.mean() > 0.75, agree.mean()


@pytest.mark.skipif(BLENDER is None, reason="no `blender` binary on PATH")
def test_blender_binary_fails_clearly_without_output(tmp_path):
    run = subprocess.run([BLENDER, "-b", "--factory-startup", "-P", str(ADDON_SCRIPT), "--",
                          "-o", str(tmp_path / "out.webm")], capture_output=True, text=True, timeout=300)
    assert run.returncode != 0 and "unsupported output extension" in run.stdout + run.stderr


def _module_render(tmp_path, *options):
    return subprocess.run([sys.executable, "-m", "adaptive_ppm_addon", "render", *options], cwd=tmp_path,
                          env=_environment(), capture_output=True, text=True, timeout=300)


def _without_tracebacks(run):
    assert "Traceback" not in run.stdout + run.stderr, run.stdout + run.stderr


# -- bad input: refused with the range of the setting, never clamped or dropped in silence -----------

def _range_of(prop):
    """The range as the property definition has it (the add-on must not restate the numbers)."""
    if prop.type == 'INT':
        return f"{prop.hard_min} to {prop.hard_max}"
    return f"{float(f'{prop.hard_min:.6g}'):g} to {float(f'{prop.hard_max:.6g}'):g}"  # float32 as written


@pytest.mark.parametrize("option, value, setting", [
    ("--alpha", "0.001", "alpha"),         # was rendered at 0.01
    ("--alpha", "0.995", "alpha"),
    ("--threads", "2000", "threads"),      # was accepted above 1024
    ("--photons", "0", "photons_per_pass"),
])
def test_out_of_range_settings_are_refused_with_the_settings_range(tmp_path, option, value, setting):
    prop = bpy.types.Scene.bl_rna.properties["adaptive_ppm"].fixed_type.properties[setting]
    run = _module_render(tmp_path, "-o", "x.exr", option, value)
    assert run.returncode == 2, run.stdout + run.stderr
    assert f"argument {option}: {value} is out of range ({prop.name}: {_range_of(prop)})" in run.stderr
    assert not (tmp_path / "x.exr").exists()


def test_a_resolution_blender_would_clamp_is_refused(tmp_path):
    prop = bpy.types.RenderSettings.bl_rna.properties["resolution_x"]
    run = _module_render(tmp_path, "-o", "x.exr", "--resolution", "2x8")
    assert run.returncode == 2 and f"({prop.name}: {_range_of(prop)})" in run.stderr


@pytest.mark.parametrize("output", ["x.png", "x.jpg"])
def test_maps_without_an_exr_output_are_refused(tmp_path, output):
    run = _module_render(tmp_path, "-o", output, "--maps")
    assert run.returncode == 2 and "--maps: the per-pixel passes need an .exr output" in run.stderr


def test_a_time_limit_alone_renders_for_that_long_whatever_the_pass_count():
    from adaptive_ppm_addon.cli import headless
    parser = headless.add_render_options(argparse.ArgumentParser())
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    default_passes = scene.adaptive_ppm.passes
    assert default_passes > 0
    headless.apply_options(scene, parser.parse_args(["-o", "x.exr", "--time-limit", "0.5"]))
    assert scene.adaptive_ppm.passes == 0 and scene.adaptive_ppm.time_limit == 0.5  # 0: until the time limit
    headless.apply_options(scene, parser.parse_args(["-o", "x.exr", "--time-limit", "0.5", "--passes", "7"]))
    assert scene.adaptive_ppm.passes == 7, "both given: whichever comes first"
    scene.adaptive_ppm.passes = default_passes
    headless.apply_options(scene, parser.parse_args(["-o", "x.exr", "--time-limit", "0"]))
    assert scene.adaptive_ppm.passes == default_passes, "no limit: the pass count stays"


# -- failures: one line and exit status 1, no traceback, no crash ---------------------------------------

def test_an_impossible_resolution_says_the_memory_it_needs(tmp_path):
    run = _module_render(tmp_path, "-o", "big.exr", "--resolution", "65536x65536", "--passes", "1")
    assert run.returncode == 1, run.stdout + run.stderr  # was a segfault (139) after std::bad_alloc
    _without_tracebacks(run)
    said = [line for line in (run.stdout + run.stderr).splitlines() if "GiB of memory" in line]
    assert len(said) == 1 and "65536x65536" in said[0], run.stdout + run.stderr


# The `render` command in a process whose address space is limited to what it uses now plus
# MARGIN: the machine has the memory (the check before rendering lets it start), the process not.
LIMITED_RENDER = """
import resource, sys
import bpy, adaptive_ppm_native
from adaptive_ppm_addon.cli import commands
size = next(int(line.split()[1]) * 1024 for line in open("/proc/self/status") if line.startswith("VmSize:"))
resource.setrlimit(resource.RLIMIT_AS, (size + int(sys.argv[1]), size + int(sys.argv[1])))
sys.exit(commands.run_module(sys.argv[2:]))
"""


def test_memory_that_runs_out_in_the_renderer_is_one_line(tmp_path):
    # 4000x4000 pixels: 1 GiB of per-pixel state (64 bytes a pixel) in Renderer(...), against 400 MiB to spare.
    run = subprocess.run([sys.executable, "-c", LIMITED_RENDER, str(400 * 2**20), "render", "-o", "big.exr",
                          "--resolution", "4000x4000", "--passes", "1", "--photons", "1000"], cwd=tmp_path,
                         env=_environment(), capture_output=True, text=True, timeout=300)
    assert run.returncode == 1, run.stdout + run.stderr  # was a traceback of MemoryError (std::bad_alloc)
    _without_tracebacks(run)
    said = [line for line in (run.stdout + run.stderr).splitlines() if "out of memory" in line]
    assert len(said) == 1 and "4000x4000" in said[0] and "GiB" in said[0], run.stdout + run.stderr
    assert not (tmp_path / "big.exr").exists()


def test_an_output_under_a_file_is_one_line(tmp_path):
    (tmp_path / "afile").write_text("not a folder")
    run = _module_render(tmp_path, "-o", str(tmp_path / "afile" / "x.exr"), *QUICK)
    assert run.returncode == 1
    _without_tracebacks(run)
    assert run.stderr.strip().splitlines() == [
        f"adaptive_ppm: cannot write {tmp_path / 'afile' / 'x.exr'}: {tmp_path / 'afile'} is a file, not a folder"]


def _unique_lines(text):
    lines = [line for line in text.splitlines() if line.strip()]
    return len(lines) == len(set(lines))


def test_an_unwritable_output_says_so_once(tmp_path):
    run = _module_render(tmp_path, "-o", "/proc/x.exr", *QUICK)
    assert run.returncode == 1
    _without_tracebacks(run)
    assert run.stderr.count("/proc/x.exr") == 1 and "cannot write /proc/x.exr" in run.stderr, run.stderr
    assert "Pass 1" not in run.stdout, "checked before rendering"


def test_an_engine_error_is_said_once(tmp_path):
    run = _module_render(tmp_path, "-o", "x.exr", "--passes", "0", "--resolution", "8x8")
    assert run.returncode == 1
    assert (run.stdout + run.stderr).count("set Passes, a Time Limit or a Noise Threshold") == 1, run.stdout + run.stderr
    assert _unique_lines(run.stderr)


# -- frames -------------------------------------------------------------------------------------------

def test_hashes_in_the_output_name_become_the_frame_number(tmp_path):
    run = _module_render(tmp_path, "-o", "seq/frame_####.exr", "--frame", "2", *QUICK)
    assert run.returncode == 0, run.stdout + run.stderr
    assert sorted(p.name for p in (tmp_path / "seq").iterdir()) == ["frame_0002.exr", "frame_0002.png"]


@pytest.mark.parametrize("template", ["/out/frame_####.exr", "/out/f#_##x.exr", "/out/f_#.exr", "/o#t/f_###.exr"])
def test_the_frame_naming_of_render_and_farm_is_blenders(empty_file, template):
    # One function names the frames of `render` and `farm`; Blender's own frame_path is the reference.
    from adaptive_ppm_addon.cli import output_files
    empty_file.render.use_file_extension = False
    empty_file.render.filepath = template
    for frame in (-5, 0, 7, 12345):
        assert str(output_files.frame_path(template, frame)) == empty_file.render.frame_path(frame=frame), (template, frame)


def test_a_frame_range_renders_each_frame_in_one_process(tmp_path):
    run = _module_render(tmp_path, "-o", "seq/f_###.exr", "--frames", "3-5", "--no-png", *QUICK)
    assert run.returncode == 0, run.stdout + run.stderr
    assert sorted(p.name for p in (tmp_path / "seq").iterdir()) == ["f_003.exr", "f_004.exr", "f_005.exr"]
    for name in ("f_003.exr", "f_005.exr"):
        _check_cornell_image(tmp_path / "seq" / name, 24, 16)
    assert [line.split(":")[1] for line in run.stdout.splitlines() if line.startswith("adaptive_ppm: frame")] \
        == [" frame 3", " frame 4", " frame 5"]


def test_a_frame_range_without_hashes_is_refused(tmp_path):
    run = _module_render(tmp_path, "-o", "same.exr", "--frames", "1-2", *QUICK)
    assert run.returncode == 2 and "put '#' in the output name" in run.stderr


# -- logs -----------------------------------------------------------------------------------------------

def test_one_render_job_says_each_warning_once():
    from adaptive_ppm_addon.export.report import ExportReport, RenderJob
    job = RenderJob()

    def said(job):
        report = ExportReport()
        report.approximate('Material', "Plastic", "Principled specular layer ignored")
        report.warn("The scene has no light")
        return job.unsaid(report.messages())

    job.begin()
    assert len(said(job)) == 2
    assert said(job) == [], "the next frame of the same job"
    job.begin()
    assert len(said(job)) == 2, "a new render job says them again"
    with job.hold():
        assert len(said(job)) == 2
        job.begin()  # Blender's render_init of each frame that a headless command renders
        assert said(job) == []


def _blender_render(blend, *options):
    return subprocess.run([BLENDER, "-b", str(blend), "--python-exit-code", "1", "-P", str(ADDON_SCRIPT), "--",
                           *options], capture_output=True, text=True, timeout=300)


@pytest.mark.skipif(BLENDER is None, reason="no `blender` binary on PATH")
def test_blender_binary_prints_progress_about_once_a_second_not_per_pass(tmp_path):
    blend = _blend_made_by_the_binary(tmp_path)
    passes = 300  # tiny passes: far more passes than seconds on any machine
    run = _blender_render(blend, "-o", str(tmp_path / "x.exr"), "--passes", str(passes), "--photons", "100",
                          "--threads", "1", "--resolution", "8x8", "--no-png")
    assert run.returncode == 0, run.stdout + run.stderr
    progress = [line for line in run.stdout.splitlines() if "| Pass " in line]
    # The binary prints every update_stats(): the render loop must call it only when a line
    # is due (its rate is checked on a scripted clock below), not once per pass.
    assert 2 <= len(progress) < passes // 2, progress
    assert progress[-1].split("| Pass ")[1].startswith(f"{passes}/{passes}")


def test_progress_is_printed_once_a_second_of_the_render_loops_clock(empty_file, tmp_path, scripted_engine, capfd):
    # 0.25 s per pass on the loop's clock: a line at pass 1, then one per second (passes 5 and
    # 9), and the final line at pass 12.
    from adaptive_ppm_addon import engine
    assert engine.PRINT_INTERVAL_SECONDS == 1.0
    scene = build(scenes.cornell_box(), 8, 8, passes=12, photons_per_pass=200, threads=1)
    scripted_engine(scene, QuarterSecondPasses())
    capfd.readouterr()
    render_exr(scene, tmp_path / "progress.exr")
    progress = [line for line in capfd.readouterr().out.splitlines() if line.startswith("Adaptive PPM | Pass ")]
    assert [int(line.split("Pass ")[1].split("/")[0]) for line in progress] == [1, 5, 9, 12], progress


@pytest.mark.parametrize("settings, words, not_words", [
    # sampled direct light without bounces traces no photon: the line says so, not "Mean alpha 0.000 | mu 0"
    (dict(max_bounces=0), "| No photons (direct light only) |", "Mean alpha"),
    # photons from the box's lamp land on its walls (79% gathered; some leave by the open front): the count, the
    # share gathered, the radius rule's state
    (dict(direct_light='PHOTONS'), "% used) | Mean alpha 0.", "No photons"),
])
def test_the_progress_line_says_what_the_photons_did(empty_file, tmp_path, capfd, settings, words, not_words):
    scene = build(scenes.cornell_box(), 8, 8, passes=2, photons_per_pass=2000, threads=1, **settings)
    capfd.readouterr()
    render_exr(scene, tmp_path / "line.exr")
    lines = [line for line in capfd.readouterr().out.splitlines() if line.startswith("Adaptive PPM | Pass 2/2")]
    assert lines and words in lines[-1] and not_words not in lines[-1], lines


@pytest.mark.skipif(BLENDER is None, reason="no `blender` binary on PATH")
def test_blender_binary_renders_a_frame_range_and_warns_once_in_its_own_words(tmp_path):
    # A Principled BSDF at its defaults: Blender 3.4's model is read as 4.x's (one summary warning).
    blend = _blend_made_by_the_binary(tmp_path, """
        plastic = bpy.data.materials.new("Plastic")
        plastic.use_nodes = True
        bpy.data.objects["block"].data.materials.clear()
        bpy.data.objects["block"].data.materials.append(plastic)
        """)
    run = _blender_render(blend, "-o", str(tmp_path / "seq" / "f_##.exr"), "--frames", "1-3", "--no-png",
                          "--passes", "1", "--photons", "1000", "--threads", "1")
    assert run.returncode == 0, run.stdout + run.stderr
    assert sorted(p.name for p in (tmp_path / "seq").iterdir()) == ["f_01.exr", "f_02.exr", "f_03.exr"]
    output = run.stdout + run.stderr
    warnings = [line for line in output.splitlines() if "approximated materials" in line]
    assert len(warnings) == 1, output  # was once per frame
    # Blender 3.4 calls the socket "Specular" ("Specular IOR Level" is 4.0's name).
    assert "'Plastic'" in warnings[0] and "(Specular 0.50)" in warnings[0], warnings


@pytest.mark.skipif(BLENDER is None, reason="no `blender` binary on PATH")
def test_blenders_own_animation_option_renders_with_the_scripts_settings(tmp_path):
    blend = _blend_made_by_the_binary(tmp_path)
    # -s/-e/-a after -P: the script sets the scene up and returns, then Blender renders frames 2 and 3.
    run = subprocess.run([BLENDER, "-b", str(blend), "--python-exit-code", "1", "-P", str(ADDON_SCRIPT),
                          "-s", "2", "-e", "3", "-a", "--", "-o", str(tmp_path / "anim" / "f_###.exr"),
                          "--passes", "2", "--photons", "5000", "--threads", "1"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    assert sorted(p.name for p in (tmp_path / "anim").iterdir()) == ["f_002.exr", "f_003.exr"]
    _check_cornell_image(tmp_path / "anim" / "f_003.exr", 20, 20)
    assert run.stdout.count("Pass 2/2") == 2, "both frames rendered by Adaptive PPM with --passes 2"

    refused = subprocess.run([BLENDER, "-b", str(blend), "-P", str(ADDON_SCRIPT), "-a", "--",
                              "-o", str(tmp_path / "f_#.exr"), "--frames", "1-2"],
                             capture_output=True, text=True, timeout=300)
    assert refused.returncode == 2 and "choose frames with Blender's options" in refused.stderr


def test_module_entry_denoise_option_denoises_the_image(tmp_path):
    images = {}
    for name, extra in (("raw", []), ("denoised", ["--denoise"])):
        output = tmp_path / f"{name}.exr"
        run = _module_render(tmp_path, "-o", str(output), "--no-png", *QUICK, *extra)
        assert run.returncode == 0, run.stdout + run.stderr
        _without_tracebacks(run)
        images[name] = rgba(read_exr(output))
    raw, denoised = images["raw"], images["denoised"]
    np.testing.assert_array_equal(denoised[..., 3], raw[..., 3])
    assert (denoised[..., :3] != raw[..., :3]).any(axis=-1).mean() > 0.5
    # A denoiser smooths: neighbouring pixels differ less than in the raw image.
    def roughness(image):
        return np.abs(np.diff(image[..., :3], axis=1)).mean()
    assert roughness(denoised) < roughness(raw)


@pytest.mark.skipif(BLENDER is None, reason="no `blender` binary on PATH")
def test_blender_binary_without_openimagedenoise_says_so_once_and_renders(tmp_path):
    blend = _blend_made_by_the_binary(tmp_path)
    output = tmp_path / "x.exr"
    run = _blender_render(blend, "-o", str(output), "--passes", "2", "--photons", "2000", "--threads", "1",
                          "--no-png", "--denoise")
    assert run.returncode == 0, run.stdout + run.stderr
    _without_tracebacks(run)
    said = [line for line in (run.stdout + run.stderr).splitlines() if "OpenImageDenoise" in line]
    assert len(said) == 1 and "does not provide" in said[0], said  # Debian's 3.4 is built without OIDN
    _check_cornell_image(output, 20, 20)
