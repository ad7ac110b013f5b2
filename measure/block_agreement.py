"""Issue 22's agreement rule (also issue 21's goal) for what a scene's objects and flags do: the image, in 8 x 8 pixel blocks,
agrees with Cycles' within 3% plus the noise in at least 95% of the blocks.

Noise per block mean, the mean over seeds of each renderer:
- Adaptive PPM: neighbouring pixels share photons, so each block's spread is taken from its
  seeds' block means (S - 1 degrees of freedom).
- Cycles: pixels are independent, so each pixel's variance comes from two seeds' difference,
  d^2 / 2, averaged over the block's 64 pixels (64 degrees of freedom): the variance of the
  two-seed block mean is that over 2 * 64.
A block agrees when |ours - Cycles| <= 3% of Cycles + Z sqrt(var_ours + var_cycles). Z = 3 keeps a
block's false alarm near 0.3% for well-estimated noise; the ppm noise from few seeds is itself noisy,
which the 5% of blocks allowed to disagree absorbs. What the rule must catch (a cutout's rectangle,
a shadow that should not be there) moves whole regions by far more than 3%."""
import numpy as np

BLOCK = 8
RELATIVE = 0.03
Z = 3.0
SHARE = 0.95


def block_means(images, block=BLOCK):
    """(..., H/block, W/block, 3) means of (..., H, W, 3) images."""
    *lead, h, w, c = images.shape
    shaped = images[..., :h - h % block, :w - w % block, :].reshape(*lead, h // block, block, w // block, block, c)
    return shaped.mean(axis=(-4, -2))


def block_agreement(ours, cycles, what=""):
    """ours (S, H, W, 3) seeds of Adaptive PPM, cycles (2, H, W, 3) two seeds of Cycles: (share of the
    blocks agreeing, the report line, the median noise part of the tolerance relative to the brightest
    channel over the lit blocks: the rule can fail only where that is well below the signal)."""
    ours_blocks = block_means(ours)
    mean = ours_blocks.mean(axis=0)
    var_ours = ours_blocks.var(axis=0, ddof=1) / len(ours)
    reference = block_means(cycles).mean(axis=0)
    var_cycles = block_means((cycles[0] - cycles[1]) ** 2 / 2) / (2 * BLOCK * BLOCK)
    tolerance = RELATIVE * np.abs(reference) + Z * np.sqrt(var_ours + var_cycles)
    agree = np.all(np.abs(mean - reference) <= tolerance, axis=-1)
    share = float(agree.mean())
    worst = np.unravel_index(np.argmax(np.max(np.abs(mean - reference) - tolerance, axis=-1)), agree.shape)
    report = (f"{what}: {share:.1%} of {agree.size} blocks agree; worst block {worst}: ours {mean[worst].round(4)} "
              f"cycles {reference[worst].round(4)} tolerance {tolerance[worst].round(4)}")
    lit = reference.max(axis=-1) > 0.05 * reference.max()
    noise = (Z * np.sqrt(var_ours + var_cycles)).max(axis=-1)
    return share, report, float(np.median(noise[lit] / reference.max(axis=-1)[lit]))


def render_agreement(make_scene, size, seeds, passes, samples, directory, what=""):
    """block_agreement of a scene rendered in this process: `seeds` renders of ours (`passes` passes of 100,000
    photons, 8 bounces) against two Cycles seeds of `samples` samples, each from a fresh make_scene(); the
    images go through `directory`."""
    from adaptive_ppm_addon import engine
    from .cycles import configure_reference_cycles
    from .user_scenes import render, set_output
    ours, cycles = [], []
    for seed in range(seeds):
        scene = make_scene()
        set_output(scene, size, size, directory / "ours.exr")
        scene.render.engine = engine.ENGINE_ID
        s = scene.adaptive_ppm
        s.passes, s.photons_per_pass, s.seed, s.threads, s.max_bounces = passes, 100_000, seed, 0, 8
        ours.append(render(scene, directory / "ours.exr")[0])
    for seed in (1, 2):
        scene = make_scene()
        set_output(scene, size, size, directory / "cycles.exr")
        configure_reference_cycles(scene, samples, seed=seed, bounces=8)
        for obj in scene.objects:  # as our engine: lights are not seen by camera rays
            if obj.type == "LIGHT":
                obj.visible_camera = False
        cycles.append(render(scene, directory / "cycles.exr")[0])
    return block_agreement(np.array(ours), np.array(cycles), what)
