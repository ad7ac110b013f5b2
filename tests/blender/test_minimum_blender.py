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
