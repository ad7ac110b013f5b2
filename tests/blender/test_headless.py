"""If this fails, a pipeline cannot render without the user interface: the bpy module entry
(`python -m adaptive_ppm_addon render`) or the real `blender -b file.blend -P script` with
Debian's Blender 3.4 (a classic add-on) does not write the image."""
import os
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from conftest import ROOT, read_exr, rgba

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
])
def test_module_entry_reports_bad_arguments(tmp_path, options, said):
    run = subprocess.run([sys.executable, "-m", "adaptive_ppm_addon", "render", "-o", str(tmp_path / "x.exr"),
                          *options], env=_environment(), capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and said in run.stderr


BLENDER = shutil.which("blender")


@pytest.mark.skipif(BLENDER is None, reason="no `blender` binary on PATH (CI installs Debian's 3.4.1)")
def test_blender_binary_renders_a_saved_blend(tmp_path):
    # The .blend is made by the same binary (a 5.0 file would not open in 3.4).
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
        bpy.ops.wm.save_as_mainfile(filepath={str(blend)!r})
        """)
    made = subprocess.run([BLENDER, "-b", "--factory-startup", "--python-exit-code", "1",
                           "--python-expr", make_blend], capture_output=True, text=True, timeout=300)
    assert made.returncode == 0 and blend.exists(), made.stdout + made.stderr

    output = tmp_path / "from_blender.exr"
    run = subprocess.run([BLENDER, "-b", str(blend), "--python-exit-code", "1", "-P", str(ADDON_SCRIPT), "--",
                          "-o", str(output), "--passes", "2", "--photons", "5000", "--threads", "1",
                          "--beta", "0.5"], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "Pass 2/2" in run.stdout
    _check_cornell_image(output, 20, 20)
    assert output.with_suffix(".png").exists()


@pytest.mark.skipif(BLENDER is None, reason="no `blender` binary on PATH")
def test_blender_binary_fails_clearly_without_output(tmp_path):
    run = subprocess.run([BLENDER, "-b", "--factory-startup", "-P", str(ADDON_SCRIPT), "--",
                          "-o", str(tmp_path / "out.webm")], capture_output=True, text=True, timeout=300)
    assert run.returncode != 0 and "unsupported output extension" in run.stdout + run.stderr
