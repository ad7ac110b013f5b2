"""If this fails, the packaged extension is broken: the zip does not validate, is not named
for its platform, its wheel does not carry Embree and TBB (with their licences), it does not
install into a fresh user folder of bpy 5.0 or 4.2, the engine loads the system's Embree or
TBB instead of its own copies, or it cannot render twice beside Blender's own TBB."""
import json
import os
import shlex
import shutil
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest

from conftest import ROOT, read_exr, rgba
from test_minimum_blender import MINIMUM_PYTHON

BUILD_COMMAND = ROOT / "tools" / "build_extension"
BLENDER = shutil.which("blender")
MANYLINUX = "manylinux_2_34_x86_64"
SYSTEM_LIBRARY_FOLDERS = ("/usr/lib/x86_64-linux-gnu/", "/lib/x86_64-linux-gnu/")


@pytest.fixture(scope="module")
def extension_zip(tmp_path_factory):
    """The zip built (and validated) by tools/build_extension. Building the native wheel
    takes minutes of CPU, so the command reuses a wheel already built for the current
    native/ sources (build/extension/wheels); the repair and the packaging run every time."""
    output = tmp_path_factory.mktemp("dist")
    run = subprocess.run([str(BUILD_COMMAND), str(output)], capture_output=True, text=True, timeout=1800)
    assert run.returncode == 0, run.stdout + run.stderr
    return Path(run.stdout.strip().splitlines()[-1])


def _wheel_name(extension_zip):
    names = zipfile.ZipFile(extension_zip).namelist()
    wheels = [n for n in names if n.startswith("wheels/adaptive_ppm_native-") and n.endswith(".whl")]
    assert len(wheels) == 1, wheels
    return wheels[0]


def test_zip_contains_code_manifest_and_wheel(extension_zip):
    names = zipfile.ZipFile(extension_zip).namelist()
    assert "blender_manifest.toml" in names and "__init__.py" in names and "engine.py" in names
    assert "export/mesh.py" in names
    # The command line and its launcher ship with the add-on (`blender -b -P <extension>/headless.py`).
    assert {"headless.py", "cli/headless.py", "cli/farm.py", "cli/still_merge.py", "cli/output_files.py"} <= set(names)
    wheel = _wheel_name(extension_zip)
    manifest = zipfile.ZipFile(extension_zip).read("blender_manifest.toml").decode()
    assert f'"./{wheel}"' in manifest and 'id = "adaptive_ppm"' in manifest
    assert 'blender_version_min = "4.2.0"' in manifest and 'license = ["SPDX:GPL-3.0-or-later"]' in manifest
    assert not [n for n in names if "__pycache__" in n]


def test_zip_and_wheel_name_the_same_platform(extension_zip):
    """The zip is named for the one platform its manifest lists; the wheel is tagged for that
    platform's manylinux policy, not the build machine's bare `linux_x86_64`."""
    assert extension_zip.name == "adaptive_ppm-0.1.0-linux_x64.zip"
    manifest = zipfile.ZipFile(extension_zip).read("blender_manifest.toml").decode()
    generated = manifest.split("[build.generated]", 1)[1]
    assert 'platforms = ["linux-x64"]' in generated
    wheel = _wheel_name(extension_zip)
    assert wheel.endswith(f"-cp311-cp311-{MANYLINUX}.whl") and f'"./{wheel}"' in generated


def test_wheel_carries_embree_tbb_and_their_licences(extension_zip, tmp_path):
    wheel_path = tmp_path / "native.whl"
    wheel_path.write_bytes(zipfile.ZipFile(extension_zip).read(_wheel_name(extension_zip)))
    wheel = zipfile.ZipFile(wheel_path)
    names = wheel.namelist()
    libraries = [n for n in names if n.startswith("adaptive_ppm_native.libs/") and not n.endswith("/")]
    assert any(Path(n).name.startswith("libembree3-") for n in libraries), libraries
    assert any(Path(n).name.startswith("libtbb-") for n in libraries), libraries
    licences = "adaptive_ppm_native-0.1.0.dist-info/licenses/vendored/"
    apache = wheel.read(licences + "common-licenses/Apache-2.0").decode()
    assert "Apache License" in apache and "Version 2.0" in apache and "4. Redistribution" in apache
    for package, upstream in (("libembree3-3", "embree"), ("libtbb12", "oneTBB")):
        notice = wheel.read(f"{licences}{package}/copyright").decode()
        assert f"Upstream-Name: {upstream}" in notice and "Intel Corporation" in notice
    summary = wheel.read(licences + "README.txt").decode()
    assert all(n in summary for n in libraries)
    metadata = wheel.read("adaptive_ppm_native-0.1.0.dist-info/METADATA").decode()
    assert "License-Expression: GPL-3.0-or-later AND Apache-2.0" in metadata
    assert "License-File: vendored/common-licenses/Apache-2.0" in metadata
    # Every file in the wheel is in its RECORD with the hash pip checks on install.
    record = wheel.read("adaptive_ppm_native-0.1.0.dist-info/RECORD").decode()
    recorded = {line.split(",")[0] for line in record.splitlines() if line}
    assert recorded == {n for n in names if not n.endswith("/")}


# Installs the zip into a fresh user folder, renders the built-in Cornell box twice in one
# session and reports which Embree and TBB files the process has mapped.
INSTALL_AND_RENDER_TWICE = """
import importlib, json, sys
from pathlib import Path
import bpy
import addon_utils
zip_path, user, outputs = {zip!r}, Path({user!r}), {outputs!r}
bpy.ops.extensions.package_install_files(filepath=zip_path, repo='user_default', enable_on_install=True)
module = "bl_ext.user_default.adaptive_ppm"
assert module in bpy.context.preferences.addons, list(bpy.context.preferences.addons.keys())
wheel_site = next(user.rglob("site-packages"))
assert any(wheel_site.glob("adaptive_ppm_native/_core*.so")), "the wheel was not installed"
# The wheel's copy of the engine must be the one used, not a developer's virtual environment.
sys.path.insert(0, str(wheel_site))
assert "adaptive_ppm_native" not in sys.modules
builtin_scene = importlib.import_module(module + ".builtin_scene")
engine = importlib.import_module(module + ".engine")
scene = builtin_scene.cornell_box_scene()
scene.render.resolution_x, scene.render.resolution_y = 16, 16
scene.adaptive_ppm.passes, scene.adaptive_ppm.photons_per_pass = 2, 5000
scene.render.image_settings.file_format = 'OPEN_EXR'
scene.render.use_file_extension = False
for output in outputs:
    scene.render.filepath = output
    bpy.ops.render.render(write_still=True, scene=scene.name)
    assert engine.last_render_stats["passes"] == 2, engine.last_render_stats
import adaptive_ppm_native
mapped = sorted({{line.split(None, 5)[5].strip() for line in open("/proc/self/maps") if len(line.split(None, 5)) == 6}})
print("MAPPED " + json.dumps({{
    "native": adaptive_ppm_native.__file__, "wheel_site": str(wheel_site), "blender": bpy.utils.resource_path('LOCAL'),
    "libraries": [p for p in mapped if Path(p).name.startswith(("libembree", "libtbb"))],
    "licences": sorted(p.relative_to(wheel_site).as_posix() for p in wheel_site.rglob("*")
                       if p.is_file() and "/licenses/" in p.as_posix())}}))
addon_utils.disable(module, default_set=True)  # bpy 4.2 crashes at exit while Python classes are registered
"""


def _render_twice_from_the_zip(python, extension_zip, tmp_path, environment=None, prefix=()):
    user = tmp_path / "user"
    outputs = [str(tmp_path / f"render{i}.exr") for i in (1, 2)]
    script = INSTALL_AND_RENDER_TWICE.format(zip=str(extension_zip), user=str(user), outputs=outputs)
    environment = dict(environment or os.environ, BLENDER_USER_RESOURCES=str(user))
    environment.pop("PYTHONPATH", None)  # nothing from the checkout
    environment.pop("ADAPTIVE_PPM_SITE_PACKAGES", None)
    run = subprocess.run([*prefix, str(python), "-c", script], cwd=tmp_path, env=environment,
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    report = json.loads(next(line for line in run.stdout.splitlines() if line.startswith("MAPPED "))[7:])
    for output in outputs:
        image = rgba(read_exr(output))
        assert image.shape == (16, 16, 4) and (image[..., :3].sum(axis=-1) > 0).mean() > 0.8
    return user, report


def _assert_libraries_from_the_extension(user, report):
    wheel_site = Path(report["wheel_site"])
    assert wheel_site.is_relative_to(user) and Path(report["native"]).is_relative_to(wheel_site), report
    vendored = wheel_site / "adaptive_ppm_native.libs"
    libraries = [Path(p) for p in report["libraries"]]
    embree3 = [p for p in libraries if p.name.startswith("libembree3")]
    ours_tbb = [p for p in libraries if p.is_relative_to(vendored) and p.name.startswith("libtbb")]
    assert embree3 and all(p.is_relative_to(vendored) for p in embree3), libraries
    assert ours_tbb, libraries
    assert not [p for p in libraries if str(p).startswith(SYSTEM_LIBRARY_FOLDERS)], libraries
    # Blender's own TBB is loaded in the same process, beside the extension's.
    blender_folder = Path(report["blender"]).parent  # LOCAL is <blender>/<version>
    assert [p for p in libraries if p.is_relative_to(blender_folder) and p.name.startswith("libtbb")], libraries
    # The licences were installed with the libraries (Blender removes both when the extension is disabled).
    licences = "adaptive_ppm_native-0.1.0.dist-info/licenses/vendored/"
    assert {licences + "common-licenses/Apache-2.0", licences + "README.txt", licences + "libembree3-3/copyright",
            licences + "libtbb12/copyright"} <= set(report["licences"]), report["licences"]


def test_zip_installs_in_bpy_5_0_and_renders_twice_with_its_own_libraries(extension_zip, tmp_path):
    user, report = _render_twice_from_the_zip(sys.executable, extension_zip, tmp_path)
    _assert_libraries_from_the_extension(user, report)


def _private_mount_namespace_works():
    return shutil.which("unshare") and subprocess.run(["unshare", "-m", "true"], capture_output=True).returncode == 0


@pytest.mark.skipif(not _private_mount_namespace_works(), reason="needs root for `unshare -m` (CI runs as root)")
def test_zip_renders_on_a_system_without_embree_and_tbb(extension_zip, tmp_path):
    """A Blender user's machine without Debian's Embree and TBB packages: in a private mount
    namespace (the rest of the machine sees nothing) the system's libraries are made
    unreadable, by mounting /dev/null over them, before bpy starts."""
    system = [os.path.realpath(folder + name) for folder in SYSTEM_LIBRARY_FOLDERS[:1]
              for name in ("libembree3.so.3", "libtbb.so.12")]
    hide = " && ".join(f"mount --bind /dev/null {shlex.quote(p)}" for p in system if os.path.exists(p))
    prefix = ["unshare", "-m", "sh", "-c", f'{hide or "true"} && exec "$@"', "sh"]
    user, report = _render_twice_from_the_zip(sys.executable, extension_zip, tmp_path, prefix=prefix)
    _assert_libraries_from_the_extension(user, report)


def test_zip_renders_twice_with_blenders_tbb_in_the_global_scope(extension_zip, tmp_path):
    """The `blender` executable links its TBB (lib/libtbb.so.12, oneTBB 2021.13 in 5.0) itself, so
    that TBB is in the process's global symbol scope and the dynamic linker binds the extension's
    TBB calls to it first; the bpy module loads it privately. Preloading Blender's TBB gives the
    module the executable's situation: the extension must still load its own Embree and render."""
    import bpy
    blender_tbb = Path(bpy.utils.resource_path('LOCAL')).parent / "lib" / "libtbb.so.12"
    assert blender_tbb.is_file(), "bpy 5.0 ships its TBB in bpy/lib"
    environment = dict(os.environ, LD_PRELOAD=str(blender_tbb))
    user, report = _render_twice_from_the_zip(sys.executable, extension_zip, tmp_path, environment)
    _assert_libraries_from_the_extension(user, report)
    assert str(blender_tbb) in report["libraries"]


@pytest.mark.skipif(not MINIMUM_PYTHON.exists(), reason=f"no bpy 4.2 Python at {MINIMUM_PYTHON}")
def test_zip_installs_in_bpy_4_2_and_renders_twice_with_its_own_libraries(extension_zip, tmp_path):
    user, report = _render_twice_from_the_zip(MINIMUM_PYTHON, extension_zip, tmp_path)
    _assert_libraries_from_the_extension(user, report)


@pytest.mark.skipif(BLENDER is None, reason="no `blender` binary on PATH (CI installs Debian's 3.4.1)")
def test_classic_addon_in_blender_3_4_shares_its_system_tbb_and_renders_twice(tmp_path):
    """Debian's Blender 3.4 links the system's Embree 3 and TBB itself; the classic add-on from
    the checkout uses the engine built into .venv against the same libraries: one TBB in the
    process, and two renders in one session."""
    outputs = [str(tmp_path / f"render{i}.exr") for i in (1, 2)]
    script = textwrap.dedent(f"""
        import json, sys
        from pathlib import Path
        import bpy
        sys.path.insert(0, {str(ROOT)!r})
        import adaptive_ppm_addon
        adaptive_ppm_addon.register()
        from adaptive_ppm_addon import builtin_scene, engine
        scene = builtin_scene.cornell_box_scene()
        scene.render.resolution_x, scene.render.resolution_y = 16, 16
        scene.render.resolution_percentage = 100
        scene.adaptive_ppm.passes, scene.adaptive_ppm.photons_per_pass = 2, 5000
        scene.render.image_settings.file_format = 'OPEN_EXR'
        scene.render.use_file_extension = False
        for output in {outputs!r}:
            scene.render.filepath = output
            bpy.ops.render.render(write_still=True, scene=scene.name)
            assert engine.last_render_stats["passes"] == 2, engine.last_render_stats
        mapped = sorted({{line.split(None, 5)[5].strip() for line in open("/proc/self/maps")
                          if len(line.split(None, 5)) == 6}})
        print("MAPPED " + json.dumps([p for p in mapped if Path(p).name.startswith(("libembree", "libtbb"))]))
        """)
    environment = dict(os.environ)
    environment.pop("ADAPTIVE_PPM_SITE_PACKAGES", None)
    run = subprocess.run([BLENDER, "-b", "--factory-startup", "--python-exit-code", "1", "--python-expr", script],
                         cwd=tmp_path, env=environment, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    libraries = json.loads(next(line for line in run.stdout.splitlines() if line.startswith("MAPPED "))[7:])
    tbb = {os.path.realpath(p) for p in libraries if Path(p).name.startswith("libtbb.so")}
    embree = {os.path.realpath(p) for p in libraries if Path(p).name.startswith("libembree3")}
    assert len(tbb) == 1 and len(embree) == 1, libraries
    assert all(p.startswith(SYSTEM_LIBRARY_FOLDERS) for p in tbb | embree), libraries
    for output in outputs:
        image = rgba(read_exr(output))
        assert image.shape == (16, 16, 4) and (image[..., :3].sum(axis=-1) > 0).mean() > 0.8
