"""Mean of each leaves image over the mean of its reference (the two 1024-spp Cycles seeds), for the run now
(out/leaves) and the run before (out/leaves_before): `PYTHONPATH=. .venv/bin/python measure/results/cutouts_22/mean_brightness.py`."""
import numpy as np

from measure.imageio import read_exr

for folder in ("out/leaves", "out/leaves_before"):
    for mode in ("direct", "full"):
        reference = np.mean([read_exr(f"out/leaves/leaves_{mode}_reference_1024spp_seed{s}.exr")[..., :3]
                             for s in (0, 1)], axis=0)
        for who in ("ours", "cycles"):
            image = read_exr(f"{folder}/leaves_{mode}_{who}.exr")[..., :3]
            print(f"{folder} {mode} {who}: mean / reference mean {image.mean() / reference.mean():.3f}")
