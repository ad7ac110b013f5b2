"""`python -m adaptive_ppm_addon render [scene.blend] -o out.exr [options]`, with the bpy module;
`python -m adaptive_ppm_addon farm scene.blend --frames A-B -o out/frame_####.exr [options]` on Dask (cli/farm.py)."""
import sys

from .cli.commands import run_module

sys.exit(run_module())
