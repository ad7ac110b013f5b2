"""If this fails, a panel of the engine is empty or broken in some state (a draw() that raises,
beta missing from Sampling, a light setting the exporter reads that no panel lets the user
edit), or the Light tab shows Blender's panels beside ours. Drawn in bpy 5.0 in-process and
in bpy 4.2; the real window test (tests/window) draws them on screen."""
import json
import subprocess

import bpy
import pytest

from adaptive_ppm_addon.engine import ENGINE_ID
from conftest import ROOT
from panel_drawing import check_panels, draw
from test_minimum_blender import MINIMUM_PYTHON, _environment as minimum_environment


def _problems(outcome):
    return {check: problem for check, problem in outcome.items() if problem}


def test_every_panel_draws_in_every_state(empty_file):
    outcome = check_panels()
    assert len(outcome) >= 20, f"too few checks ran: {sorted(outcome)}"
    assert not _problems(outcome)


@pytest.mark.skipif(not MINIMUM_PYTHON.exists(), reason=f"no bpy 4.2 Python at {MINIMUM_PYTHON}")
def test_every_panel_draws_in_every_state_in_blender_4_2(tmp_path):
    run = subprocess.run([str(MINIMUM_PYTHON), str(ROOT / "tests" / "blender" / "panel_drawing.py"), str(ROOT)],
                         cwd=tmp_path, env=minimum_environment(), capture_output=True, text=True, timeout=300)
    lines = [line for line in run.stdout.splitlines() if line.startswith("PANEL-CHECKS ")]
    assert run.returncode == 0 and lines, run.stdout + run.stderr
    outcome = json.loads(lines[-1][len("PANEL-CHECKS "):])
    assert len(outcome) >= 20 and not _problems(outcome)


def _shown_light_panels(light):
    """Labels of the top-level Properties panels Blender would show in the Light tab for this engine."""
    labels = []
    for panel in bpy.types.Panel.__subclasses__():
        if (getattr(panel, "bl_space_type", "") != 'PROPERTIES' or getattr(panel, "bl_context", "") != "data"
                or getattr(panel, "bl_parent_id", "") or ENGINE_ID not in getattr(panel, "COMPAT_ENGINES", ())):
            continue
        with bpy.context.temp_override(light=light):
            try:
                shown = panel.poll(bpy.context)
            except AttributeError:
                # A panel of another data tab asks for its own member (context.camera, .mesh, ...),
                # which the Properties editor defines only in that tab: not shown here.
                shown = False
            if shown:
                labels.append(panel.bl_label)
    return labels


@pytest.mark.parametrize("kind", ['POINT', 'SPOT', 'AREA', 'SUN'])
def test_the_light_tab_has_one_light_panel(empty_file, kind):
    empty_file.render.engine = ENGINE_ID
    light = bpy.data.lights.new("one panel", kind)
    labels = _shown_light_panels(light)
    assert labels.count("Light") == 1, labels
    assert not {"Area Shape", "Spot Shape", "Beam Shape"} & set(labels), labels


def test_spot_cone_is_editable(empty_file):
    empty_file.render.engine = ENGINE_ID
    light = bpy.data.lights.new("spot", 'SPOT')
    from adaptive_ppm_addon import ui
    polled, layout = draw(ui.DATA_PT_adaptive_ppm_spot, light=light)
    assert polled and {"spot_size", "spot_blend"} <= set(layout.shown(light))
    polled, _ = draw(ui.DATA_PT_adaptive_ppm_spot, light=bpy.data.lights.new("point", 'POINT'))
    assert not polled, "the cone panel is for spot lights only"


def test_the_settings_say_what_they_do_in_words():
    # Issue 22's words: "Alpha: Adaptive / Fixed" read as transparency, Beta's tooltip was a formula.
    from adaptive_ppm_addon.properties import AdaptivePPMSceneSettings
    properties = AdaptivePPMSceneSettings.bl_rna.properties
    assert properties["alpha_mode"].name == "Radius Reduction"
    beta = properties["beta"].description
    assert "smoother flat regions" in beta and "0: standard progressive photon mapping" in beta
    assert not any(sign in beta for sign in ("1/(", "e^", "="))
