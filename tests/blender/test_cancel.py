"""If this fails, pressing Esc does not stop a running pass, or the render loses the image of
the passes finished before Esc.
The passes are a billion photons each (scripted_engine.ENDLESS_PASS): minutes on any machine, so
a pass is still running, by construction, when the script presses Esc; the first pass of the
first test is made short with finish_pass(). No assertion here is on seconds: had Esc not
cancelled the running pass, it would have run to its end and counted."""
from adaptive_ppm_addon import engine
from conftest import build, render_exr, rgba, scenes
from scripted_engine import ENDLESS_PASS, PHOTON_BATCH, Script, scripted_engine  # noqa: F401 (fixture)


class EscInPass(Script):
    """Esc while pass `number` runs (the render loop asks is_cancelled() only between passes and,
    while the pass's worker thread runs, every CANCEL_POLL_SECONDS). Passes before it are ended
    early with finish_pass() and kept."""

    def __init__(self, number):
        self.number = number
        self.pressed_in_pass = None  # the pass running when Esc was first seen

    def esc(self, render_loop):
        running = render_loop.running_pass
        if 0 < running < self.number:
            render_loop.renderer.finish_pass()
        if running == self.number and self.pressed_in_pass is None:
            self.pressed_in_pass = running
        return self.pressed_in_pass is not None


def _render(tmp_path, set_script, script):
    scene = build(scenes.cornell_box(), 32, 32, passes=5, photons_per_pass=ENDLESS_PASS, threads=0)
    set_script(scene, script)
    image = rgba(render_exr(scene, tmp_path / "cancelled.exr"))
    return dict(engine.last_render_stats), image


def test_esc_during_a_running_pass_discards_it_and_keeps_the_image(empty_file, scripted_engine, tmp_path):
    script = EscInPass(2)
    stats, image = _render(tmp_path, scripted_engine, script)
    assert script.pressed_in_pass == 2, "Esc came while pass 2 ran"
    assert stats["cancelled"] and stats["stop_reason"] == "cancelled"
    assert stats["discarded_pass"] == 2, "cancel() reached the running pass 2, which was discarded"
    assert stats["passes"] == 1, "the finished pass is kept"
    emitted = stats["photons_emitted"]
    assert 0 < emitted < ENDLESS_PASS and emitted % PHOTON_BATCH == 0, "only pass 1's photons count"
    assert (image[..., :3].sum(axis=-1) > 0).mean() > 0.9, "the image of the finished pass is kept"
    assert stats["refresh_passes"][-1] == 1, "the final image, after Esc, is that of pass 1"


def test_esc_during_the_first_pass_ends_the_render_without_passes(empty_file, scripted_engine, tmp_path):
    script = EscInPass(1)
    stats, image = _render(tmp_path, scripted_engine, script)
    assert script.pressed_in_pass == 1
    assert stats["cancelled"] and stats["discarded_pass"] == 1
    assert stats["passes"] == 0 and stats["photons_emitted"] == 0
    assert (image == 0).all(), "no pass finished: the result is empty, not a partial pass"


def test_esc_with_denoise_on_keeps_the_raw_image_and_does_not_denoise(empty_file, scripted_engine, tmp_path):
    # Esc asks to stop: the guides' camera paths and the filter (seconds at 4K, uninterruptible) are skipped.
    scene = build(scenes.cornell_box(), 32, 32, passes=5, photons_per_pass=ENDLESS_PASS, threads=0,
                  use_denoising=True)
    script = scripted_engine(scene, EscInPass(2))
    image = rgba(render_exr(scene, tmp_path / "cancelled.exr"))
    stats = dict(engine.last_render_stats)
    assert script.pressed_in_pass == 2 and stats["cancelled"] and stats["passes"] == 1
    assert stats["denoised"] is False and "stopped" in stats["denoise_message"]
    assert stats["denoise_guides_traced"] is False
    assert (image[..., :3].sum(axis=-1) > 0).mean() > 0.9, "the raw image of the finished pass is kept"


class EscOnceTheLastPassIsKept(Script):
    """Esc that a pass's worker had not stopped: it came during the sweep of a pass of one photon batch,
    which runs to its end and is kept (docs/engine-state.md). Blender's test_break then stays true."""

    def esc(self, render_loop):
        return render_loop.renderer is not None and render_loop.renderer.passes >= 2


def test_esc_during_the_sweep_of_the_last_pass_keeps_it_and_ends_the_render_as_cancelled(empty_file, scripted_engine,
                                                                                        tmp_path):
    # The pass reaches the pass count, but Esc was pressed: the render ends cancelled, and so without
    # the denoiser (seconds at 4K, which Esc asked not to wait for).
    scene = build(scenes.cornell_box(), 32, 32, passes=2, photons_per_pass=1000, threads=0, use_denoising=True)
    scripted_engine(scene, EscOnceTheLastPassIsKept())
    image = rgba(render_exr(scene, tmp_path / "kept.exr"))
    stats = dict(engine.last_render_stats)
    assert stats["cancelled"] and stats["stop_reason"] == "cancelled" and stats["discarded_pass"] == 0
    assert stats["passes"] == 2, "the pass whose sweep had begun is kept"
    assert stats["denoised"] is False and "stopped" in stats["denoise_message"]
    assert (image[..., :3].sum(axis=-1) > 0).mean() > 0.9
