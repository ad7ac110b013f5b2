"""Adaptive PPM: progressive photon mapping with per-pixel adaptive alpha (Fu and Jensen)
as a Blender render engine."""

bl_info = {  # classic add-on installs (Blender 3.4+); extensions read blender_manifest.toml
    "name": "Adaptive PPM",
    "author": "Adaptive PPM developers",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "Properties > Render > Render Engine > Adaptive PPM",
    "description": "Progressive photon mapping with per-pixel adaptive alpha (Fu and Jensen)",
    "category": "Render",
}

import bpy  # noqa: E402

from . import native_module  # noqa: E402

# Run from a source checkout in a Blender without numpy or the engine (Debian's 3.4):
# make the checkout's virtual environment importable before anything needs numpy.
native_module.add_fallback_paths()

from . import engine, properties, ui, viewport  # noqa: E402
from .export import report  # noqa: E402

_classes = properties.classes + engine.classes + ui.classes


def register():
    for cls in _classes:
        bpy.utils.register_class(cls)
    properties.add_pointers()
    ui.add_builtin_panels()
    report.register()
    viewport.register()


def unregister():
    viewport.unregister()
    report.unregister()
    ui.remove_builtin_panels()
    properties.remove_pointers()
    for cls in reversed(_classes):
        bpy.utils.unregister_class(cls)
