"""If this fails, a render does not stop where the user said: after the pass count,
at the time limit, or at whichever of the two comes first."""
from adaptive_ppm_addon import engine
from conftest import build, render_exr, scenes


def _render(tmp_path, **settings):
    scene = build(scenes.cornell_box(), 24, 24, photons_per_pass=20000, threads=0, **settings)
    render_exr(scene, tmp_path / "stop.exr")
    return dict(engine.last_render_stats)


def test_pass_count_alone(empty_file, tmp_path):
    assert _render(tmp_path, passes=3, time_limit=0.0)["passes"] == 3


def test_time_limit_alone(empty_file, tmp_path):
    stats = _render(tmp_path, passes=0, time_limit=1.0)
    # Stops at the limit: a pass still running then is dropped (about 0.1 s per pass here).
    assert 1.0 <= stats["render_seconds"] < 1.5 and stats["passes"] >= 2


def test_whichever_comes_first(empty_file, tmp_path):
    assert _render(tmp_path, passes=2, time_limit=60.0)["passes"] == 2
    stats = _render(tmp_path, passes=100000, time_limit=0.5)
    assert stats["render_seconds"] < 1.0 and 0 < stats["passes"] < 100000
