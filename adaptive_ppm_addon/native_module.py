"""Finding the native engine (adaptive_ppm_native) from inside Blender.

Installed as an extension, its wheel is on sys.path already. A classic add-on
run from a source checkout (`blender -b -P adaptive_ppm_addon/headless.py`)
may sit in a Blender whose Python lacks it and numpy: then the checkout's
virtual environment is appended to sys.path (appended, so Blender's own
packages keep precedence), or the folder named by ADAPTIVE_PPM_SITE_PACKAGES.
"""
import importlib.util
import os
import sys
from pathlib import Path



class NativeModuleMissing(Exception):
    """adaptive_ppm_native cannot be imported; the message says how to install it."""


def _candidate_site_packages():
    configured = os.environ.get("ADAPTIVE_PPM_SITE_PACKAGES")
    if configured:
        yield Path(configured)
    checkout = Path(__file__).resolve().parent.parent
    version = f"python{sys.version_info.major}.{sys.version_info.minor}"
    yield checkout / ".venv" / "lib" / version / "site-packages"


def add_fallback_paths():
    """Append site-packages folders that provide the engine (only when it is not importable).
    Imports only the standard library, so it can run before numpy is importable."""
    # find_spec looks the packages up without importing them (registering stays fast).
    if importlib.util.find_spec("adaptive_ppm_native") and importlib.util.find_spec("numpy"):
        return
    for folder in _candidate_site_packages():
        if (folder / "adaptive_ppm_native").is_dir() and str(folder) not in sys.path:
            sys.path.append(str(folder))


def import_native():
    """The adaptive_ppm_native module, or NativeModuleMissing telling the user how to install it."""
    try:
        import adaptive_ppm_native
        return adaptive_ppm_native
    except ImportError:
        pass
    add_fallback_paths()
    try:
        import adaptive_ppm_native
        return adaptive_ppm_native
    except ImportError as error:
        raise NativeModuleMissing(
            "The Adaptive PPM native engine (adaptive_ppm_native) is not available in this Blender's "
            f"Python {sys.version_info.major}.{sys.version_info.minor}: install the extension zip, or set "
            f"ADAPTIVE_PPM_SITE_PACKAGES to a site-packages folder that has it ({error})") from error
