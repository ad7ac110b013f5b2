"""The copy of the add-on that renders: an installed one (extension or classic add-on) if
Blender has one, else the checkout this package is in. The command line reaches the add-on's
modules only through it, so that it renders with whichever copy is registered."""
import atexit
import importlib
import sys
from pathlib import Path

from ..engine_id import ENGINE_ID

ADDON_PACKAGE = "adaptive_ppm_addon"  # the checkout's package; an extension is <repository>.adaptive_ppm


def registered_engine():
    import bpy
    return any(getattr(e, "bl_idname", None) == ENGINE_ID and getattr(e, "is_registered", False)
               for e in bpy.types.RenderEngine.__subclasses__())


def engine_module():
    """The engine module of whichever copy of the add-on is registered (extension or checkout)."""
    import bpy
    for engine_class in bpy.types.RenderEngine.__subclasses__():
        if getattr(engine_class, "bl_idname", None) == ENGINE_ID and getattr(engine_class, "is_registered", False):
            return sys.modules[engine_class.__module__]
    raise RuntimeError("the Adaptive PPM engine is not registered")


def addon_module(name):
    """A module of the registered copy of the add-on, e.g. "export.report"."""
    return importlib.import_module(engine_module().__package__ + "." + name)


def installed_addon_names():
    """Module names of the installed copies Blender knows (extension or classic add-on)."""
    import addon_utils
    return [m.__name__ for m in addon_utils.modules()
            if m.__name__ == ADDON_PACKAGE or m.__name__.endswith(".adaptive_ppm")]


def ensure_addon_enabled():
    """Enable the add-on: an installed copy (extension or classic) if there is one, else this checkout."""
    if registered_engine():
        return
    import addon_utils
    for module_name in installed_addon_names():
        addon_utils.enable(module_name, default_set=False)
        if registered_engine():
            return
    checkout = str(Path(__file__).resolve().parents[2])
    if checkout not in sys.path:
        sys.path.insert(0, checkout)
    package = importlib.import_module(ADDON_PACKAGE)
    package.register()
    # The bpy 4.2 module crashes at exit while Python classes (panels, engines) are
    # registered; Blender 3.4 may have unregistered them itself by then.
    atexit.register(lambda: package.unregister() if registered_engine() else None)
