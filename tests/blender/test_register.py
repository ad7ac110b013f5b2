"""If this fails, the add-on cannot be enabled, disabled and enabled again in one Blender
session (leaked classes, properties or panel registrations), or its settings API changed."""
import bpy
import pytest

import adaptive_ppm_addon
from conftest import ENGINE_ID, engine_registered

# Settings the engine has too must default to the engine's own defaults; the rest are the add-on's.
SHARED_WITH_ENGINE = ("beta", "alpha_mode", "alpha", "alpha_min", "alpha_max", "photons_per_pass", "max_bounces",
                      "kernel", "gradient_scale", "gradient_sigmas", "direct_light", "seed", "threads",
                      "initial_radius_pixels")
ADDON_DEFAULTS = {"passes": 64, "time_limit": 0.0, "initial_radius_mode": 'AUTO', "refresh_interval": 0.0,
                  "viewport_passes": 1024, "viewport_photons_per_pass": 20000}
BUILTIN_PANELS = ("RENDER_PT_format", "RENDER_PT_output", "RENDER_PT_frame_range", "RENDER_PT_color_management",
                  "DATA_PT_lens", "DATA_PT_camera_dof", "DATA_PT_context_light", "WORLD_PT_context_world",
                  "EEVEE_WORLD_PT_surface", "EEVEE_MATERIAL_PT_context_material", "EEVEE_MATERIAL_PT_surface")


def _state():
    return {
        "engine": engine_registered(),
        "scene settings": hasattr(bpy.types.Scene, "adaptive_ppm"),
        "view layer settings": hasattr(bpy.types.ViewLayer, "adaptive_ppm"),
        "panels": [name for name in BUILTIN_PANELS if ENGINE_ID in getattr(bpy.types, name).COMPAT_ENGINES],
        "own panels": hasattr(bpy.types, "RENDER_PT_adaptive_ppm_sampling"),
    }


def test_register_and_unregister_twice(empty_file):
    registered = {"engine": True, "scene settings": True, "view layer settings": True,
                  "panels": list(BUILTIN_PANELS), "own panels": True}
    unregistered = {"engine": False, "scene settings": False, "view layer settings": False,
                    "panels": [], "own panels": False}
    assert _state() == registered
    try:
        for _ in range(2):
            adaptive_ppm_addon.unregister()
            assert _state() == unregistered
            adaptive_ppm_addon.register()
            assert _state() == registered
    finally:
        if not engine_registered():
            adaptive_ppm_addon.register()
    empty_file.render.engine = ENGINE_ID  # raises TypeError if Blender does not know the engine
    assert empty_file.render.engine == ENGINE_ID


def test_settings_api_and_defaults(empty_file):
    import adaptive_ppm_native
    engine_defaults = adaptive_ppm_native.Settings()
    settings = empty_file.adaptive_ppm
    expected = dict(ADDON_DEFAULTS, **{name: getattr(engine_defaults, name) for name in SHARED_WITH_ENGINE})
    assert expected["gradient_scale"] == "RELATIVE", "the default beta must mean the same in any unit"
    for name, default in expected.items():
        value = getattr(settings, name)
        assert value == (pytest.approx(default, rel=1e-6) if isinstance(default, float) else default), name
    layer = empty_file.view_layers[0].adaptive_ppm
    assert not any((layer.use_pass_alpha, layer.use_pass_radius, layer.use_pass_gradient, layer.use_pass_photon_count))
    beta = settings.bl_rna.properties["beta"].description
    assert "smoother" in beta and "standard" in beta
