"""Panels of the Adaptive PPM engine, laid out like Cycles' (sampling first, advanced collapsed),
and the built-in panels that stay visible for it."""
import bpy

from . import blender_passes, cryptomatte, oidn
from .export.light import cycles_cast_shadow_owner
from .export.object_visibility import RAY_PROPERTIES, shows_visibility
from .engine import ENGINE_ID, MAP_PASSES


class _EnginePanel:
    bl_space_type = 'PROPERTIES'
    bl_region_type = 'WINDOW'
    COMPAT_ENGINES = {ENGINE_ID}

    @classmethod
    def poll(cls, context):
        return context.engine in cls.COMPAT_ENGINES

    def split_layout(self):
        """The panel's layout with labels left of the values, as in Cycles' panels."""
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        return layout


class RENDER_PT_adaptive_ppm_sampling(_EnginePanel, bpy.types.Panel):
    bl_label = "Sampling"
    bl_context = "render"

    def draw(self, context):
        layout = self.split_layout()
        settings = context.scene.adaptive_ppm

        layout.prop(settings, "alpha_mode", expand=True)
        column = layout.column()
        if settings.alpha_mode == 'ADAPTIVE':
            column.scale_y = 1.2  # beta is the setting of this engine: make it prominent
            column.prop(settings, "beta")
        else:
            column.prop(settings, "alpha")

        column = layout.column(align=True)
        column.prop(settings, "noise_threshold")
        column.prop(settings, "passes")
        column.prop(settings, "time_limit")
        layout.prop(settings, "photons_per_pass")


class RENDER_PT_adaptive_ppm_denoise(_EnginePanel, bpy.types.Panel):
    bl_label = "Denoise"
    bl_context = "render"
    bl_parent_id = "RENDER_PT_adaptive_ppm_sampling"

    def draw_header(self, context):
        self.layout.prop(context.scene.adaptive_ppm, "use_denoising", text="")

    def draw(self, context):
        layout = self.split_layout()
        layout.active = context.scene.adaptive_ppm.use_denoising
        reason = oidn.unavailable_reason()
        if reason:
            layout.label(text="This Blender offers add-ons no OpenImageDenoise", icon='ERROR')
        else:
            layout.label(text="OpenImageDenoise, guided by albedo and normal")
        layout.prop(context.scene.adaptive_ppm, "denoising_prefilter")


class RENDER_PT_adaptive_ppm_radius(_EnginePanel, bpy.types.Panel):
    bl_label = "Initial Radius"
    bl_context = "render"
    bl_parent_id = "RENDER_PT_adaptive_ppm_sampling"

    def draw(self, context):
        layout = self.split_layout()
        settings = context.scene.adaptive_ppm
        layout.prop(settings, "initial_radius_mode", text="Mode")
        if settings.initial_radius_mode == 'WORLD':
            layout.prop(settings, "initial_radius")
        else:
            layout.prop(settings, "initial_radius_pixels")


class RENDER_PT_adaptive_ppm_viewport(_EnginePanel, bpy.types.Panel):
    """The Rendered viewport's own budget, as Cycles' Viewport sub-panel."""
    bl_label = "Viewport"
    bl_context = "render"
    bl_parent_id = "RENDER_PT_adaptive_ppm_sampling"

    def draw(self, context):
        layout = self.split_layout()
        settings = context.scene.adaptive_ppm
        column = layout.column(align=True)
        column.prop(settings, "viewport_passes", text="Passes")
        column.prop(settings, "viewport_photons_per_pass", text="Photons per Pass")


class RENDER_PT_adaptive_ppm_advanced(_EnginePanel, bpy.types.Panel):
    bl_label = "Advanced"
    bl_context = "render"
    bl_parent_id = "RENDER_PT_adaptive_ppm_sampling"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        layout = self.split_layout()
        settings = context.scene.adaptive_ppm

        column = layout.column(align=True)
        column.active = settings.alpha_mode == 'ADAPTIVE'
        column.prop(settings, "alpha_min", text="Alpha Min")
        column.prop(settings, "alpha_max", text="Max")
        column = layout.column()
        column.active = settings.alpha_mode == 'ADAPTIVE'
        column.prop(settings, "gradient_scale")
        column.prop(settings, "gradient_sigmas")
        layout.prop(settings, "kernel")
        layout.prop(settings, "seed")


class RENDER_PT_adaptive_ppm_light_paths(_EnginePanel, bpy.types.Panel):
    """Where Cycles keeps its bounces: the depth and how the light is carried."""
    bl_label = "Light Paths"
    bl_context = "render"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        layout = self.split_layout()
        settings = context.scene.adaptive_ppm
        layout.prop(settings, "max_bounces")
        layout.prop(settings, "direct_light")
        row = layout.row()
        row.active = settings.direct_light == 'SAMPLED'
        row.prop(settings, "indirect_light")


class RENDER_PT_adaptive_ppm_performance(_EnginePanel, bpy.types.Panel):
    """Where Cycles keeps its threads."""
    bl_label = "Performance"
    bl_context = "render"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        layout = self.split_layout()
        settings = context.scene.adaptive_ppm
        layout.prop(settings, "threads")
        layout.prop(settings, "refresh_interval")


class RENDER_PT_adaptive_ppm_film(_EnginePanel, bpy.types.Panel):
    bl_label = "Film"
    bl_context = "render"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        layout = self.split_layout()
        layout.prop(context.scene.render, "film_transparent", text="Transparent")


class VIEWLAYER_PT_adaptive_ppm_passes(_EnginePanel, bpy.types.Panel):
    bl_label = "Adaptive PPM Passes"
    bl_context = "view_layer"

    def draw(self, context):
        layout = self.split_layout()
        layer_settings = context.view_layer.adaptive_ppm
        column = layout.column(heading="Include", align=True)
        for prop, _, _ in MAP_PASSES:
            column.prop(layer_settings, prop)
        layout.column(heading="Data").prop(layer_settings, "use_pass_denoising_data")


class VIEWLAYER_PT_adaptive_ppm_layer_passes(_EnginePanel, bpy.types.Panel):
    """Blender's own passes, as Cycles lays them out (View Layer > Passes > Data, Light)."""
    bl_label = "Passes"
    bl_context = "view_layer"

    def draw(self, context):
        pass


class _PassesSubpanel(_EnginePanel):
    bl_context = "view_layer"
    bl_parent_id = "VIEWLAYER_PT_adaptive_ppm_layer_passes"


class VIEWLAYER_PT_adaptive_ppm_passes_data(_PassesSubpanel, bpy.types.Panel):
    bl_label = "Data"

    def draw(self, context):
        layout = self.split_layout()
        view_layer = context.view_layer
        column = layout.column(heading="Include", align=True)
        for prop in blender_passes.INCLUDE_PROPERTIES:
            column.prop(view_layer, prop)
        column = layout.column(heading="Indexes", align=True)
        for prop in blender_passes.INDEX_PROPERTIES:
            column.prop(view_layer, prop)
        layout.prop(view_layer, "pass_alpha_threshold")


class VIEWLAYER_PT_adaptive_ppm_passes_light(_PassesSubpanel, bpy.types.Panel):
    bl_label = "Light"

    def draw(self, context):
        layout = self.split_layout()
        column = layout.column(heading="Other", align=True)
        view_layer = context.view_layer
        for prop in blender_passes.LIGHT_PROPERTIES:
            column.prop(view_layer, prop, text=blender_passes.LABELS.get(prop, view_layer.bl_rna.properties[prop].name))
        # Passes turned on for another engine, which this one does not write: shown so that they can
        # be turned off (the render names them in its warning).
        unwritten = blender_passes.not_written_properties(view_layer)
        if unwritten:
            column = layout.column(heading="Not Written", align=True)
            for prop in unwritten:
                column.prop(view_layer, prop)


class VIEWLAYER_PT_adaptive_ppm_passes_cryptomatte(_PassesSubpanel, bpy.types.Panel):
    bl_label = "Cryptomatte"

    def draw(self, context):
        layout = self.split_layout()
        view_layer = context.view_layer
        column = layout.column(heading="Include", align=True)
        for prop in cryptomatte.PROPERTIES:
            column.prop(view_layer, prop, text=prop.rsplit("_", 1)[1].title())  # Object, Material, Asset
        layout.prop(view_layer, "pass_cryptomatte_depth", text="Levels")


class _LightPanel(_EnginePanel):
    bl_context = "data"

    @classmethod
    def poll(cls, context):
        return context.light is not None and super().poll(context)


class DATA_PT_adaptive_ppm_light(_LightPanel, bpy.types.Panel):
    """Every light setting the exporter reads (export/light.py), in one panel as Cycles has it:
    the built-in Light panels are EEVEE's or show only the type row."""
    bl_label = "Light"

    def draw(self, context):
        layout = self.layout
        light = context.light
        layout.row().prop(light, "type", expand=True)
        layout.use_property_split = True
        layout.use_property_decorate = False

        column = layout.column()
        if hasattr(light, "use_temperature"):  # Blender 4.5+
            row = column.row(align=True, heading="Temperature")
            row.prop(light, "use_temperature", text="")
            sub = row.row()
            sub.active = light.use_temperature
            sub.prop(light, "temperature", text="")
        column.prop(light, "color")
        column.prop(light, "energy")
        for optional in ("exposure", "normalize"):  # Blender 4.0+
            if hasattr(light, optional):
                column.prop(light, optional)

        column = layout.column()
        if light.type in {'POINT', 'SPOT'}:
            column.prop(light, "shadow_soft_size", text="Radius")
            if hasattr(light, "use_soft_falloff"):  # Blender 4.0+; older ones always use it
                column.prop(light, "use_soft_falloff")
        elif light.type == 'SUN':
            column.prop(light, "angle")
        elif light.type == 'AREA':
            column.prop(light, "shape")
            sub = column.column(align=True)
            if light.shape in {'SQUARE', 'DISK'}:
                sub.prop(light, "size")
            else:
                sub.prop(light, "size", text="Size X")
                sub.prop(light, "size_y", text="Y")
        layout.column().prop(*cycles_cast_shadow_owner(light), text="Cast Shadow")


class DATA_PT_adaptive_ppm_spot(_LightPanel, bpy.types.Panel):
    """The spot cone (Blender's own Beam Shape panel is a child of an EEVEE panel)."""
    bl_label = "Beam Shape"
    bl_parent_id = "DATA_PT_adaptive_ppm_light"

    @classmethod
    def poll(cls, context):
        return super().poll(context) and context.light.type == 'SPOT'

    def draw(self, context):
        layout = self.split_layout()
        light = context.light
        column = layout.column()
        column.prop(light, "spot_size", text="Angle")
        column.prop(light, "spot_blend", text="Blend", slider=True)
        column.prop(light, "show_cone")


class WORLD_PT_adaptive_ppm_visibility(_EnginePanel, bpy.types.Panel):
    """The world's ray visibility the exporter reads (Cycles' panel is Cycles' own)."""
    bl_label = "Ray Visibility"
    bl_context = "world"

    @classmethod
    def poll(cls, context):
        return (context.world is not None and getattr(context.world, "cycles_visibility", None) is not None
                and super().poll(context))

    def draw(self, context):
        layout = self.split_layout()
        layout.column().prop(context.world.cycles_visibility, "camera")


class OBJECT_PT_adaptive_ppm_visibility(_EnginePanel, bpy.types.Panel):
    """The object's ray visibility and mask the exporter reads (Cycles' panels are Cycles' own)."""
    bl_label = "Ray Visibility"
    bl_context = "object"

    @classmethod
    def poll(cls, context):
        obj = context.object
        return obj is not None and shows_visibility(obj) and hasattr(obj, "visible_camera") and super().poll(context)

    def draw(self, context):
        obj = context.object
        layout = self.split_layout()
        column = layout.column(heading="Ray Visibility")
        for prop, _ in RAY_PROPERTIES:
            column.prop(obj, prop, text=prop.removeprefix("visible_").title())  # Cycles' words: Camera, ...
        column = layout.column(heading="Mask")
        column.prop(obj, "is_holdout")
        row = column.row()
        row.prop(obj, "is_shadow_catcher")
        row.active = False  # read, not built: the export names it


classes = (
    RENDER_PT_adaptive_ppm_sampling,
    RENDER_PT_adaptive_ppm_denoise,
    RENDER_PT_adaptive_ppm_radius,
    RENDER_PT_adaptive_ppm_viewport,
    RENDER_PT_adaptive_ppm_advanced,
    RENDER_PT_adaptive_ppm_light_paths,
    RENDER_PT_adaptive_ppm_film,
    RENDER_PT_adaptive_ppm_performance,
    VIEWLAYER_PT_adaptive_ppm_layer_passes,
    VIEWLAYER_PT_adaptive_ppm_passes_data,
    VIEWLAYER_PT_adaptive_ppm_passes_light,
    VIEWLAYER_PT_adaptive_ppm_passes_cryptomatte,
    VIEWLAYER_PT_adaptive_ppm_passes,
    DATA_PT_adaptive_ppm_light,
    DATA_PT_adaptive_ppm_spot,
    WORLD_PT_adaptive_ppm_visibility,
    OBJECT_PT_adaptive_ppm_visibility,
)

# Built-in panels shown for this engine besides the engine-agnostic ones (those that list
# 'BLENDER_RENDER'): the node-tree surface panels of materials and the world.
_EXTRA_BUILTIN_PANELS = (
    "EEVEE_MATERIAL_PT_context_material",
    "EEVEE_MATERIAL_PT_surface",
    "EEVEE_WORLD_PT_surface",
    "DATA_PT_camera_dof",
    "DATA_PT_camera_dof_aperture",
    "EEVEE_WORLD_PT_mist",  # World > Mist Pass: start, depth and falloff, which the Mist pass reads
)
# Engine-agnostic panels replaced by ours (the light's settings, the 3.x area shape; the spot
# cone, which Blender puts under an EEVEE panel), and kinds that need features this engine lacks
# (preview renders, Freestyle lines, grease pencil, legacy textures, custom light falloff).
_REPLACED_PANELS = {"DATA_PT_light", "DATA_PT_area", "DATA_PT_spot"}
_UNSUPPORTED_PANEL_WORDS = ("_PT_preview", "freestyle", "gpencil", "grease_pencil", "TEXTURE_PT_", "falloff_curve")

_panels_added_to = []


def _builtin_panels():
    panels = [panel for panel in bpy.types.Panel.__subclasses__()
              if isinstance(getattr(panel, "COMPAT_ENGINES", None), set)]
    # Copies of a panel for another editor (the node editor's NODE_DATA_PT_light) share the
    # original's COMPAT_ENGINES set object: adding the engine to the copy adds it to the original.
    replaced_sets = [panel.COMPAT_ENGINES for panel in panels if panel.__name__ in _REPLACED_PANELS]
    for panel in panels:
        engines = panel.COMPAT_ENGINES
        name = panel.__name__
        if any(engines is replaced for replaced in replaced_sets):
            continue
        if any(word in name for word in _UNSUPPORTED_PANEL_WORDS):
            continue
        if 'BLENDER_RENDER' in engines or name in _EXTRA_BUILTIN_PANELS:
            yield panel


def add_builtin_panels():
    """Add the engine to the built-in panels' COMPAT_ENGINES (format, output, frame range,
    colour management, camera and depth of field, light, world, material, ...)."""
    for panel in _builtin_panels():
        if ENGINE_ID not in panel.COMPAT_ENGINES:
            panel.COMPAT_ENGINES.add(ENGINE_ID)
            _panels_added_to.append(panel)


def remove_builtin_panels():
    while _panels_added_to:
        _panels_added_to.pop().COMPAT_ENGINES.discard(ENGINE_ID)
