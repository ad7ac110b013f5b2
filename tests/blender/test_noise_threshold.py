"""If this fails, Noise Threshold does not stop the render where it should: at the first pass whose
estimated relative error is at or below it, never before the estimate exists, and still capped by
Passes and the Time Limit; or the Error pass is missing from the EXR, or holds something that is not
an error. The error sequence and the clock are played by a script (scripted_engine) where the test
is about the loop's decision; the last tests use the engine's own estimate."""
import numpy as np

from adaptive_ppm_addon import engine
from adaptive_ppm_addon.noise_threshold import ErrorTrend
from conftest import build, render_exr, scenes
from scripted_engine import Script, scripted_engine  # noqa: F401 (fixture)
from test_stop_conditions import QuarterSecondPasses


class ErrorSequence(QuarterSecondPasses):
    """After pass n the estimate is errors[n - 1] (then the last one again), estimated from pass
    `first_estimated` on; each pass takes 0.25 s of the loop's clock."""

    def __init__(self, errors, first_estimated=1):
        self.errors, self.first_estimated = errors, first_estimated

    def error(self, render_loop, renderer):
        n = renderer.passes
        return {"relative": self.errors[min(n, len(self.errors)) - 1], "estimated": n >= self.first_estimated}


def _render(tmp_path, set_script, script, **settings):
    scene = build(scenes.cornell_box(), 16, 16, photons_per_pass=2000, threads=0, **settings)
    set_script(scene, script)
    parts = render_exr(scene, tmp_path / "threshold.exr", multilayer=True)
    return dict(engine.last_render_stats), parts


ERRORS = [0.9, 0.5, 0.3, 0.2, 0.12, 0.1000001, 0.09, 0.05]


def test_stops_at_the_first_pass_at_or_below_the_threshold(empty_file, tmp_path, scripted_engine):
    stats, _ = _render(tmp_path, scripted_engine, ErrorSequence(ERRORS), noise_threshold=0.1, passes=0)
    assert stats["stop_reason"] == "noise_threshold" and stats["passes"] == 7
    assert [e for _, _, e in stats["error_history"]] == ERRORS[:7]


def test_an_error_before_the_estimate_exists_does_not_stop_it(empty_file, tmp_path, scripted_engine):
    # 0 until pass 3 is "not estimated yet" (as the engine's first pass is): ignored, not a stop.
    stats, _ = _render(tmp_path, scripted_engine, ErrorSequence([0.0, 0.0, 0.5, 0.5, 0.01], first_estimated=3),
                       noise_threshold=0.1, passes=0)
    assert stats["stop_reason"] == "noise_threshold" and stats["passes"] == 5
    assert [n for n, _, _ in stats["error_history"]] == [3, 4, 5]


def test_passes_cap_a_threshold_not_reached(empty_file, tmp_path, scripted_engine):
    stats, _ = _render(tmp_path, scripted_engine, ErrorSequence([0.5]), noise_threshold=0.1, passes=5)
    assert stats["stop_reason"] == "passes" and stats["passes"] == 5


def test_the_time_limit_caps_a_threshold_not_reached(empty_file, tmp_path, scripted_engine):
    # 0.25 s a pass: the 1 s limit is reached as pass 4 ends.
    stats, _ = _render(tmp_path, scripted_engine, ErrorSequence([0.5]), noise_threshold=0.1, passes=0,
                       time_limit=1.0)
    assert stats["stop_reason"] == "time_limit" and stats["passes"] == 4


def test_the_prediction_follows_the_trend():
    # An error falling as 1/sqrt(n): 0.1 at pass 100. The passes to go come from the errors alone, whatever
    # the pace the trend was given (2 and 1 units a pass); the time to go is those passes at the recorded pace
    # (ErrorTrend.seconds_to_threshold), which no assertion here reads.
    trend, faster = ErrorTrend(0.1), ErrorTrend(0.1)
    for n in range(8, 33):
        trend.record(n, 2.0 * n, {"relative": 1 / np.sqrt(n), "estimated": True})
        faster.record(n, 1.0 * n, {"relative": 1 / np.sqrt(n), "estimated": True})
    assert abs(trend.passes_to_threshold() - 100) < 1e-6
    assert abs(trend.passes_to_go() - 68) < 1e-6 and abs(faster.passes_to_go() - 68) < 1e-6
    assert abs(trend.fraction_done() - np.log(np.sqrt(32 / 8)) / np.log(np.sqrt(100 / 8))) < 1e-12
    flat = ErrorTrend(0.1)
    for n in range(8, 16):
        flat.record(n, float(n), {"relative": 0.5, "estimated": True})
    assert flat.passes_to_threshold() is None, "an error that does not fall predicts nothing"
    assert flat.passes_to_go() is None


def test_the_engines_estimate_stops_the_render_by_itself(empty_file, tmp_path, scripted_engine):
    stats, parts = _render(tmp_path, scripted_engine, Script(), noise_threshold=0.25, passes=200)
    history = stats["error_history"]
    assert stats["stop_reason"] == "noise_threshold", history[-3:]
    assert history[-1][0] == stats["passes"] and history[-1][2] <= 0.25
    assert all(e > 0.25 for _, _, e in history[:-1]), "it stops at the first pass at or below the threshold"
    assert history[0][0] == 2, "the estimate exists from the second pass"


def test_the_error_pass_is_in_the_exr_finite_and_non_negative(empty_file, tmp_path, scripted_engine):
    import bpy
    scene = build(scenes.cornell_box(), 16, 16, photons_per_pass=2000, threads=0, passes=12)
    bpy.context.view_layer.adaptive_ppm.use_pass_error = True
    scripted_engine(scene, Script())
    parts = render_exr(scene, tmp_path / "error.exr", multilayer=True)
    layer = bpy.context.view_layer.name
    channels = parts[f"{layer}.Error"]
    assert list(channels) == [f"{layer}.Error.X"], list(channels)
    error = channels[f"{layer}.Error.X"]
    assert error.shape == (16, 16) and np.isfinite(error).all() and (error >= 0).all()
    combined = parts[f"{layer}.Combined"]
    luminance = (0.2126 * combined[f"{layer}.Combined.R"] + 0.7152 * combined[f"{layer}.Combined.G"]
                 + 0.0722 * combined[f"{layer}.Combined.B"])
    lit = luminance > 0
    assert (error[lit] > 0).mean() > 0.9, "a lit pixel's estimate of 12 passes is not exactly 0"
