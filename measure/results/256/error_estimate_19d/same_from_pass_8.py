"""The error estimate of this build against the build before it started at pass 4 (d06f0cb), on the
catalog's occluded plane and Cornell box with glass at 64x64: the image,
the error maps and Renderer.error_estimate() at passes 4, 8, 30 and 70, compared bitwise.
Run from the repository's root: .venv/bin/python measure/results/256/error_estimate_19d/same_from_pass_8.py
<site-packages of the old build> (it runs itself once per build, with PYTHONPATH for the old one)."""
import json
import subprocess
import sys

CHECKPOINTS = (4, 8, 30, 70)


def one_build():
    import hashlib
    import numpy as np
    from measure import catalog, engine
    import adaptive_ppm_native as ppm
    out = {}
    for name in ("occluded_plane", "cornell_box"):
        prepared = engine.Prepared(catalog.scene(name), 64, 64)
        r = ppm.Renderer(prepared.scene, prepared.camera, ppm.Settings(photons_per_pass=20000, threads=0, error_estimate=True))
        for n in range(1, max(CHECKPOINTS) + 1):
            r.run_pass()
            if n in CHECKPOINTS:
                digest = hashlib.sha1()
                image = np.empty((64, 64, 4), np.float32)
                r.image(image)
                digest.update(image.tobytes())
                for method in ("error", "error_variance", "bias", "bias_variance"):
                    m = np.empty((64, 64), np.float32)
                    getattr(r, method)(m)
                    digest.update(m.tobytes())
                out[f"{name} {n}"] = [digest.hexdigest(), r.error_estimate()]
    print(json.dumps(out))


if __name__ == "__main__":
    if len(sys.argv) == 2 and sys.argv[1] == "--one":
        one_build()
        sys.exit()
    old_site = sys.argv[1]
    import os
    runs = {}
    for label, env in (("this build", {"PYTHONPATH": os.getcwd()}),
                       ("the build before", {"PYTHONPATH": f"{old_site}:{os.getcwd()}"})):
        proc = subprocess.run([sys.executable, __file__, "--one"], capture_output=True, text=True,
                              env={**os.environ, **env}, cwd=os.getcwd())
        assert proc.returncode == 0, proc.stderr[-2000:]
        runs[label] = json.loads(proc.stdout.strip().splitlines()[-1])
    for key in runs["this build"]:
        a, b = runs["this build"][key], runs["the build before"][key]
        print(f"{key}: maps and image {'bitwise equal' if a[0] == b[0] else 'DIFFER'}; estimate "
              f"{'equal' if a[1] == b[1] else 'differs'}: this build estimated={a[1]['estimated']} "
              f"relative={a[1]['relative']:.6g}, the build before estimated={b[1]['estimated']} "
              f"relative={b[1]['relative']:.6g}")
