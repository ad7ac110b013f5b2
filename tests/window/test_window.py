"""If this fails, a user who opens Blender (Debian's 3.4, a real window under Xvfb with
software OpenGL), enables the add-on from the checkout and picks Adaptive PPM meets a
broken panel (a Python traceback in the console, a property a panel cannot find) in one of
the Properties tabs the engine touches, F12 does not put the image in the Render Result, or
the Rendered viewport does not show, refine and restart the engine's image and stop its
worker when the user leaves it. The screenshots of every step are kept in the test's tmp folder."""
import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

ROOT = Path(__file__).resolve().parents[2]
SESSION = Path(__file__).with_name("window_session.py")
BLENDER = shutil.which("blender")
XVFB_RUN = shutil.which("xvfb-run")
pytestmark = pytest.mark.skipif(BLENDER is None or XVFB_RUN is None,
                                reason="needs Debian's blender and xvfb-run (tools/setup installs both)")

# What Blender prints when Python code of a panel, timer or engine fails, or a layout
# names a property that does not exist.
CONSOLE_PROBLEMS = re.compile(r"Traceback \(most recent call last\)|rna_uiItem\w*: property not found|"
                              r"Error: Python|RecursionError")
TABS = ("render", "render_fixed_alpha", "output", "view_layer", "world", "light_point", "light_spot",
        "camera", "material", "world_none", "material_none", "render_no_camera", "render_window",
        "viewport_solid", "viewport_rendered", "viewport_rendered_later", "viewport_moved", "viewport_beta",
        "viewport_left")


@pytest.fixture(scope="module")
def window_session(tmp_path_factory):
    output = tmp_path_factory.mktemp("window")
    run = subprocess.run(
        [XVFB_RUN, "-a", "-s", "-screen 0 1280x800x24", BLENDER, "--factory-startup",
         "--python", str(SESSION), "--", str(ROOT), str(output)],
        capture_output=True, text=True, timeout=240)
    console = run.stdout + run.stderr
    (output / "console.txt").write_text(console)
    session_file = output / "session.json"
    assert session_file.exists(), f"the window session did not finish (exit {run.returncode}):\n{console[-4000:]}"
    return output, json.loads(session_file.read_text()), console


def test_no_python_error_in_any_step(window_session):
    output, session, console = window_session
    assert not session["errors"], session["errors"]
    problems = [line for line in console.splitlines() if CONSOLE_PROBLEMS.search(line)]
    assert not problems, "\n".join(problems) + f"\n(console: {output / 'console.txt'})"


def test_every_tab_was_drawn_and_screenshot(window_session):
    output, session, _ = window_session
    shot = {re.sub(r"^\d+_", "", Path(name).stem) for name in session["screenshots"]}
    assert set(TABS) <= shot, f"missing screenshots: {sorted(set(TABS) - shot)}"
    for name in session["screenshots"]:
        image = oiio.ImageBuf(str(output / name))
        smallest = (160, 120) if "render_window" in name else (640, 400)  # F12's window fits the image
        assert image.spec().width >= smallest[0] and image.spec().height >= smallest[1], name
        pixels = image.get_pixels(oiio.FLOAT)
        assert pixels[..., :3].std() > 0.02, f"{name} is a blank picture"


def test_f12_puts_the_image_in_the_render_result(window_session):
    output, session, _ = window_session
    assert session["render_finished"] and session["render_result"], session
    assert session["windows"] >= 2, "F12 opens the render window"
    stats = session["last_render_stats"]
    assert stats["passes"] == 4 and not stats.get("error") and not stats["cancelled"], stats
    image = oiio.ImageBuf(str(output / session["render_result_file"]))
    assert (image.spec().width, image.spec().height) == (160, 120)
    rgb = image.get_pixels(oiio.FLOAT)[..., :3]
    assert np.isfinite(rgb).all() and (rgb.sum(axis=-1) > 0).mean() > 0.5, "the Render Result holds the image"


def _viewport_pixels(output, session, name):
    """The 3D viewport's pixels in a screenshot (Blender's area y runs up from the bottom)."""
    (path,) = [n for n in session["screenshots"] if re.sub(r"^\d+_", "", Path(n).stem) == name]
    x, y, width, height = session["viewport"]["rendered"]["area"]
    top = session["viewport"]["rendered"]["window_height"] - (y + height)
    pixels = oiio.ImageBuf(str(output / path)).get_pixels(oiio.FLOAT)[..., :3]
    return pixels[top + 40:top + height - 10, x + 60:x + width - 60]  # inside the header and toolbars


def test_the_rendered_viewport_shows_the_engine_image_refines_and_restarts(window_session):
    output, session, _ = window_session
    states = session["viewport"]
    for label in ("rendered", "rendered_later", "moved", "beta"):
        assert states[label]["sessions"] == 1 and states[label]["workers"] == 1, (label, states[label])
        assert not states[label]["errors"], states[label]["errors"]
    solid = _viewport_pixels(output, session, "viewport_solid")
    rendered = _viewport_pixels(output, session, "viewport_rendered")
    later = _viewport_pixels(output, session, "viewport_rendered_later")
    assert np.abs(rendered - solid).mean() > 0.01, "Rendered shading shows another image than Solid"
    assert states["rendered_later"]["passes"][0] > states["rendered"]["passes"][0], "passes go on"
    assert np.abs(later - rendered).mean() > 1e-4, "the image refines as passes arrive"
    assert states["moved"]["restarts"][0] > states["rendered_later"]["restarts"][0], "moving an object restarts"
    assert states["beta"]["restarts"][0] > states["moved"]["restarts"][0], "changing beta restarts"
    assert np.abs(_viewport_pixels(output, session, "viewport_moved") - later).mean() > 1e-3


def test_leaving_rendered_mode_stops_the_worker(window_session):
    _, session, _ = window_session
    assert session["viewport"]["left"]["sessions"] == 0 and session["viewport"]["left"]["workers"] == 0
