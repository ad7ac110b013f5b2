"""`python -m adaptive_ppm_addon render [scene.blend] -o out.exr [options]`, with the bpy module."""
import sys

from .headless import run_module

sys.exit(run_module())
