"""If this fails, pressing Esc does not stop a long pass within a second, or the render
loses the image of the passes finished before Esc."""
import time

import bpy
import numpy as np
import pytest

from adaptive_ppm_addon import engine
from conftest import build, render_exr, rgba, scenes


class EscAfterFirstImage(engine.RenderLoop, bpy.types.RenderEngine):
    """The real engine (its render loop, registered under another id), told that the user pressed Esc `esc_delay` seconds after the first
    pass finished (or after the render started, when esc_before_first_image), through
    is_cancelled(), the engine's only question to Blender's test_break()."""
    bl_idname = 'ADAPTIVE_PPM_ESC_TEST'
    bl_label = "Adaptive PPM (Esc test)"
    bl_use_shading_nodes_custom = False
    esc_delay = 0.3
    esc_before_first_image = False
    started = first_pass = esc_pressed = None

    def render(self, depsgraph):
        EscAfterFirstImage.started = time.perf_counter()
        super().render(depsgraph)

    def is_cancelled(self):
        now = time.perf_counter()
        if EscAfterFirstImage.first_pass is None and self.renderer is not None and self.renderer.passes >= 1:
            EscAfterFirstImage.first_pass = now
        reference = self.started if self.esc_before_first_image else self.first_pass
        if reference is None or now - reference < self.esc_delay:
            return False
        if EscAfterFirstImage.esc_pressed is None:
            EscAfterFirstImage.esc_pressed = now
        return True


@pytest.fixture
def esc_engine():
    bpy.utils.register_class(EscAfterFirstImage)
    EscAfterFirstImage.started = EscAfterFirstImage.first_pass = EscAfterFirstImage.esc_pressed = None
    yield EscAfterFirstImage
    bpy.utils.unregister_class(EscAfterFirstImage)


def _long_pass_scene():
    # About 3 s per pass on the 2-core test machine: Esc lands early in pass 2.
    scene = build(scenes.cornell_box(), 32, 32, passes=5, photons_per_pass=1_000_000, threads=0)
    scene.render.engine = EscAfterFirstImage.bl_idname
    return scene


def test_esc_during_a_long_pass_stops_within_a_second_and_keeps_the_image(empty_file, esc_engine, tmp_path):
    scene = _long_pass_scene()
    image = rgba(render_exr(scene, tmp_path / "cancelled.exr"))
    finished = time.perf_counter()
    stats = dict(engine.last_render_stats)
    assert esc_engine.esc_pressed is not None, "Esc was never polled"
    assert stats["cancelled"]
    assert finished - esc_engine.esc_pressed < 1.0, "the render must end within a second of Esc"
    assert stats["passes"] == 1, "the pass running at Esc is dropped, the finished one kept"
    assert (image[..., :3].sum(axis=-1) > 0).mean() > 0.9, "the image of the finished pass is kept"


def test_esc_during_the_first_pass_stops_within_a_second(empty_file, esc_engine, tmp_path):
    esc_engine.esc_before_first_image = True
    try:
        scene = _long_pass_scene()
        render_exr(scene, tmp_path / "cancelled_early.exr")
    finally:
        esc_engine.esc_before_first_image = False
    assert esc_engine.esc_pressed is not None
    assert time.perf_counter() - esc_engine.esc_pressed < 1.0
    assert engine.last_render_stats["passes"] == 0 and engine.last_render_stats["cancelled"]
