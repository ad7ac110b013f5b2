"""The real render loop (engine.RenderLoop) registered under a test id, with the user and the
clock played by the test: the loop asks the outside world only is_cancelled() (Esc, Blender's
test_break) and clock() (seconds), and a Script answers both. So the tests decide when Esc
lands and when time is up in terms of passes, never of the machine's speed. A Script can also
play the image's error estimate (image_error()), to put Noise Threshold's stop where a test wants it."""
import bpy
import pytest

from adaptive_ppm_addon import engine

# A pass of this many photons runs for minutes on any machine: it is still running, by
# construction, when the script presses Esc or the time limit arrives.
ENDLESS_PASS = 1_000_000_000
# Photons of one batch (renderer.cpp kPhotonBatch): finish_pass() ends a pass at a batch boundary.
PHOTON_BATCH = 1 << 18


class Script:
    """No Esc, and no time passes, and the engine's own error estimate. Tests override esc(), seconds()
    and error()."""

    def esc(self, render_loop):
        return False

    def seconds(self, render_loop):
        return 0.0

    def error(self, render_loop, renderer):
        """The image's error after renderer.passes passes, as Renderer.error_estimate() says it (None: ask
        the engine)."""
        return None


class ScriptedEngine(engine.RenderLoop, bpy.types.RenderEngine):
    bl_idname = 'ADAPTIVE_PPM_SCRIPTED_TEST'
    bl_label = "Adaptive PPM (scripted test)"
    bl_use_shading_nodes_custom = False
    script = Script()

    def is_cancelled(self):
        return ScriptedEngine.script.esc(self)

    def clock(self):
        return ScriptedEngine.script.seconds(self)

    def image_error(self, renderer):
        scripted = ScriptedEngine.script.error(self, renderer)
        return super().image_error(renderer) if scripted is None else scripted


@pytest.fixture
def scripted_engine():
    """Registers ScriptedEngine; set_script(scene, script) makes the scene render with it."""
    bpy.utils.register_class(ScriptedEngine)

    def set_script(scene, script):
        ScriptedEngine.script = script
        scene.render.engine = ScriptedEngine.bl_idname
        return script

    yield set_script
    ScriptedEngine.script = Script()
    bpy.utils.unregister_class(ScriptedEngine)
