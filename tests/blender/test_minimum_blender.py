"""If this fails, the add-on does not work in Blender 4.2 LTS, the minimum version its
manifest promises (registration twice, an operator render to EXR, the module entry)."""
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from conftest import ROOT, read_exr, rgba

# A Python with bpy 4.2 (tools/setup is to make .venv-bpy42; CI sets it up).
MINIMUM_PYTHON = Path(os.environ.get("ADAPTIVE_PPM_BPY_MINIMUM_PYTHON", ROOT / ".venv-bpy42" / "bin" / "python"))
pytestmark = pytest.mark.skipif(not MINIMUM_PYTHON.exists(), reason=f"no bpy 4.2 Python at {MINIMUM_PYTHON}")


def _environment():
    environment = dict(os.environ, PYTHONPATH=str(ROOT))
    # The engine comes from the main environment when the 4.2 one has no copy of its own
    # (same CPython 3.11 ABI); appended after the 4.2 environment's own packages.
    environment.setdefault("ADAPTIVE_PPM_SITE_PACKAGES",
                           str(next(Path(p) for p in sys.path if p.endswith("site-packages"))))
    return environment


def test_register_twice_and_render_in_blender_4_2(tmp_path):
    output = tmp_path / "minimum.exr"
    script = textwrap.dedent(f"""
        import bpy
        assert bpy.app.version[:2] == (4, 2), bpy.app.version
        import adaptive_ppm_addon
        for _ in range(2):
            adaptive_ppm_addon.register()
            adaptive_ppm_addon.unregister()
            assert not hasattr(bpy.types.Scene, "adaptive_ppm")
        adaptive_ppm_addon.register()
        from adaptive_ppm_addon import builtin_scene, engine
        scene = builtin_scene.cornell_box_scene()
        scene.render.resolution_x = scene.render.resolution_y = 16
        scene.adaptive_ppm.passes, scene.adaptive_ppm.photons_per_pass = 2, 5000
        scene.render.image_settings.file_format = 'OPEN_EXR'
        scene.render.filepath = {str(output)!r}
        scene.render.use_file_extension = False
        bpy.ops.render.render(write_still=True, scene=scene.name)
        assert engine.last_render_stats["passes"] == 2, engine.last_render_stats
        adaptive_ppm_addon.unregister()  # bpy 4.2 crashes at exit while Python classes are registered
        print("RENDERED-IN-4.2")
        """)
    run = subprocess.run([str(MINIMUM_PYTHON), "-c", script], cwd=tmp_path, env=_environment(),
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0 and "RENDERED-IN-4.2" in run.stdout, run.stdout + run.stderr
    image = rgba(read_exr(output))
    assert image.shape == (16, 16, 4) and (image[..., :3].sum(axis=-1) > 0).mean() > 0.8


def test_module_entry_in_blender_4_2(tmp_path):
    output = tmp_path / "entry.exr"
    run = subprocess.run([str(MINIMUM_PYTHON), "-m", "adaptive_ppm_addon", "render", "-o", str(output),
                          "--passes", "2", "--photons", "5000", "--resolution", "20x12", "--threads", "1"],
                         cwd=tmp_path, env=_environment(), capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    assert rgba(read_exr(output)).shape == (12, 20, 4) and output.with_suffix(".png").exists()


def test_blender_4_2_names_our_passes_as_its_cycles_does(tmp_path):
    # Blender 4.2 names four passes IndexOB, IndexMA, Emit and Env (5.0 spells them out): each of our
    # passes, in a multilayer EXR of ours, has a part of the same name in Cycles' EXR of the same scene.
    script = textwrap.dedent(f"""
        import bpy
        import adaptive_ppm_addon
        adaptive_ppm_addon.register()
        from adaptive_ppm_addon import blender_passes
        scene = bpy.context.scene
        scene.render.resolution_x = scene.render.resolution_y = 8
        for prop in blender_passes.PROPERTIES:
            setattr(scene.view_layers[0], prop, True)
        scene.render.image_settings.file_format = 'OPEN_EXR_MULTILAYER'
        scene.render.use_file_extension = False
        scene.cycles.samples, scene.cycles.use_denoising = 1, False
        scene.adaptive_ppm.passes, scene.adaptive_ppm.photons_per_pass = 1, 1000
        for engine_id, name in (("CYCLES", "cycles"), ("ADAPTIVE_PPM", "ours")):
            scene.render.engine = engine_id
            scene.render.filepath = {str(tmp_path)!r} + "/" + name + ".exr"
            bpy.ops.render.render(write_still=True, scene=scene.name)
        adaptive_ppm_addon.unregister()
        print("RENDERED-IN-4.2")
        """)
    run = subprocess.run([str(MINIMUM_PYTHON), "-c", script], cwd=tmp_path, env=_environment(),
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0 and "RENDERED-IN-4.2" in run.stdout, run.stdout + run.stderr
    passes = {engine: {channel.rsplit(".", 1)[0] for part in read_exr(tmp_path / f"{engine}.exr").values()
                       for channel in part}
              for engine in ("cycles", "ours")}
    for name in ("ViewLayer.IndexOB", "ViewLayer.Emit", "ViewLayer.Env", "ViewLayer.CryptoAsset00"):
        assert name in passes["ours"], sorted(passes["ours"])
    assert passes["ours"] <= passes["cycles"], sorted(passes["ours"] - passes["cycles"])
