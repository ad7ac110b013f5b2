"""`blender -b [scene.blend] -P adaptive_ppm_addon/headless.py -- [options]`: the `render`
command (cli/headless.py) run by a Blender binary. Blender runs this file as a script, outside
any package: it imports the command line of the copy of the add-on this file is in (a checkout,
or an installed extension or add-on) and runs it; the command renders with whichever copy is
registered (cli/registered_addon.py), as before the command line had its own folder.
Only the standard library is imported here."""
import importlib
import sys
from pathlib import Path


def _render_command():
    import addon_utils
    here = Path(__file__).resolve().parent
    for module in addon_utils.modules():
        if getattr(module, "__file__", None) and Path(module.__file__).resolve().parent == here:  # this file is in an installed copy
            addon_utils.enable(module.__name__, default_set=False)  # before its modules are imported
            return importlib.import_module(module.__name__ + ".cli.headless")
    if str(here.parent) not in sys.path:  # a checkout: its package by its folder's name
        sys.path.insert(0, str(here.parent))
    return importlib.import_module(here.name + ".cli.headless")


if __name__ == "__main__":
    status = _render_command().run_in_blender(sys.argv, __file__)
    if status is not None:  # None: Blender's own -a/-f render next
        sys.exit(status)
