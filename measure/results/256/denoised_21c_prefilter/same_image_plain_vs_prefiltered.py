import sys
sys.path.insert(0, "/work/main")
import numpy as np
import bpy  # noqa
from measure.denoised import _layers, regions_of
from measure import metrics, reference
from measure.imageio import read_exr
import importlib.util
from adaptive_ppm_addon import oidn as _plain_oidn  # noqa: F401 (the package, for the prefiltered module's imports)
# The prefiltered denoise of a661d0e (reverted): its oidn.py, saved beside this script's output.
_spec = importlib.util.spec_from_file_location("adaptive_ppm_addon.oidn_prefiltered", sys.argv[1])
oidn = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(oidn)
import ctypes
lib = oidn._load()
def plain(color, albedo, normal):
    h, w = color.shape[:2]
    out = np.zeros(color.shape, np.float32)
    dev = lib.oidnNewDevice(0); lib.oidnCommitDevice(dev)
    f = lib.oidnNewFilter(dev, b"RT")
    for nm, im in (("color", color), ("albedo", albedo), ("normal", normal), ("output", out)):
        lib.oidnSetSharedFilterImage(f, nm.encode(), im.ctypes.data, 3, w, h, 0, 0, 0)
    lib.oidnSetFilterBool(f, b"hdr", True)
    lib.oidnCommitFilter(f); lib.oidnExecuteFilter(f); lib.oidnReleaseFilter(f); lib.oidnReleaseDevice(dev)
    return out
d = "/work/out/denoised_prefilter"
for name in ("default_diffuse", "many_lights", "hdri", "cornell_box_diffuse"):
    p = _layers(f"{d}/{name}_5s_ours.exr")
    import OpenImageIO as oiio
    inp = oiio.ImageInput.open(f"{d}/{name}_5s_ours.exr"); i = 0
    while inp.seek_subimage(i, 0):
        sp = inp.spec()
        if "Normal" in (sp.get_string_attribute("name") or ""):
            px = inp.read_image(i, 0, 0, sp.nchannels, oiio.FLOAT).reshape(sp.height, sp.width, -1)
            ch = {c.split(".")[-1]: px[..., k] for k, c in enumerate(sp.channelnames)}
            p["Denoising Normal"] = np.stack([ch[c] for c in "XYZ"], -1)
        i += 1
    raw = np.ascontiguousarray(p["Noisy Image"], np.float32)
    al = np.ascontiguousarray(p["Denoising Albedo"], np.float32); no = np.ascontiguousarray(p["Denoising Normal"], np.float32)
    if name in ("cornell_box_diffuse",):
        ref, var, _ = reference.best(name, reference.REFERENCE_DIR / "256")
        from measure import masks as masks_mod, catalog
        regions = {"non-light": masks_mod.compute(catalog.scene(name), 256, 256).all}
    else:
        refs = [read_exr(f"{d}/{name}_reference_256_2048spp_seed{s}.exr")[..., :3].astype(np.float64) for s in (0, 1)]
        ref = (refs[0] + refs[1]) / 2; var = metrics.pair_noise_variance(*refs)
        regions = regions_of(name, None, ref)
    a = plain(raw, al, no).astype(np.float64); b = oidn.denoise(raw, al, no).astype(np.float64)
    for region, m in regions.items():
        print(name, region, "raw %.4g" % metrics.rmse_net(raw.astype(np.float64), ref, var, m), "plain %.4g" % metrics.rmse_net(a, ref, var, m), "prefiltered %.4g" % metrics.rmse_net(b, ref, var, m))
