"""The final image denoised as Cycles does it, and the passes a compositor Denoise node reads.

Render > Sampling > Denoise (scene.adaptive_ppm.use_denoising) runs
OpenImageDenoise (oidn.py) on the final Combined image, guided by the
engine's Denoising Albedo and Denoising Normal (Renderer.denoising_features:
the first surface that is not mirror-like, through mirrors and glass, as
Cycles writes them). View Layer > Adaptive PPM Passes > Denoising Data
(use_pass_denoising_data) stores those two passes, and with Denoise on the
Noisy Image (the Combined before denoising), under Cycles' names, so that a
compositor set up for Cycles works unchanged. The passes rendered while the
render runs are never denoised: only the final image is.
"""
from __future__ import annotations

import numpy as np

from . import oidn

# Camera paths per pixel for the guides: their own, traced once at the end, 16
# everywhere (about the cost of 16 camera steps of a pass), and more where those
# disagree.
FEATURE_SAMPLES = 16
# Where those disagree (edges, glass), up to this many in all, and no more than the render's passes
# (as Cycles' guides have its samples: a render of few passes is noisier than 16-path guides; so a
# time-limited render's guides depend on how many passes it reached): the guides' noise is there
# only, and OIDN keeps it where it takes the guides as clean (Prefilter None, Accurate).
# Measured: docs/denoised.md, "The guides at edges".
VARYING_FEATURE_SAMPLES = 128

# (pass name, channels, channel ids, Blender pass type), as Cycles registers them.
NORMAL_PASS = ("Denoising Normal", 3, "XYZ", 'VECTOR')
ALBEDO_PASS = ("Denoising Albedo", 3, "RGB", 'COLOR')
NOISY_PASS = ("Noisy Image", 4, "RGBA", 'COLOR')


def data_passes(scene_settings, layer_settings):
    """The denoising passes this render adds to the view layer."""
    if not getattr(layer_settings, "use_pass_denoising_data", False):
        return []
    passes = [NORMAL_PASS, ALBEDO_PASS]
    if scene_settings.use_denoising:
        passes.append(NOISY_PASS)
    return passes


def memory_map_passes(scene_settings, layer_settings):
    """What the denoising of this render holds at its peak, in units of a map pass
    (render_memory.MAP_PASS_BYTES_PER_PIXEL, 8 bytes per pixel)."""
    if not (scene_settings.use_denoising or data_passes(scene_settings, layer_settings)):
        return 0
    units = 3  # the guides, 6 float32 channels
    units += sum(channels for _, channels, _, _ in data_passes(scene_settings, layer_settings)) // 2
    if scene_settings.use_denoising:
        # OIDN's RGB input copy and output, the denoised RGBA (5 units), and OIDN's own
        # scratch: measured 605 MiB more peak memory at 1024x1024, about 580 bytes a pixel.
        units += 5 + 73
        if scene_settings.denoising_prefilter == 'ACCURATE':
            units += 3  # the denoised guides (each guide's filter runs, and frees its scratch, first)
    return units


def features(renderer):
    """(albedo, normal) (height, width, 3) float32 each, rows bottom-up as Blender's passes."""
    shape = (renderer.height, renderer.width, 3)
    albedo, normal = np.zeros(shape, np.float32), np.zeros(shape, np.float32)
    varying = min(VARYING_FEATURE_SAMPLES, renderer.passes)  # passes <= FEATURE_SAMPLES: no extra paths
    renderer.denoising_features(albedo, normal, samples=FEATURE_SAMPLES, varying_samples=varying, bottom_up=True)
    return albedo, normal


def denoised(combined, albedo, normal, prefilter, threads=0):
    """The RGBA image (height, width, 4) with its colour denoised (the guides prefiltered as
    `prefilter`, oidn.PREFILTERS) and its alpha kept."""
    out = combined.copy()
    out[..., :3] = oidn.denoise(combined[..., :3], albedo, normal, threads=threads, prefilter=prefilter)
    # A premultiplied pixel of alpha 0 has no colour: the filter must not bleed any into it.
    out[combined[..., 3] <= 0, :3] = 0
    return out
