"""If this fails, the packaged extension is broken: the zip does not validate, does not
install with its native wheel into a fresh user folder, or does not render from there."""
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from conftest import ROOT, read_exr, rgba

BUILD_COMMAND = ROOT / "tools" / "build_extension"


@pytest.fixture(scope="module")
def extension_zip(tmp_path_factory):
    """The zip built (and validated) by tools/build_extension. Building the native wheel
    takes minutes of CPU, so the command reuses a wheel already built for the current
    native/ sources (build/extension/wheels); only the packaging runs every time."""
    output = tmp_path_factory.mktemp("dist")
    run = subprocess.run([str(BUILD_COMMAND), str(output)], capture_output=True, text=True, timeout=1800)
    assert run.returncode == 0, run.stdout + run.stderr
    return Path(run.stdout.strip().splitlines()[-1])


def test_zip_contains_code_manifest_and_wheel(extension_zip):
    import zipfile
    names = zipfile.ZipFile(extension_zip).namelist()
    assert "blender_manifest.toml" in names and "__init__.py" in names and "engine.py" in names
    assert "export/mesh.py" in names
    wheels = [n for n in names if n.startswith("wheels/adaptive_ppm_native-") and n.endswith(".whl")]
    assert len(wheels) == 1
    manifest = zipfile.ZipFile(extension_zip).read("blender_manifest.toml").decode()
    assert f'"./{wheels[0]}"' in manifest and 'id = "adaptive_ppm"' in manifest
    assert 'blender_version_min = "4.2.0"' in manifest and "GPL-3.0-or-later" in manifest
    assert not [n for n in names if "__pycache__" in n]


def test_zip_installs_with_its_wheel_and_renders(extension_zip, tmp_path):
    user = tmp_path / "user"
    output = tmp_path / "from_extension.exr"
    script = textwrap.dedent(f"""
        import importlib, sys
        from pathlib import Path
        import bpy
        bpy.ops.extensions.package_install_files(filepath={str(extension_zip)!r}, repo='user_default',
                                                 enable_on_install=True)
        module = "bl_ext.user_default.adaptive_ppm"
        assert module in bpy.context.preferences.addons, list(bpy.context.preferences.addons.keys())
        # The wheel's copy of the engine must be the one used, not the developer's virtual environment.
        wheel_site = next(Path({str(user)!r}).rglob("site-packages"))
        assert any(wheel_site.glob("adaptive_ppm_native/_core*.so")), "the wheel was not installed"
        sys.path.insert(0, str(wheel_site))
        assert "adaptive_ppm_native" not in sys.modules
        builtin_scene = importlib.import_module(module + ".builtin_scene")
        scene = builtin_scene.cornell_box_scene()
        import adaptive_ppm_native
        assert Path(adaptive_ppm_native.__file__).is_relative_to(wheel_site), adaptive_ppm_native.__file__
        scene.render.resolution_x, scene.render.resolution_y = 16, 16
        scene.adaptive_ppm.passes, scene.adaptive_ppm.photons_per_pass = 2, 5000
        scene.render.image_settings.file_format = 'OPEN_EXR'
        scene.render.filepath = {str(output)!r}
        scene.render.use_file_extension = False
        bpy.ops.render.render(write_still=True, scene=scene.name)
        print("EXTENSION-RENDERED", adaptive_ppm_native.__file__)
        """)
    environment = dict(os.environ, BLENDER_USER_RESOURCES=str(user))
    environment.pop("PYTHONPATH", None)  # nothing from the checkout
    run = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=environment,
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0 and "EXTENSION-RENDERED" in run.stdout, run.stdout + run.stderr
    image = rgba(read_exr(output))
    assert image.shape == (16, 16, 4) and (image[..., :3].sum(axis=-1) > 0).mean() > 0.8
