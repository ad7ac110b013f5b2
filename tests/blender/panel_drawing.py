"""Drawing the engine's panels in a Blender without a window: each registered panel's
draw() runs against a real scene, light and view layer, into a recording stand-in for
UILayout (background mode has none). The stand-in only records what a panel lays out;
it refuses any property its data does not have, as Blender's layout would print.

Imported by the panel tests in the bpy 5.0 process and run as a script by the bpy 4.2
test (`python panel_drawing.py` prints the checks' outcome as JSON).
"""
import inspect
import json
import sys
from types import MethodType, SimpleNamespace

import bpy


class RecordingLayout:
    """What a panel put in its layout: `props` lists (data, property name) in order, shared
    by every sub-layout; layout attributes (use_property_split, active, ...) are plain fields."""

    def __init__(self, props=None):
        self.props = [] if props is None else props
        self.labels = []
        self.use_property_split = False
        self.use_property_decorate = True
        self.active = True
        self.enabled = True
        self.scale_x = self.scale_y = 1.0
        self.alignment = 'EXPAND'

    def _child(self, *args, **kwargs):
        child = RecordingLayout(self.props)
        child.labels = self.labels
        return child

    row = column = split = box = column_flow = grid_flow = _child

    def prop(self, data, property, **kwargs):
        if property not in data.bl_rna.properties:
            raise AttributeError(f"{type(data).__name__} has no property {property!r}")
        self.props.append((data, property))

    def label(self, text="", **kwargs):
        self.labels.append(text)

    def separator(self, **kwargs):
        pass

    def shown(self, data=None):
        """Names of the properties laid out (of `data` only, when given)."""
        return [name for owner, name in self.props if data is None or owner == data]


def panel_instance(panel_class, layout):
    """The panel's Python methods and attributes bound to an object whose layout is `layout`
    (a registered Panel cannot be instantiated outside a redraw)."""
    instance = SimpleNamespace(layout=layout)
    for klass in reversed(panel_class.__mro__):
        if klass.__module__.startswith("bpy") or klass is object:
            continue
        for name, value in vars(klass).items():
            if inspect.isfunction(value):
                setattr(instance, name, MethodType(value, instance))
            elif not name.startswith("__") and not isinstance(value, classmethod):
                setattr(instance, name, value)
    return instance


def draw(panel_class, **context_members):
    """(poll result, RecordingLayout) of one panel in the current context plus `context_members`."""
    with bpy.context.temp_override(**context_members):
        if not panel_class.poll(bpy.context):
            return False, None
        layout = RecordingLayout()
        panel_class.draw(panel_instance(panel_class, layout), bpy.context)
        return True, layout


def addon_panels():
    from adaptive_ppm_addon import ui
    return {panel.__name__: panel for panel in ui.classes}


def light_settings_the_exporter_reads(light):
    """Names of the light's properties export_light() reads (found by a proxy that records reads)."""
    from adaptive_ppm_addon.export import light as light_export
    from adaptive_ppm_addon.export.report import ExportReport

    read = []

    class ReadRecorder:
        def __getattr__(self, name):
            if name in light.bl_rna.properties:
                read.append(name)
            return getattr(light, name)

    light_export.export_light(ReadRecorder(), [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
                              ExportReport())
    return set(read) - {"name"}


# Settings the exporter reads only to warn that the engine ignores them.
READ_ONLY_TO_WARN = {"spread"}
LIGHT_STATES = [('POINT', None), ('SPOT', None), ('SUN', None),
                ('AREA', 'SQUARE'), ('AREA', 'RECTANGLE'), ('AREA', 'DISK'), ('AREA', 'ELLIPSE')]


def check_panels():
    """Every engine panel drawn in every state: {check name: problem or ''} (empty = fine)."""
    from adaptive_ppm_addon.engine import ENGINE_ID
    panels = addon_panels()
    scene = bpy.context.scene
    scene.render.engine = ENGINE_ID
    settings = scene.adaptive_ppm
    outcome = {}

    def expect(name, condition, problem):
        outcome[name] = "" if condition else problem

    for alpha_mode in ('ADAPTIVE', 'FIXED'):
        for radius_mode in ('AUTO', 'WORLD'):
            settings.alpha_mode, settings.initial_radius_mode = alpha_mode, radius_mode
            state = f"{alpha_mode}/{radius_mode}"
            polled, layout = draw(panels["RENDER_PT_adaptive_ppm_sampling"])
            shown = layout.shown(settings) if polled else []
            wanted = ["beta"] if alpha_mode == 'ADAPTIVE' else ["alpha"]
            wanted += ["noise_threshold", "passes", "time_limit", "photons_per_pass"]
            unwanted = "alpha" if alpha_mode == 'ADAPTIVE' else "beta"
            expect(f"Sampling {state}", polled and set(wanted) <= set(shown) and unwanted not in shown,
                   f"Sampling shows {shown}, wanted {wanted} and not {unwanted}")
            polled, layout = draw(panels["RENDER_PT_adaptive_ppm_radius"])
            shown = layout.shown(settings) if polled else []
            wanted = ["initial_radius_mode", "initial_radius" if radius_mode == 'WORLD' else "initial_radius_pixels"]
            expect(f"Initial Radius {state}", polled and set(wanted) <= set(shown),
                   f"Initial Radius shows {shown}, wanted {wanted}")
            polled, layout = draw(panels["RENDER_PT_adaptive_ppm_advanced"])
            shown = layout.shown(settings) if polled else []
            wanted = ["alpha_min", "alpha_max", "gradient_scale", "gradient_sigmas", "kernel", "seed"]
            expect(f"Advanced {state}", polled and set(wanted) <= set(shown),
                   f"Advanced shows {shown}, wanted {wanted}")
    # Where Cycles has them: the bounces in Light Paths, the threads in Performance.
    for panel, wanted in (("RENDER_PT_adaptive_ppm_light_paths", {"max_bounces", "direct_light", "indirect_light"}),
                          ("RENDER_PT_adaptive_ppm_performance", {"threads", "refresh_interval"})):
        polled, layout = draw(panels[panel])
        shown = set(layout.shown(settings)) if polled else set()
        expect(panel, wanted <= shown, f"{panel} shows {sorted(shown)}, wanted {sorted(wanted)}")
    settings.alpha_mode, settings.initial_radius_mode = 'ADAPTIVE', 'AUTO'

    polled, layout = draw(panels["RENDER_PT_adaptive_ppm_viewport"])
    wanted = {"viewport_passes", "viewport_photons_per_pass"}
    expect("Viewport", polled and wanted <= set(layout.shown(settings)), "Viewport settings missing")

    polled, layout = draw(panels["RENDER_PT_adaptive_ppm_denoise"])
    expect("Denoise", polled and "denoising_prefilter" in layout.shown(settings), "Denoise lacks its Prefilter")

    polled, layout = draw(panels["RENDER_PT_adaptive_ppm_film"])
    expect("Film", polled and "film_transparent" in layout.shown(scene.render), "Film lacks Transparent")
    polled, layout = draw(panels["VIEWLAYER_PT_adaptive_ppm_passes"], view_layer=bpy.context.view_layer)
    wanted = {"use_pass_alpha", "use_pass_radius", "use_pass_gradient", "use_pass_photon_count", "use_pass_error"}
    expect("Passes", polled and wanted <= set(layout.shown()), "View Layer passes incomplete")

    from adaptive_ppm_addon import blender_passes, cryptomatte
    for panel, wanted in (("VIEWLAYER_PT_adaptive_ppm_passes_data",
                           set(blender_passes.INCLUDE_PROPERTIES + blender_passes.INDEX_PROPERTIES)
                           | {"pass_alpha_threshold"}),
                          ("VIEWLAYER_PT_adaptive_ppm_passes_light", set(blender_passes.LIGHT_PROPERTIES)),
                          ("VIEWLAYER_PT_adaptive_ppm_passes_cryptomatte",
                           set(cryptomatte.PROPERTIES) | {"pass_cryptomatte_depth"})):
        polled, layout = draw(panels[panel], view_layer=bpy.context.view_layer)
        shown = set(layout.shown(bpy.context.view_layer)) if polled else set()
        expect(panel, wanted <= shown, f"{panel} shows {sorted(shown)}, wanted {sorted(wanted)}")

    # A pass flag the engine does not write, turned on (for Cycles, say), is shown to be turned off.
    view_layer = bpy.context.view_layer
    view_layer.use_pass_vector = True
    try:
        polled, layout = draw(panels["VIEWLAYER_PT_adaptive_ppm_passes_light"], view_layer=view_layer)
        expect("Not written", polled and "use_pass_vector" in layout.shown(view_layer),
               "a pass the engine does not write, turned on, is not shown to be turned off")
    finally:
        view_layer.use_pass_vector = False

    world = bpy.data.worlds.new("panel test world")
    try:
        polled, layout = draw(panels["WORLD_PT_adaptive_ppm_visibility"], world=world)
        expect("World", polled and "camera" in layout.shown(world.cycles_visibility),
               "the World tab does not show Ray Visibility > Camera, which the exporter reads")
    finally:
        bpy.data.worlds.remove(world)
    polled, _ = draw(panels["WORLD_PT_adaptive_ppm_visibility"], world=None)
    expect("World without a world", not polled, "Ray Visibility polls True without a world")

    from adaptive_ppm_addon.export.object_visibility import RAY_PROPERTIES
    mesh = bpy.data.meshes.new("panel test mesh")
    obj = bpy.data.objects.new("panel test object", mesh)
    try:
        polled, layout = draw(panels["OBJECT_PT_adaptive_ppm_visibility"], object=obj)
        wanted = {prop for prop, _ in RAY_PROPERTIES} | {"is_holdout", "is_shadow_catcher"}
        shown = set(layout.shown(obj)) if polled else set()
        expect("Object", wanted <= shown,
               f"the Object tab shows {sorted(shown)} of the visibility the exporter reads, {sorted(wanted)}")
    finally:
        bpy.data.objects.remove(obj)
        bpy.data.meshes.remove(mesh)
    polled, _ = draw(panels["OBJECT_PT_adaptive_ppm_visibility"], object=None)
    expect("Object without an object", not polled, "Ray Visibility polls True without an object")
    instancer = bpy.data.objects.new("panel test instancer", None)
    instancer.instance_type = 'COLLECTION'  # the export reads an instancer's visibility too
    try:
        polled, _ = draw(panels["OBJECT_PT_adaptive_ppm_visibility"], object=instancer)
        expect("Object: a collection instancer", polled, "Ray Visibility is not shown for a collection instancer")
    finally:
        bpy.data.objects.remove(instancer)

    light_panels = [panel for panel in panels.values() if getattr(panel, "bl_context", "") == "data"]
    for panel in light_panels:
        polled, _ = draw(panel, light=None)
        expect(f"{panel.__name__} without a light", not polled, "polls True without a light")
    light = bpy.data.lights.new("panel test light", 'POINT')
    try:
        for kind, shape in LIGHT_STATES:
            light.type = kind
            light = bpy.data.lights[light.name]  # the datablock's RNA type changes with its type
            if shape:
                light.shape = shape
            shown = set()
            for panel in light_panels:
                polled, layout = draw(panel, light=light)
                if polled:
                    shown |= set(layout.shown(light))
            missing = light_settings_the_exporter_reads(light) - shown - READ_ONLY_TO_WARN
            expect(f"Light {kind} {shape or ''}".strip(), not missing,
                   f"the exporter reads {sorted(missing)} but the Light tab does not show them")
    finally:
        bpy.data.lights.remove(light)
    return outcome


if __name__ == "__main__":  # the bpy 4.2 test: python panel_drawing.py <checkout>
    sys.path.insert(0, sys.argv[1])
    import adaptive_ppm_addon
    adaptive_ppm_addon.register()
    try:
        print("PANEL-CHECKS " + json.dumps(check_panels()), flush=True)
    finally:
        adaptive_ppm_addon.unregister()  # bpy 4.2 crashes at exit while Python classes are registered
    # bpy 4.2 as a module also crashes at exit after the interpreter has finalized, depending only on
    # which modules were imported (`import bpy; import adaptive_ppm_addon`, with nothing registered, is
    # enough): its SpaceType destructors, run by the C library's exit handlers, free Blender's own Python
    # panel classes and take the GIL of a finalized interpreter (gdb: SpaceType::~SpaceType ->
    # bpy_class_free -> PyGILState_Ensure(interp=0)). The checks are printed: leave without that teardown.
    import os
    os._exit(0)
