"""Blender's data passes (Depth, Mist, Position, Normal, Object Index, Material Index) and the
Emission and Environment light passes, as Cycles writes them, under Cycles' names, so that the
compositor and multilayer EXR see the same passes with either engine.

They are the view layer's own properties (View Layer > Passes, `view_layer.use_pass_z`, ...),
which Cycles and EEVEE read too. The engine traces them once after the last pass from camera
paths of their own (Renderer.data_passes: native/src/data_passes.h), so the passes cost
nothing while the image refines.
"""
import bpy
import numpy as np

from . import cryptomatte

# Blender 5.0 spells four of the passes out; 3.x and 4.x name them IndexOB, IndexMA, Emit and Env.
_SPELLED_OUT = bpy.app.version >= (5, 0, 0)

# (view layer property, pass name, channels, channel ids, socket type, Renderer.data_passes keyword),
# in the order of Cycles' View Layer > Passes panels (ui.py draws them in these groups).
PASSES = (
    ("use_pass_z", "Depth", 1, "Z", 'VALUE', "depth"),
    ("use_pass_mist", "Mist", 1, "Z", 'VALUE', "mist"),
    ("use_pass_position", "Position", 3, "XYZ", 'VECTOR', "position"),
    ("use_pass_normal", "Normal", 3, "XYZ", 'VECTOR', "normal"),
    ("use_pass_object_index", "Object Index" if _SPELLED_OUT else "IndexOB", 1, "X", 'VALUE', "object_index"),
    ("use_pass_material_index", "Material Index" if _SPELLED_OUT else "IndexMA", 1, "X", 'VALUE', "material_index"),
    ("use_pass_emit", "Emission" if _SPELLED_OUT else "Emit", 3, "RGB", 'COLOR', "emission"),
    ("use_pass_environment", "Environment" if _SPELLED_OUT else "Env", 3, "RGB", 'COLOR', "environment"),
)
INCLUDE_PROPERTIES = ("use_pass_z", "use_pass_mist", "use_pass_position", "use_pass_normal")
INDEX_PROPERTIES = ("use_pass_object_index", "use_pass_material_index")
LIGHT_PROPERTIES = ("use_pass_emit", "use_pass_environment")
# The checkboxes' words where Cycles' panels use others than the properties' names.
LABELS = {"use_pass_emit": "Emission"}
assert {p[0] for p in PASSES} == set(INCLUDE_PROPERTIES + INDEX_PROPERTIES + LIGHT_PROPERTIES)
# Every flag the engine reads (for the panels, the tests and the scripts that set them).
PROPERTIES = tuple(p[0] for p in PASSES) + cryptomatte.PROPERTIES

# Camera paths per pixel: the mean passes (Normal, Mist, Emission, Environment) average them;
# Depth, Position and the indices are the first path's, as Cycles writes them at its first sample.
SAMPLES = 16

# World > Mist Pass > Falloff as the exponent Cycles raises the linear mist to.
MIST_FALLOFF = {'QUADRATIC': 2.0, 'LINEAR': 1.0, 'INVERSE_QUADRATIC': 0.5}


def enabled(view_layer):
    """The passes the view layer asks for: (pass name, channels, channel ids, socket type, keyword);
    Cryptomatte's layers as passes of two (id, coverage) pairs each, keyword None."""
    passes = [entry[1:] for entry in PASSES if getattr(view_layer, entry[0], False)]
    for _, _, names in cryptomatte.enabled(view_layer):
        passes += [(name, 4, "rgba", 'COLOR', None) for name in names]  # lower case, as Cycles names them
    return passes


# View layer flags that are settings or always on, not passes this engine could skip.
_NOT_PASSES = {"use_pass_combined", "use_pass_cryptomatte_accurate"}
_WRITTEN = set(PROPERTIES)


def not_written_properties(view_layer):
    """The flags of the passes the view layer asks for that this engine does not write: Vector, UV,
    AO, Shadow, the light passes but Emission and Environment (set for another engine, say)."""
    return [key for key in view_layer.bl_rna.properties.keys() if key.startswith("use_pass_")
            and key not in _WRITTEN and key not in _NOT_PASSES and getattr(view_layer, key)]


def not_written(view_layer):
    """Their names, as the View Layer tab shows them: a render says them in its warning rather than
    leave them empty without a word."""
    properties = view_layer.bl_rna.properties
    return [properties[key].name for key in not_written_properties(view_layer)]


def memory_map_passes(view_layer):
    """What the passes hold, in units of a map pass (render_memory.MAP_PASS_BYTES_PER_PIXEL: a float32
    in the render result and the loop's copy): one per channel; Cryptomatte's channels one and a half
    (the engine's layer, the pass cut from it, the render result's), rounded up."""
    halves = sum(channels * (2 if keyword else 3) for _, channels, _, _, keyword in enabled(view_layer))
    return (halves + 1) // 2


def mist_keywords(world):
    """World > Mist Pass as Renderer.data_passes reads it (Blender's defaults without a world)."""
    if world is None:
        return dict(mist_start=5.0, mist_depth=25.0, mist_falloff=2.0)
    mist = world.mist_settings
    return dict(mist_start=mist.start, mist_depth=mist.depth, mist_falloff=MIST_FALLOFF[mist.falloff])


def trace(renderer, view_layer, world, passes):
    """{pass name: float32 pixels, rows bottom-up as Blender's passes} of `passes` (enabled())."""
    arrays = {}
    keywords = {}
    for name, channels, _, _, keyword in passes:
        if keyword is None:
            continue  # a Cryptomatte pass: below
        shape = (renderer.height, renderer.width) + ((channels,) if channels > 1 else ())
        arrays[name] = keywords[keyword] = np.zeros(shape, np.float32)
    layers = cryptomatte.enabled(view_layer)  # the passes of enabled() hold them all
    pairs = cryptomatte.levels(view_layer)
    for _, keyword, _ in layers:
        keywords[keyword] = np.zeros((renderer.height, renderer.width, 2 * pairs), np.float32)
    renderer.data_passes(samples=SAMPLES, bottom_up=True, alpha_threshold=view_layer.pass_alpha_threshold,
                         cryptomatte_levels=pairs, **mist_keywords(world), **keywords)
    for _, keyword, names in layers:
        for index, name in enumerate(names):  # (id, coverage, id, coverage) per pass
            arrays[name] = np.ascontiguousarray(keywords[keyword][..., 4 * index:4 * index + 4])
    return arrays
