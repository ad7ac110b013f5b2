"""If this fails, a render does not stop where the user said: after the pass count, at the time
limit, or at whichever of the two comes first; or a first pass longer than the time limit runs
to its end instead of ending at the limit with an image.
Time is the render loop's clock, scripted here in passes (scripted_engine): the tests assert
passes and the stop decision, never seconds."""
import numpy as np

from adaptive_ppm_addon import engine
from conftest import build, render_exr, rgba, scenes
from scripted_engine import ENDLESS_PASS, PHOTON_BATCH, Script, scripted_engine  # noqa: F401 (fixture)


class QuarterSecondPasses(Script):
    """Each finished pass takes 0.25 s of the loop's clock."""

    def seconds(self, render_loop):
        return 0.25 * render_loop.renderer.passes


class TimeUpInPass(Script):
    """The clock reads 0 until pass `number` runs, then 10 s: the limit arrives in that pass.
    Passes before it are ended early by finish_pass() (kept), so that they are short.
    A safety net, not a threshold: if the render ignores the limit, Esc after GIVE_UP polls
    (20 s) makes the test fail on `cancelled` instead of running the endless pass."""
    GIVE_UP = 400

    def __init__(self, number):
        self.number = number
        self.up = False
        self.polls_after_limit = 0  # Esc polls during the pass the limit arrives in

    def esc(self, render_loop):
        if 0 < render_loop.running_pass < self.number:
            render_loop.renderer.finish_pass()
        if render_loop.running_pass >= self.number:
            self.polls_after_limit += 1
        return self.polls_after_limit > self.GIVE_UP

    def seconds(self, render_loop):
        self.up = self.up or render_loop.running_pass >= self.number
        return 10.0 if self.up else 0.0


def _render(tmp_path, set_script, script, photons_per_pass=20000, **settings):
    scene = build(scenes.cornell_box(), 24, 24, photons_per_pass=photons_per_pass, threads=0, **settings)
    set_script(scene, script)
    image = rgba(render_exr(scene, tmp_path / "stop.exr"))
    return dict(engine.last_render_stats), image


def test_pass_count_alone(empty_file, tmp_path, scripted_engine):
    stats, _ = _render(tmp_path, scripted_engine, QuarterSecondPasses(), passes=3, time_limit=0.0)
    assert stats["passes"] == 3 and stats["stop_reason"] == "passes"


def test_time_limit_alone(empty_file, tmp_path, scripted_engine):
    # 0.25 s per pass, limit 1 s: the limit is reached when pass 4 ends.
    stats, _ = _render(tmp_path, scripted_engine, QuarterSecondPasses(), passes=0, time_limit=1.0)
    assert stats["passes"] == 4 and stats["stop_reason"] == "time_limit"
    assert not stats["cancelled"] and stats["discarded_pass"] == 0


def test_whichever_comes_first(empty_file, tmp_path, scripted_engine):
    stats, _ = _render(tmp_path, scripted_engine, QuarterSecondPasses(), passes=2, time_limit=60.0)
    assert stats["passes"] == 2 and stats["stop_reason"] == "passes"
    stats, _ = _render(tmp_path, scripted_engine, QuarterSecondPasses(), passes=100000, time_limit=1.0)
    assert stats["passes"] == 4 and stats["stop_reason"] == "time_limit"


def test_time_limit_during_the_first_pass_ends_it_early_with_an_image(empty_file, tmp_path, scripted_engine):
    # A first pass of a billion photons against a 1 s limit: it ends at a photon batch after the
    # limit and is kept (a render must have an image), instead of running for minutes.
    stats, image = _render(tmp_path, scripted_engine, TimeUpInPass(1), photons_per_pass=ENDLESS_PASS,
                           passes=0, time_limit=1.0)
    assert stats["passes"] == 1 and stats["stop_reason"] == "time_limit" and not stats["cancelled"]
    assert stats["discarded_pass"] == 0
    emitted = stats["photons_emitted"]
    assert 0 < emitted < ENDLESS_PASS and emitted % PHOTON_BATCH == 0, "ended early, at a batch boundary"
    assert (image[..., :3].sum(axis=-1) > 0).mean() > 0.9, "the image of the pass ended early"
    assert np.isfinite(image).all()


def test_time_limit_during_a_later_pass_drops_that_pass(empty_file, tmp_path, scripted_engine):
    # Once an image exists, the pass running at the limit is cancelled and discarded.
    stats, image = _render(tmp_path, scripted_engine, TimeUpInPass(2), photons_per_pass=ENDLESS_PASS,
                           passes=0, time_limit=1.0)
    assert stats["passes"] == 1 and stats["discarded_pass"] == 2
    assert stats["stop_reason"] == "time_limit" and not stats["cancelled"]
    assert (image[..., :3].sum(axis=-1) > 0).mean() > 0.9, "the image of the finished pass"
