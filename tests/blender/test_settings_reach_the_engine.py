"""If this fails, a user setting does not reach the engine: a property of scene.adaptive_ppm or
view_layer.adaptive_ppm (or an option of the `render` command) set to a non-default value leaves
the native Settings, the render's stats or its passes as they were, in the final render, the
Rendered viewport or the headless command; or a property (or option) was added without a row here.

Each row sets one setting on a small render (8x8, 3 passes of 500 photons) and says which fields
of the native Settings the engine was built with change, and to what; every other field must stay
as in the render with no row applied. The final render runs the real render loop
(engine.RenderLoop) under bpy.ops.render.render with a scripted clock of 0.25 s per pass, so
that the time limit and the refresh interval act in passes, not in the machine's seconds."""
import time
from dataclasses import dataclass, field

import bpy
import numpy as np
import pytest

from adaptive_ppm_addon import engine
from adaptive_ppm_addon.cli import commands, headless
from conftest import build, read_exr, render_exr, scenes
from scripted_engine import scripted_engine  # noqa: F401 (fixture)
from test_stop_conditions import QuarterSecondPasses
from test_viewport_session import WAIT_SECONDS, Viewport

BASE = dict(passes=3, photons_per_pass=500, viewport_passes=2, viewport_photons_per_pass=400)
SIZE = 8
# Fields of native.Settings that no setting of the add-on drives: the engine's own default.
# (tile_stop_threshold, Noise Threshold per tile, was measured not to pay: docs/error-estimate.md.)
ENGINE_ONLY_FIELDS = {"glossy_gather_roughness", "tile_stop_threshold"}
# Fields that the final render and the viewport each set to a value of their own, whatever the settings:
# the viewport's passes stop at once when the view changes (prompt_cancel), the final render's keep 64
# bytes a pixel.
FIXED_FIELDS = {"prompt_cancel": {"final": False, "viewport": True}}
LAYER_PASSES = {"use_pass_alpha": "Adaptive Alpha", "use_pass_radius": "Radius",
                "use_pass_gradient": "Relative Gradient", "use_pass_photon_count": "Photon Count",
                "use_pass_error": "Error"}
# View layer settings that add passes of the denoiser's guides (Cycles' names).
LAYER_DATA_PASSES = {"use_pass_denoising_data": ("Denoising Normal", "Denoising Albedo")}


@dataclass
class Row:
    value: object                                  # the non-default value set (not BASE's either)
    final: dict = field(default_factory=dict)      # native Settings fields of the final render it changes
    stats: dict = field(default_factory=dict)      # last_render_stats entries of the final render
    viewport: dict = field(default_factory=dict)   # native Settings fields of the viewport it changes
    viewport_passes: int = BASE["viewport_passes"]  # the viewport's pass limit
    also: dict = field(default_factory=dict)       # settings it needs to act (set in the base render too)


SCENE_ROWS = {
    "beta": Row(1.25, final={"beta": 1.25}, viewport={"beta": 1.25}),
    "alpha_mode": Row('FIXED', final={"alpha_mode": 'FIXED'}, viewport={"alpha_mode": 'FIXED'}),
    "alpha": Row(0.4, final={"alpha": 0.4}, viewport={"alpha": 0.4}),
    "alpha_min": Row(0.3, final={"alpha_min": 0.3}, viewport={"alpha_min": 0.3}),
    "alpha_max": Row(0.8, final={"alpha_max": 0.8}, viewport={"alpha_max": 0.8}),
    "photons_per_pass": Row(700, final={"photons_per_pass": 700}, stats={"photons_emitted": 3 * 700}),
    "passes": Row(2, stats={"passes": 2, "stop_reason": "passes"}),
    # 0.25 s per pass on the scripted clock: the limit of 0.5 s is reached as pass 2 ends.
    "time_limit": Row(0.5, stats={"passes": 2, "stop_reason": "time_limit"}),
    # The estimate exists from pass 2 (two single passes); on this 8x8 box it is below 0.9 there, so
    # the render stops at pass 2, where the base render goes on to its 40 passes. Only a render that
    # stops by it (or writes the Error pass) keeps the error estimate's sums.
    "noise_threshold": Row(0.9, final={"error_estimate": True}, stats={"passes": 2, "stop_reason": "noise_threshold"},
                           also={"passes": 40}),
    "viewport_passes": Row(3, viewport_passes=3),
    "viewport_photons_per_pass": Row(300, viewport={"photons_per_pass": 300}),
    # WORLD gives the engine the world radius (default 0.05); AUTO gives it 0 (from the footprint).
    "initial_radius_mode": Row('WORLD', final={"initial_radius": 0.05}, viewport={"initial_radius": 0.05}),
    "initial_radius": Row(0.2, final={"initial_radius": 0.2}, viewport={"initial_radius": 0.2},
                          also={"initial_radius_mode": 'WORLD'}),
    "initial_radius_pixels": Row(3.5, final={"initial_radius_pixels": 3.5}, viewport={"initial_radius_pixels": 3.5}),
    "max_bounces": Row(3, final={"max_bounces": 3}, viewport={"max_bounces": 3}),
    "kernel": Row('BIWEIGHT', final={"kernel": 'BIWEIGHT'}, viewport={"kernel": 'BIWEIGHT'}),
    "direct_light": Row('PHOTONS', final={"direct_light": 'PHOTONS'}, viewport={"direct_light": 'PHOTONS'}),
    "indirect_light": Row('FINAL_GATHER', final={"indirect_light": 'FINAL_GATHER'},
                          viewport={"indirect_light": 'FINAL_GATHER'}),
    "gradient_scale": Row('PAPER', final={"gradient_scale": 'PAPER'}, viewport={"gradient_scale": 'PAPER'}),
    "gradient_sigmas": Row(0.5, final={"gradient_sigmas": 0.5}, viewport={"gradient_sigmas": 0.5}),
    "seed": Row(7, final={"seed": 7}, viewport={"seed": 7}),
    "threads": Row(1, final={"threads": 1}, viewport={"threads": 1}),
    # The scripted clock makes refreshes free: with interval 0 every pass streams ([1, 2, 3]);
    # 1000 s leaves the first image after pass 1 and the final one.
    "refresh_interval": Row(1000.0, stats={"refresh_passes": [1, 3]}),
    "use_denoising": Row(True, stats={"denoised": True}),
    "denoising_prefilter": Row('NONE', stats={"denoised": True, "denoise_prefilter": 'NONE'},
                               also={"use_denoising": True}),
}
# Other settings the engine reads: (data path under the scene, value) -> Row.
RENDER_ROWS = {
    ("render", "film_transparent"): Row(True, final={"transparent_background": True},
                                        viewport={"transparent_background": True}),
}


def _property_names(group):
    return {prop.identifier for prop in group.bl_rna.properties if prop.identifier not in ("rna_type", "name")}


def _fields(settings):
    return {name: getattr(settings, name) for name in dir(settings) if not name.startswith("_") and name != "validate"}


def _assert_fields(actual, expected, what):
    assert actual.keys() == expected.keys(), what
    wrong = {name: (actual[name], expected[name]) for name in expected
             if (np.float32(actual[name]) != np.float32(expected[name]) if isinstance(expected[name], float)
                 else actual[name] != expected[name])}
    assert not wrong, f"{what}: (engine, expected) {wrong}"


def _scene(settings):
    return build(scenes.cornell_box(glass_sphere=False), SIZE, SIZE, **{**BASE, **settings})


def _final_render(scene, tmp_path, set_script, multilayer=False):
    """(native Settings fields, stats, EXR parts) of a final render of the scene."""
    set_script(scene, QuarterSecondPasses())
    engine.keep_last_export = True
    try:
        parts = render_exr(scene, tmp_path / "settings.exr", multilayer=multilayer)
        settings = engine.last_settings
    finally:
        engine.keep_last_export = False
        engine.last_export = engine.last_settings = None
    assert settings is not None, engine.last_render_stats.get("error")
    return _fields(settings), dict(engine.last_render_stats), parts


def _viewport(scene):
    """(native Settings fields, pass limit, passes in its last image) of a viewport session
    once its worker has stopped by itself."""
    opened = Viewport(scene, width=SIZE, height=SIZE)
    try:
        opened.image(passes=1)
        session = opened.session
        deadline = time.monotonic() + WAIT_SECONDS
        while session.worker.running:
            assert session.worker.latest()[1] <= session.passes, "the viewport ran past its pass limit"
            assert time.monotonic() < deadline, "the viewport worker did not stop by itself"
            time.sleep(0.005)
        assert session.worker.error is None, session.worker.error
        return _fields(session.settings), session.passes, session.worker.latest()[1]
    finally:
        opened.close()


def _apply(scene, name, row):
    for setting, value in row.also.items():
        setattr(scene.adaptive_ppm, setting, value)
    if isinstance(name, tuple):
        setattr(getattr(scene, name[0]), name[1], row.value)
    else:
        setattr(scene.adaptive_ppm, name, row.value)


ALL_ROWS = {**SCENE_ROWS, **RENDER_ROWS}
ROW_IDS = [".".join(name) if isinstance(name, tuple) else name for name in ALL_ROWS]
_base = {}  # the renders with no row applied, made once


def _base_final(tmp_path, set_script):
    if "final" not in _base:
        _base["final"] = _final_render(_scene({}), tmp_path, set_script)[:2]
    return _base["final"]


def _base_viewport():
    if "viewport" not in _base:
        _base["viewport"] = _viewport(_scene({}))
    return _base["viewport"]


def test_every_setting_has_a_row():
    scene_properties = _property_names(bpy.types.Scene.bl_rna.properties["adaptive_ppm"].fixed_type)
    assert scene_properties == SCENE_ROWS.keys(), \
        f"no row: {sorted(scene_properties - SCENE_ROWS.keys())}; no property: {sorted(SCENE_ROWS.keys() - scene_properties)}"
    layer_properties = _property_names(bpy.types.ViewLayer.bl_rna.properties["adaptive_ppm"].fixed_type)
    assert layer_properties == LAYER_PASSES.keys() | LAYER_DATA_PASSES.keys()
    for row in SCENE_ROWS.values():
        assert not set(row.final) & ENGINE_ONLY_FIELDS and not set(row.viewport) & ENGINE_ONLY_FIELDS


def test_every_field_of_the_native_settings_is_driven_by_a_row_or_the_engines_own():
    import adaptive_ppm_native as native
    driven = set().union(*(row.final.keys() | row.viewport.keys() for row in ALL_ROWS.values()))
    driven |= {"photons_per_pass"}
    assert driven | ENGINE_ONLY_FIELDS | FIXED_FIELDS.keys() == _fields(native.Settings()).keys()


def test_the_final_render_and_the_viewport_set_their_own_fixed_fields(empty_file, tmp_path, scripted_engine):
    final, viewport = _base_final(tmp_path, scripted_engine)[0], _base_viewport()[0]
    for name, values in FIXED_FIELDS.items():
        assert (final[name], viewport[name]) == (values["final"], values["viewport"]), name


@pytest.mark.parametrize("name", ALL_ROWS, ids=ROW_IDS)
def test_a_setting_reaches_the_final_render(empty_file, tmp_path, scripted_engine, name):
    row = ALL_ROWS[name]
    base_fields, base_stats = _base_final(tmp_path, scripted_engine)
    if row.also:  # the setting it needs, alone, is the base of this row
        scene = _scene(row.also)
        base_fields = _final_render(scene, tmp_path, scripted_engine)[0]
    scene = _scene({})
    _apply(scene, name, row)
    fields, stats, _ = _final_render(scene, tmp_path, scripted_engine)
    _assert_fields(fields, {**base_fields, **row.final}, f"{name} = {row.value!r}")
    expected_stats = {**{key: base_stats[key] for key in row.stats}, **row.stats}
    assert {key: stats[key] for key in row.stats} == expected_stats
    if not row.stats:  # and a setting that is not about when to stop or stream leaves those as they were
        assert (stats["passes"], stats["refresh_passes"]) == (base_stats["passes"], base_stats["refresh_passes"])


def test_final_gather_with_photons_only_renders_photons_only(empty_file, tmp_path, scripted_engine):
    # Indirect Light Final Gather needs sampled direct light (the panel greys it out otherwise): with
    # Direct Light Photons the engine gets the paper's estimator, not a refusal or a crash.
    fields, stats, _ = _final_render(_scene({"direct_light": 'PHOTONS', "indirect_light": 'FINAL_GATHER'}),
                                     tmp_path, scripted_engine)
    assert (fields["direct_light"], fields["indirect_light"]) == ('PHOTONS', 'PHOTONS')
    assert stats["passes"] > 0


@pytest.mark.parametrize("name", ALL_ROWS, ids=ROW_IDS)
def test_a_setting_reaches_the_viewport(empty_file, name):
    row = ALL_ROWS[name]
    base_fields, base_limit, _ = _base_viewport()
    if row.also:
        base_fields = _viewport(_scene(row.also))[0]
    scene = _scene({})
    _apply(scene, name, row)
    fields, limit, passes = _viewport(scene)
    _assert_fields(fields, {**base_fields, **row.viewport}, f"{name} = {row.value!r} in the viewport")
    assert limit == row.viewport_passes and passes == row.viewport_passes, \
        "the viewport stops after Viewport Passes passes"


# Each view layer setting and the passes it adds: the maps (one channel) and the denoiser's guides (three).
LAYER_SETTING_PASSES = {**{prop: ((name, 1),) for prop, name in LAYER_PASSES.items()},
                        **{prop: tuple((name, 3) for name in names) for prop, names in LAYER_DATA_PASSES.items()}}


@pytest.mark.parametrize("prop, passes", LAYER_SETTING_PASSES.items())
def test_a_view_layer_pass_setting_adds_its_passes(empty_file, tmp_path, scripted_engine, prop, passes):
    scene = _scene({})
    layer = bpy.context.view_layer
    setattr(layer.adaptive_ppm, prop, True)
    _, _, parts = _final_render(scene, tmp_path, scripted_engine, multilayer=True)
    added = {name for name in parts if not name.endswith(".Combined")}
    assert added == {f"{layer.name}.{name}" for name, _ in passes}, sorted(parts)
    for name, channels in passes:
        values = np.stack(list(parts[f"{layer.name}.{name}"].values()), axis=-1)
        assert values.shape == (SIZE, SIZE, channels) and np.isfinite(values).all()
        assert (values != 0).any(), f"the {name} pass holds the engine's values, not zeros"
        if channels == 1:
            assert (values >= 0).all()


# -- the `render` command (headless.py), in this process ------------------------------------------

@dataclass
class OptionRow:
    arguments: list                                # the option's value(s)
    final: dict = field(default_factory=dict)      # native Settings fields it changes
    stats: dict = field(default_factory=dict)      # last_render_stats entries
    drop: tuple = ()                               # options of HEADLESS_BASE left out for it
    image: tuple = (SIZE, SIZE)                    # (height, width) of the image written
    maps: bool = False                             # the per-pixel passes are written


HEADLESS_BASE = {"--resolution": [f"{SIZE}x{SIZE}"], "--passes": ["3"], "--photons": ["500"], "--no-png": []}
OPTION_ROWS = {
    "--beta": OptionRow(["1.25"], final={"beta": 1.25}),
    "--alpha": OptionRow(["0.4"], final={"alpha": 0.4, "alpha_mode": 'FIXED'}),
    "--passes": OptionRow(["2"], stats={"passes": 2, "stop_reason": "passes"}),
    "--photons": OptionRow(["700"], final={"photons_per_pass": 700}, stats={"photons_emitted": 3 * 700}),
    # Alone, a time limit renders for that long (the scene's pass count is set to 0).
    "--time-limit": OptionRow(["0.2"], stats={"stop_reason": "time_limit"}, drop=("--passes",)),
    # Alone, a noise threshold renders until the estimate is below it (the scene's pass count is set to 0).
    "--noise-threshold": OptionRow(["0.9"], final={"error_estimate": True},
                                   stats={"passes": 2, "stop_reason": "noise_threshold"}, drop=("--passes",)),
    "--seed": OptionRow(["7"], final={"seed": 7}),
    "--direct-light": OptionRow(["photons"], final={"direct_light": 'PHOTONS'}),
    "--indirect-light": OptionRow(["final_gather"], final={"indirect_light": 'FINAL_GATHER'}),
    "--threads": OptionRow(["1"], final={"threads": 1}),
    "--resolution": OptionRow(["6x4"], image=(4, 6)),
    "--maps": OptionRow([], final={"error_estimate": True}, maps=True),  # the Error map among them
    "--denoise": OptionRow([], stats={"denoised": True}),
    "--denoise-prefilter": OptionRow(["none"], stats={"denoised": True, "denoise_prefilter": 'NONE'}),
}
# Options that are not settings of the render: where it goes and which frames (test_headless.py).
NOT_SETTING_OPTIONS = {"--help", "--output", "--frame", "--frames", "--no-png"}


def _headless_render(tmp_path, options):
    """(native Settings fields, stats, EXR parts) of `python -m adaptive_ppm_addon render` run in
    this process on the built-in Cornell box."""
    output = tmp_path / "headless.exr"
    arguments = [text for option, values in options.items() for text in (option, *values)]
    engine.keep_last_export = True
    try:
        status = commands.run_module(["render", "-o", str(output), *arguments])
        settings = engine.last_settings
    finally:
        engine.keep_last_export = False
        engine.last_export = engine.last_settings = None
    assert status == 0 and settings is not None, engine.last_render_stats.get("error")
    return _fields(settings), dict(engine.last_render_stats), read_exr(output)


def test_every_option_of_the_render_command_has_a_row():
    import argparse
    parser = headless.add_render_options(argparse.ArgumentParser())
    options = {action.option_strings[-1] for action in parser._actions}
    assert options == OPTION_ROWS.keys() | NOT_SETTING_OPTIONS, \
        f"no row: {sorted(options - OPTION_ROWS.keys() - NOT_SETTING_OPTIONS)}"


@pytest.mark.parametrize("option", OPTION_ROWS)
def test_an_option_of_the_render_command_reaches_the_engine(empty_file, tmp_path, option):
    row = OPTION_ROWS[option]
    if "headless" not in _base:
        _base["headless"] = _headless_render(tmp_path, HEADLESS_BASE)[:2]
    base_fields, base_stats = _base["headless"]
    options = {name: values for name, values in HEADLESS_BASE.items() if name not in row.drop}
    fields, stats, parts = _headless_render(tmp_path, {**options, option: row.arguments})
    _assert_fields(fields, {**base_fields, **row.final}, f"{option} {' '.join(row.arguments)}")
    assert {key: stats[key] for key in row.stats} == row.stats
    if not row.stats:
        assert stats["passes"] == base_stats["passes"]
    combined = next(channels for name, channels in parts.items() if name.endswith("Combined") or len(parts) == 1)
    assert next(iter(combined.values())).shape == row.image
    maps = {name.split(".", 1)[1] for name in parts if "." in name and not name.endswith(".Combined")}
    assert maps == (set(LAYER_PASSES.values()) if row.maps else set()), sorted(parts)
