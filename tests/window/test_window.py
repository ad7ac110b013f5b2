"""If this fails, a user who opens Blender (Debian's 3.4, a real window under Xvfb with
software OpenGL), enables the add-on from the checkout and picks Adaptive PPM meets a
broken panel (a Python traceback in the console, a property a panel cannot find) in one of
the Properties tabs the engine touches, F12 does not put the image in the Render Result, or
the Rendered viewport does not show, refine and restart the engine's image and stop its
worker when the user leaves it. The screenshots of every step are kept in the test's tmp folder."""
import json
import os
import re
import shutil
import signal
import subprocess
import time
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
TABS = ("render", "render_fixed_alpha", "render_denoise", "output", "view_layer", "world", "world_environment",
        "light_point", "light_spot",
        "camera", "material", "object", "world_none", "material_none", "render_no_camera", "render_window",
        "viewport_solid", "viewport_rendered", "viewport_done", "viewport_final_setting", "viewport_moved",
        "viewport_moved_back", "viewport_beta", "world_sky", "viewport_sky", "viewport_left", "render_2s", "render_8s")


# Waits in units measured on this machine (a fixed number of seconds fails a slower machine).
# The window's start-up (process start to the first timer call, the window drawn, under Xvfb)
# measured 2.4 to 3 bare `blender -b` starts on 2 cores (1.9 s against 0.8 s idle; 3.4 s against
# 1.1-1.4 s with a benchmark running): 30 bare starts leave it a factor 10 for a loaded machine.
STARTUP_BARE_STARTS = 30
# The longest waiting step (a viewport restart and its 3 passes at the region's size, the 5-pass
# F12 render at 160x120) measured 0.5 to 0.8 start-ups (step_seconds in session.json): 20 leave a
# factor 25.
STEP_WAIT_STARTUPS = 20


def _bare_start_seconds():
    """Seconds a background Blender takes to start and quit on this machine now."""
    start = time.monotonic()
    subprocess.run([BLENDER, "--factory-startup", "-b", "--python-expr", "pass"], capture_output=True, check=True)
    return time.monotonic() - start


def _read_progress(path):
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):  # not written yet, or being written
        return None


@pytest.fixture(scope="module")
def window_session(tmp_path_factory):
    output = tmp_path_factory.mktemp("window")
    startup_limit = STARTUP_BARE_STARTS * _bare_start_seconds()
    console_file = output / "console.txt"
    with open(console_file, "w") as console_out:
        process = subprocess.Popen(
            [XVFB_RUN, "-a", "-s", "-screen 0 1280x800x24", BLENDER, "--factory-startup",
             "--python", str(SESSION), "--", str(ROOT), str(output), str(STEP_WAIT_STARTUPS)],
            stdout=console_out, stderr=subprocess.STDOUT, start_new_session=True)
        # A watchdog for a step that never returns (the session limits the waits it knows of):
        # the start-up gets startup_limit, each step its wait plus one start-up for its own work.
        step, deadline, seen = "the start-up", time.monotonic() + startup_limit, None
        while process.poll() is None:
            progress = _read_progress(output / "progress.json")
            if progress is not None and progress != seen:
                seen, step = progress, progress["step"]
                deadline = time.monotonic() + (STEP_WAIT_STARTUPS + 1) * progress["startup_seconds"]
            if time.monotonic() > deadline:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()
                limit = f"{startup_limit:.0f} s" if seen is None else \
                    f"{STEP_WAIT_STARTUPS + 1} x the start-up of {seen['startup_seconds']:.1f} s"
                pytest.fail(f"the window session hung in {step} (more than {limit}):\n"
                            f"{console_file.read_text()[-4000:]}")
            time.sleep(0.2)
    console = console_file.read_text()
    session_file = output / "session.json"
    assert session_file.exists(), f"the window session did not finish (exit {process.returncode}):\n{console[-4000:]}"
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
        smallest = (160, 120) if re.search(r"render_(window|\d+s)", name) else (640, 400)  # F12's window fits the image
        assert image.spec().width >= smallest[0] and image.spec().height >= smallest[1], name
        pixels = image.get_pixels(oiio.FLOAT)
        assert pixels[..., :3].std() > 0.02, f"{name} is a blank picture"


def test_f12_puts_the_image_in_the_render_result(window_session):
    output, session, _ = window_session
    assert session["render_finished"] and session["render_result"], session
    assert session["windows"] >= 2, "F12 opens the render window"
    stats = session["last_render_stats"]
    # The final-render settings the viewport step changed (and the viewport ignored) reach F12: Noise
    # Threshold 0.1 stops it by itself, before its 400 passes, and the status line says the estimate.
    assert stats["stop_reason"] == "noise_threshold" and 2 <= stats["passes"] < 400, stats
    assert not stats.get("error") and not stats["cancelled"], stats
    assert re.search(r"Error (0\.0\d*|0\.1) / 0\.1 ", stats["progress_line"]), stats["progress_line"]
    image = oiio.ImageBuf(str(output / session["render_result_file"]))
    assert (image.spec().width, image.spec().height) == (160, 120)
    rgb = image.get_pixels(oiio.FLOAT)[..., :3]
    assert np.isfinite(rgb).all() and (rgb.sum(axis=-1) > 0).mean() > 0.5, "the Render Result holds the image"
    # The world is the Environment Texture of the step before (its sky above, its dark ground below, a sun):
    # read as it is, not averaged, so no warning names the world (the default cube's Principled BSDF and the
    # spot are exact too: the render has no warning at all).
    assert session["export_warnings"] == [], session["export_warnings"]


def test_f12_with_denoise_in_a_blender_without_openimagedenoise_says_so(window_session):
    # Debian's 3.4 links no OpenImageDenoise: the render keeps its image and says why it is not
    # denoised (the bpy tests denoise with the OIDN of bpy 5.0).
    _, session, console = window_session
    stats = session["last_render_stats"]
    assert stats["denoised"] is False and "does not provide" in stats["denoise_message"], stats
    assert stats["denoise_guides_traced"] is True  # the guides were made; only the filter is missing


def _viewport_pixels(output, session, name):
    """The 3D viewport's pixels in a screenshot (Blender's area y runs up from the bottom)."""
    (path,) = [n for n in session["screenshots"] if re.sub(r"^\d+_", "", Path(n).stem) == name]
    x, y, width, height = session["viewport"]["rendered"]["area"]
    top = session["viewport"]["rendered"]["window_height"] - (y + height)
    pixels = oiio.ImageBuf(str(output / path)).get_pixels(oiio.FLOAT)[..., :3]
    return pixels[top + 40:top + height - 10, x + 60:x + width - 60]  # inside the header and toolbars


def test_f12_writes_blenders_data_passes_under_the_names_of_blender_3(window_session):
    # Issue 22: Depth, Mist, Position, Normal, the indices, Emission and Environment, as 3.4's compositor
    # and its Render Layers node name them (5.0 spells four out), and Cryptomatte's object layer.
    _, session, _ = window_session
    stats = session["last_render_stats"]
    assert stats["blender_passes"] == ("Depth, Mist, Position, Normal, IndexOB, IndexMA, Emit, Env, "
                                       "CryptoObject00, CryptoObject01, CryptoObject02"), stats


def test_the_rendered_viewport_shows_the_engine_image_and_stops_after_viewport_passes(window_session):
    output, session, _ = window_session
    states = session["viewport"]
    for label in ("rendered", "done", "final_setting", "moved", "moved_back", "beta"):
        assert states[label]["sessions"] == 1, (label, states[label])
        assert not states[label]["errors"], states[label]["errors"]
    solid = _viewport_pixels(output, session, "viewport_solid")
    rendered = _viewport_pixels(output, session, "viewport_rendered")
    assert np.abs(rendered - solid).mean() > 0.01, "Rendered shading shows another image than Solid"
    for label in ("done", "moved", "moved_back", "beta"):  # recorded once the worker stopped by itself
        assert states[label]["passes"] == [3] and states[label]["workers"] == 0, (label, states[label])


def test_an_edit_that_changes_the_image_changes_it_and_one_that_does_not_does_not(window_session):
    # Each image is the viewport's 3-pass image, drawn after its worker stopped: with the seed
    # fixed, the same scene and view draw the same pixels, so any difference is the edit's.
    output, session, _ = window_session
    states = session["viewport"]
    pixels = {label: _viewport_pixels(output, session, f"viewport_{label}")
              for label in ("done", "final_setting", "moved", "moved_back", "beta")}

    def restarts(label):
        return states[label]["restarts"][0]
    assert restarts("final_setting") == restarts("done"), "a final-render setting restarted the viewport"
    assert np.array_equal(pixels["final_setting"], pixels["done"]), "a final-render setting changed the image"
    assert restarts("moved") > restarts("done") and not np.array_equal(pixels["moved"], pixels["done"]), \
        "moving the cube does not reach the image"
    assert restarts("moved_back") > restarts("moved")
    assert np.array_equal(pixels["moved_back"], pixels["done"]), \
        "the cube moved back to where it was: the image is not the one it had there"
    assert restarts("beta") > restarts("moved_back") and not np.array_equal(pixels["beta"], pixels["moved_back"]), \
        "changing beta does not reach the image"


def test_a_sky_world_is_baked_and_shown_in_the_rendered_viewport(window_session):
    # Issue 21: a Sky Texture world, which the engine has 3.4's own Cycles bake in a separate Blender started
    # from the window, restarts the viewport, which stops after its passes with another image (the sky's light
    # and background, not the Environment Texture's) and no error; going back to the first world restarts it.
    output, session, _ = window_session
    states = session["viewport"]
    for label in ("sky", "first_world"):
        assert states[label]["sessions"] == 1 and not states[label]["errors"], (label, states[label])
        assert states[label]["passes"] == [3] and states[label]["workers"] == 0, (label, states[label])
    assert states["sky"]["restarts"][0] > states["beta"]["restarts"][0]
    assert states["first_world"]["restarts"][0] > states["sky"]["restarts"][0]
    sky, before = (_viewport_pixels(output, session, f"viewport_{label}") for label in ("sky", "beta"))
    assert np.abs(sky - before).mean() > 0.01, "the sky world does not reach the viewport's image"
    assert session["baked_worlds_after_sky"] >= 1, "the sky was not baked (its fallback drew instead)"


def test_f12_bakes_a_sky_world_from_its_render_thread(window_session):
    # The timed F12 render has the sky world: the bake runs from the render job's thread (the library file
    # written there), names the world as evaluated by Cycles, and nothing says it could not be baked.
    _, session, console = window_session
    warnings = session["timed_export_warnings"]
    assert any("'window sky texture' (evaluated by Cycles" in w for w in warnings), warnings
    assert not any("could not be baked" in w for w in warnings), warnings


def test_leaving_rendered_mode_stops_the_worker(window_session):
    _, session, _ = window_session
    assert session["viewport"]["left"]["sessions"] == 0 and session["viewport"]["left"]["workers"] == 0


def test_the_f12_image_updates_during_a_10_s_render(window_session):
    # Issue 22: Blender 3.4's render window showed the first pass and the last only (a refresh cost
    # 1.4 s there). A 10 s F12 render, screenshot at 2 s and 8 s: the image on screen must differ.
    output, session, _ = window_session
    stats = session["timed_render_stats"]
    assert stats["stop_reason"] == "time_limit" and not stats.get("error"), stats
    # Refreshed between the first image and the final one (the screenshots alone could differ by the first
    # pass coming late, after a black start).
    refreshes = stats["refresh_passes"]
    assert len(refreshes) >= 3 and refreshes[1] < stats["passes"], refreshes
    shots = {}
    for name in session["screenshots"]:
        stem = re.sub(r"^\d+_", "", Path(name).stem)
        if stem in ("render_2s", "render_8s"):
            pixels = oiio.ImageBuf(str(output / name)).get_pixels(oiio.FLOAT)[..., :3]
            height, width = pixels.shape[:2]
            shots[stem] = pixels[height // 4:3 * height // 4, width // 4:3 * width // 4]  # the image, not the header
    assert set(shots) == {"render_2s", "render_8s"}, session["screenshots"]
    changed = np.abs(shots["render_2s"] - shots["render_8s"]).max(axis=-1) > 1.5 / 255
    assert changed.mean() > 0.01, (f"the render window's image did not change between 2 s and 8 s "
                                   f"(refreshes after passes {stats.get('refresh_passes')})")
