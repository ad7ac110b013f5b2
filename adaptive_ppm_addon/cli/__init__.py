"""The command line of Adaptive PPM, apart from the add-on it drives: `render` (headless.py, also
run by `blender -b -P adaptive_ppm_addon/headless.py`), `farm` (farm.py) and the split still
(still_merge.py); output names and files (output_files.py); and the registered copy of the add-on
they render with (registered_addon.py). Nothing in the add-on imports this package."""
