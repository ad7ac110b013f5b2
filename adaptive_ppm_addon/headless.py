"""`blender -b [scene.blend] -P adaptive_ppm_addon/headless.py -- [options]`: the `render`
command (cli/headless.py) run by a Blender binary. Blender runs this file as a script, outside
any package: it imports the command from the installed copy of the add-on if Blender has one
(extension or classic add-on), else from the checkout this file is in, and runs it.
Only the standard library is imported here."""
import importlib
import sys
from pathlib import Path


def _render_command():
    import addon_utils
    installed = [m.__name__ for m in addon_utils.modules()
                 if m.__name__ == "adaptive_ppm_addon" or m.__name__.endswith(".adaptive_ppm")]
    if installed:
        return importlib.import_module(installed[0] + ".cli.headless")
    checkout = str(Path(__file__).resolve().parent.parent)
    if checkout not in sys.path:
        sys.path.insert(0, checkout)
    return importlib.import_module("adaptive_ppm_addon.cli.headless")


if __name__ == "__main__":
    status = _render_command().run_in_blender(sys.argv, __file__)
    if status is not None:  # None: Blender's own -a/-f render next
        sys.exit(status)
