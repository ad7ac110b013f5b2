"""Measurements of the speed/accuracy trade of adaptive PPM (issue 4).

Entry point: `.venv/bin/python -m measure.trade` (see its --help). Scenes come
from adaptive_ppm_native.scenes; references, masks, metrics, the sweep and the
plots each have their own module here.
"""
