"""Rendering for issue 22's agreement rule (measure/block_agreement.py: the image, in 8 x 8 pixel
blocks, agrees with Cycles' within 3% plus the noise in at least 95% of the blocks): seeds of both
engines, and the rule as an assertion."""
import numpy as np

from conftest import render_exr, rgba
from measure.block_agreement import SHARE, block_agreement
from measure.cycles import configure_reference_cycles


def render_ppm(scene, tmp_path, seeds, settings):
    images = []
    for seed in range(seeds):
        for name, value in dict(settings, seed=seed).items():
            setattr(scene.adaptive_ppm, name, value)
        images.append(rgba(render_exr(scene, tmp_path / f"ppm_{seed}.exr"))[..., :3].astype(np.float64))
    return np.array(images)


def render_cycles(scene, tmp_path, samples, bounces=16):
    engine_id = scene.render.engine
    images = []
    try:
        for seed in (1, 2):
            configure_reference_cycles(scene, samples, seed=seed, bounces=bounces)
            images.append(rgba(render_exr(scene, tmp_path / f"cycles_{seed}.exr"))[..., :3].astype(np.float64))
    finally:
        scene.render.engine = engine_id
    return np.array(images)


def assert_blocks_agree(ours, cycles, what=""):
    """ours (S, H, W, 3) seeds of Adaptive PPM, cycles (2, H, W, 3) two seeds of Cycles: issue 22's rule.
    Returns (share of blocks agreeing, the report line)."""
    share, report, noise = block_agreement(ours, cycles, what)
    print(report)
    assert share >= SHARE, report
    # The rule must be able to fail: the noise part stays well below the signal in most blocks.
    assert noise < 0.05, "too noisy to test anything: " + report
    return share, report
