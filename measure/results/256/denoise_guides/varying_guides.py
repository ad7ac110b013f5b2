import shutil, sys
from pathlib import Path
import bpy  # noqa
sys.path.insert(0, "/work/main")
from adaptive_ppm_addon import denoising
from measure import denoised
n = int(sys.argv[1]); scene = sys.argv[2]; src = Path(sys.argv[3]); out = Path(f"/work/out/vary{n}_{scene}"); out.mkdir(exist_ok=True)
for f in src.glob(f"{scene}*"):
    if "cycles" in f.name or "reference" in f.name:
        shutil.copy(f, out / f.name)
denoising.VARYING_FEATURE_SAMPLES = n
denoised.main(["--scenes", scene, "--seconds", *sys.argv[4:], "--out", str(out), "--skip-cycles"])
