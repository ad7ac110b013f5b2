"""If this fails, Gradient Scale 'PAPER' with Gradient Noise 0 is not the paper's rule (README: "the
paper's rule exactly"): the alpha by which each pixel's photon count and radius shrank in a pass is not

    alpha = 1 / (1 + exp(beta (s - mu))),  s = |grad L| / L,  mu = the 90th percentile of s,

clamped to [Alpha Min, Alpha Max], computed here from the render's own per-pixel passes, pixel by pixel
(mu that of the pass before: a pixel is updated as soon as its tile has gathered, before the last tile
gives this pass's own)."""
import numpy as np

from adaptive_ppm_addon import engine
from conftest import build, render_exr, scenes

PASSES = 4
EPS = 2.0 ** -24  # float32 rounding of a map value, relative (round to nearest)
BETA = 0.25       # 1/m: the paper's beta has the unit of 1/s (here s is in 1/m, s - mu spans a few 1/BETA)


def _maps(scene, tmp_path, passes):
    scene.adaptive_ppm.passes = passes
    parts = render_exr(scene, tmp_path / f"maps_{passes}.exr", multilayer=True)
    layer = scene.view_layers[0].name

    def channel(name):
        return parts[f"{layer}.{name}"][f"{layer}.{name}.X"].astype(np.float64)
    return dict(alpha=channel("Adaptive Alpha"), radius=channel("Radius"), s=channel("Relative Gradient"),
                count=channel("Photon Count"), mu=engine.last_render_stats["mu"])


def _percentile_90(values):
    """The engine's percentile (progressive_statistics.cpp): the value of rank ceil(0.9 n)."""
    ordered = np.sort(values)
    return ordered[max(int(np.ceil(0.9 * len(ordered))) - 1, 0)]


def test_paper_scale_without_the_noise_test_is_the_papers_formula(empty_file, tmp_path):
    scene = build(scenes.diffuse_variant(scenes.cornell_box(glass_sphere=False)), 24, 24,
                  photons_per_pass=3000, threads=1, seed=3, gradient_scale='PAPER', gradient_sigmas=0.0,
                  beta=BETA, alpha_min=0.001, alpha_max=0.999)
    for name in ("use_pass_alpha", "use_pass_radius", "use_pass_gradient", "use_pass_photon_count"):
        setattr(scene.view_layers[0].adaptive_ppm, name, True)
    # The same seed renders the same first passes: `before` is the state the last pass of `after` started from.
    before, after = _maps(scene, tmp_path, PASSES - 1), _maps(scene, tmp_path, PASSES)

    # mu over the pixels with photon energy (a photon count > 0: every material here has an albedo, so
    # a pixel has energy once it has photons), as the engine reports it (float32 of its double: the same
    # element, rounding keeps the order).
    s, count = after["s"], after["count"]
    assert _percentile_90(s[count > 0]) == np.float32(after["mu"]), (_percentile_90(s[count > 0]), after["mu"])
    mu = np.float32(before["mu"])  # the mu the last pass's alpha used
    expected = np.clip(1.0 / (1.0 + np.exp(BETA * (s - mu))), 0.001, 0.999)

    # The pixels the last pass updated (their count grew) and whose radius was set before it.
    updated = (after["count"] > before["count"]) & (before["radius"] > 0)
    assert updated.sum() > 0.5 * updated.size
    # The alpha each of them shrank by, from N' = N + alpha m and R'^2 = R^2 (N + alpha m) / (N + m):
    # m = N' R^2 / R'^2 - N, alpha = (N' - N) / m.
    n_before, n_after = before["count"][updated], after["count"][updated]
    ratio = (before["radius"][updated] / after["radius"][updated]) ** 2
    photons = n_after * ratio - n_before
    applied = (n_after - n_before) / photons
    # Error of the float32 maps: the sigmoid's slope is at most beta/4, s and mu off by EPS relative each;
    # the applied alpha's numerator off by EPS (N' + N), m by EPS (5 N' R^2/R'^2 + N) (the ratio of squared
    # radii 4 EPS); twice that for the rounding of the engine's own doubles.
    formula_error = BETA / 4 * EPS * (s[updated] + mu) + EPS
    applied_error = 2 * applied * (EPS * (n_after + n_before) / (n_after - n_before)
                                   + EPS * (5 * n_after * ratio + n_before) / photons)
    worst = np.abs(applied - expected[updated]) - (formula_error + applied_error)
    assert worst.max() <= 0, (f"pixel {worst.argmax()}: applied {applied[worst.argmax()]:.6f}, "
                              f"formula {expected[updated][worst.argmax()]:.6f}")
    assert np.all(np.abs(after["alpha"][updated] - expected[updated]) <= formula_error + EPS)
    # It can fail: the alphas spread over the sigmoid (neither clamp nor one value), and the rule of the
    # default scale, beta (s / mu - 1), would give others.
    assert np.ptp(applied) > 0.3 and 0.05 < np.mean(expected[updated] < 0.5) < 0.5, np.percentile(applied, [5, 50, 95])
    relative = 1.0 / (1.0 + np.exp(BETA * (s[updated] / mu - 1.0)))
    assert np.abs(relative - applied).max() > 0.1
