"""If this fails, the add-on cannot be enabled, disabled and enabled again in one Blender
session (leaked classes, properties or panel registrations), or its settings API changed."""
import bpy

import adaptive_ppm_addon
from conftest import ENGINE_ID, engine_registered

SETTINGS_DEFAULTS = {
    "beta": 0.7, "alpha_mode": 'ADAPTIVE', "alpha": 2.0 / 3.0, "alpha_min": 0.05, "alpha_max": 0.95,
    "photons_per_pass": 100000, "passes": 64, "time_limit": 0.0, "initial_radius_mode": 'AUTO',
    "max_bounces": 12, "kernel": 'EPANECHNIKOV', "gradient_scale": 'PAPER', "seed": 0, "threads": 0,
    "refresh_interval": 0.0,
}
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
    settings = empty_file.adaptive_ppm
    for name, default in SETTINGS_DEFAULTS.items():
        value = getattr(settings, name)
        assert (abs(value - default) < 1e-6) if isinstance(default, float) else value == default, name
    layer = empty_file.view_layers[0].adaptive_ppm
    assert not any((layer.use_pass_alpha, layer.use_pass_radius, layer.use_pass_gradient, layer.use_pass_photon_count))
    beta = settings.bl_rna.properties["beta"].description
    assert "smoother" in beta and "standard" in beta
