"""A user's session in a real Blender window, run by test_window.py as
    blender --factory-startup --python window_session.py -- <checkout> <output folder> <step wait in start-ups>
under Xvfb. Steps are driven by bpy.app.timers so that Blender redraws between them:
enable the add-on from the checkout, pick Adaptive PPM, open every Properties tab the
engine touches (screenshot each), render with F12 in the render window and save the
Render Result. Writes <output folder>/session.json with what each step saw; Blender's
console (tracebacks included) is read by the test.

Waits are measured from this machine: the start-up (from the process's start to the first
timer call, the window drawn) is the unit, and a step that waits (for viewport passes, for
the F12 job) may wait STEP_WAIT_STARTUPS of it (given by the test), then fails naming itself. progress.json, written
after every step, tells the test which step runs and the start-up measured.
"""
import json
import os
import sys
import time
import traceback
from pathlib import Path

import bpy

arguments = sys.argv[sys.argv.index("--") + 1:]
CHECKOUT, OUTPUT = Path(arguments[0]), Path(arguments[1])
STEP_WAIT_STARTUPS = float(arguments[2])  # a waiting step may take this many start-ups (test_window.py)
STEP_PAUSE = 0.4  # seconds between steps: Blender redraws the window in between
VIEWPORT_PASSES = 3
# The second F12 render lasts this long; the render window is screenshot at these seconds into it
# (issue 22: the image must visibly update at least every 2 s of a render of 10 s or more).
TIMED_RENDER_SECONDS = 10.0
TIMED_SCREENSHOTS = (2.0, 8.0)

session = {"steps": [], "screenshots": [], "errors": [], "viewport": {}}


def properties_area():
    for area in bpy.context.window.screen.areas:
        if area.type == 'PROPERTIES':
            return area
    raise RuntimeError("the startup layout has no Properties editor")


def screenshot(name, window_index=0):
    path = OUTPUT / f"{len(session['screenshots']):02d}_{name}.png"
    window = bpy.context.window_manager.windows[window_index]
    with bpy.context.temp_override(window=window, screen=window.screen, area=window.screen.areas[0]):
        bpy.ops.screen.screenshot(filepath=str(path))
    session["screenshots"].append(path.name)


def show_tab(tab, active_object=None):
    """Make `active_object` active (its data decides the Data tab) and open `tab` in the Properties editor."""
    view_layer = bpy.context.view_layer
    if active_object is not None:
        for other in view_layer.objects:
            other.select_set(False)
        active_object.select_set(True)
        view_layer.objects.active = active_object
    area = properties_area()
    area.spaces.active.context = tab
    area.tag_redraw()


def enable_addon():
    sys.path.insert(0, str(CHECKOUT))
    import adaptive_ppm_addon
    adaptive_ppm_addon.register()
    scene = bpy.context.scene
    scene.render.engine = 'ADAPTIVE_PPM'
    scene.render.resolution_x, scene.render.resolution_y = 160, 120
    scene.render.resolution_percentage = 100
    scene.adaptive_ppm.passes = 4
    scene.adaptive_ppm.photons_per_pass = 20000
    # All light from photons: the startup cube is convex and alone, so with sampled direct light no
    # photon reaches what the camera sees (no light bounces back onto the cube) and the alpha rule,
    # beta, would change nothing in the image (measured: the same pixels).
    scene.adaptive_ppm.direct_light = 'PHOTONS'
    # The viewport stops after 3 passes: its images compare at equal pass counts.
    scene.adaptive_ppm.viewport_passes = VIEWPORT_PASSES
    # A spot light, so the Light tab shows the cone settings; the startup Light stays a point light.
    spot = bpy.data.objects.new("Spot", bpy.data.lights.new("Spot", 'SPOT'))
    scene.collection.objects.link(spot)
    spot.location = (0.0, -3.0, 4.0)


def tab_steps(tab, object_name=None, label=None):
    """Two steps: make the object active (the editor offers its tabs after a redraw), open the tab."""
    def select():
        show_tab('OBJECT' if object_name else tab, bpy.data.objects[object_name] if object_name else None)
        return None

    def open_tab():
        show_tab(tab)
        return label or tab.lower()
    return [select, open_tab]


def close_splash():
    """Reload the factory startup file: a file read closes the splash screen over the window."""
    bpy.ops.wm.read_homefile(use_factory_startup=True)
    return None


def maximize_properties():
    area = properties_area()
    window = bpy.context.window_manager.windows[0]
    with bpy.context.temp_override(window=window, screen=window.screen, area=area):
        bpy.ops.screen.screen_full_area()
    return None


def set_fixed_alpha():
    bpy.context.scene.adaptive_ppm.alpha_mode = 'FIXED'
    bpy.context.scene.adaptive_ppm.initial_radius_mode = 'WORLD'
    show_tab('RENDER')
    return "render_fixed_alpha"


def environment_world():
    """The world lit by an Environment Texture, as most users light a scene: a float image made here
    (the machine has no HDRI files), a sky gradient with a bright sun."""
    import numpy as np
    world = bpy.context.scene.world
    world.use_nodes = True
    tree = world.node_tree
    height, width = 32, 64
    elevation = ((np.arange(height) + 0.5) / height - 0.5) * np.pi
    pixels = np.zeros((height, width, 4), np.float32)
    pixels[..., :3] = np.where(elevation[:, None, None] > 0, (0.3, 0.45, 0.8), (0.1, 0.08, 0.06))
    pixels[22:24, 20:22, :3] = 200.0
    pixels[..., 3] = 1.0
    image = bpy.data.images.new("window sky", width, height, alpha=False, float_buffer=True)
    image.pixels.foreach_set(pixels.ravel())
    texture = tree.nodes.new('ShaderNodeTexEnvironment')
    texture.image = image
    background = next(n for n in tree.nodes if n.type == 'BACKGROUND')
    tree.links.new(texture.outputs["Color"], background.inputs["Color"])
    show_tab('WORLD')
    return "world_environment"


def sky_world():
    """A second world, a Nishita Sky Texture (3.4's), which the engine has Cycles bake (export/world_bake.py):
    in the World tab and the Rendered viewport. The first world's name is kept to go back to it."""
    import math
    scene = bpy.context.scene
    session["first_world"] = scene.world.name
    world = bpy.data.worlds.new("window sky texture")
    world.use_nodes = True
    tree = world.node_tree
    sky = tree.nodes.new('ShaderNodeTexSky')
    sky.sky_type, sky.sun_elevation = 'NISHITA', math.radians(25.0)
    background = next(n for n in tree.nodes if n.type == 'BACKGROUND')
    background.inputs["Strength"].default_value = 0.05
    tree.links.new(sky.outputs["Color"], background.inputs["Color"])
    scene.world = world
    show_tab('WORLD')
    view3d_area().tag_redraw()
    return "world_sky"


def first_world_again():
    from adaptive_ppm_addon.export import world_bake
    session["baked_worlds_after_sky"] = len(world_bake._bakes)  # kept only where a bake succeeded
    bpy.context.scene.world = bpy.data.worlds[session["first_world"]]
    view3d_area().tag_redraw()


def without_world_and_material():
    bpy.context.scene.world = None
    bpy.data.objects["Cube"].active_material = None  # the Cube is still the active object
    show_tab('WORLD')
    return "world_none"


def material_none():
    show_tab('MATERIAL')
    return "material_none"


def without_camera():
    bpy.context.scene.camera = None
    show_tab('RENDER')
    return "render_no_camera"


def restore_for_render():
    scene = bpy.context.scene
    scene.adaptive_ppm.alpha_mode = 'ADAPTIVE'
    scene.world = bpy.data.worlds[0]
    scene.camera = bpy.data.objects["Camera"]
    show_tab('RENDER')
    return "render_adaptive"


def view3d_area():
    return next(area for area in bpy.context.window.screen.areas if area.type == 'VIEW_3D')


def viewport_state(label):
    """What the Rendered viewport is doing now (its sessions, worker threads), and where it is."""
    import threading
    from adaptive_ppm_addon import viewport
    area = view3d_area()
    sessions = list(viewport.live_sessions)
    session["viewport"][label] = dict(
        area=(area.x, area.y, area.width, area.height),
        window_height=bpy.context.window.height,
        sessions=len(sessions),
        restarts=[s.restarts for s in sessions],
        passes=[s.worker.latest()[1] if s.worker else 0 for s in sessions],
        running=[bool(s.worker and s.worker.running) for s in sessions],
        errors=[s.error for s in sessions if s.error],
        workers=sum(t.name == "adaptive-ppm-viewport" for t in threading.enumerate()),
    )


def viewport_step(label, action):
    def step():
        action()
        return label
    return step


def set_shading(kind):
    view3d_area().spaces.active.shading.type = kind


AGAIN = object()       # a step's answer: run me again after the next pause


def process_seconds():
    """Seconds since this process started (Linux: /proc/self/stat's start time, in clock ticks since boot)."""
    with open("/proc/self/stat") as stat:
        started_ticks = int(stat.read().rsplit(")", 1)[1].split()[19])
    with open("/proc/uptime") as uptime:
        return float(uptime.read().split()[0]) - started_ticks / os.sysconf("SC_CLK_TCK")


class StepTooLong(Exception):
    pass


def wait_limit():
    return STEP_WAIT_STARTUPS * session["startup_seconds"]


def check_wait(waited, what):
    if waited > wait_limit():
        raise StepTooLong(f"{what}: still waiting after {waited:.1f} s ({STEP_WAIT_STARTUPS:g} x the start-up "
                          f"of {session['startup_seconds']:.1f} s)")


def record(label, until=lambda state: True):
    """Record the viewport's state as `label`, waiting (pause by pause) until `until(state)` holds,
    so that the steps follow the viewport's passes and restarts, not the clock."""
    started = []  # the clock at the step's first call

    def step():
        viewport_state(label)
        if not until(session["viewport"][label]):
            started[:] = started or [time.monotonic()]
            check_wait(time.monotonic() - started[0],
                       f"step {label!r} waiting for the viewport ({session['viewport'][label]})")
            return AGAIN
        return None
    step.__qualname__ = f"record {label!r}"  # named so in progress.json
    return step


def _first(state, key):
    return state[key][0] if state[key] else 0


def screenshot_step(name):
    return lambda: name


def move_cube():
    bpy.data.objects["Cube"].location.x += 1.5


def move_cube_back():
    bpy.data.objects["Cube"].location.x -= 1.5  # 0 + 1.5 - 1.5: exactly where it was


# A script's assignment to a property of the add-on tags no depsgraph update (measured, Blender 3.4:
# depsgraph_update_post sees nothing, while scene.render.resolution_x tags the scene), so view_update
# does not see it; the viewport takes the settings again when it draws (ViewportSession.draw_image).
# A stopped viewport draws only when asked: each edit asks for a redraw.
def change_beta():
    # Beta 1: alpha 1 / (1 + e^-1) = 0.73 where the gradient is not significant (nearly every pixel
    # after 3 passes), against Alpha Max 0.95 at the default 5.6 (1 / (1 + e^-5.6) = 0.996, clamped);
    # beta 3 would give 0.953, clamped to 0.95 too: the same image.
    bpy.context.scene.adaptive_ppm.beta = 1.0
    view3d_area().tag_redraw()


def change_a_final_render_setting():
    # F12 then renders until its estimated error is 0.1, at most 400 passes; the viewport reads
    # neither. (The window's F12 has beta 1 (change_beta), a slower alpha: measured 0.056 after 400
    # passes, against 0.05 in about 85 at the default beta in bpy 5.0.)
    bpy.context.scene.adaptive_ppm.noise_threshold = 0.1
    bpy.context.scene.adaptive_ppm.passes = 400
    bpy.context.scene.update_tag()  # through view_update as well as the draw
    view3d_area().tag_redraw()


def done_after(previous=None):
    """The viewport has restarted since state `previous` (if given) and stopped after its passes."""
    def until(state):
        restarted = previous is None or _first(state, "restarts") > _first(session["viewport"][previous], "restarts")
        return restarted and _first(state, "passes") == VIEWPORT_PASSES and not any(state["running"])
    return until


def denoise_on():
    """Render > Sampling > Denoise, View Layer > Denoising Data and Blender's data passes on for F12:
    Debian's 3.4 has no OpenImageDenoise, so its panel says so and the render says it once."""
    scene = bpy.context.scene
    scene.adaptive_ppm.use_denoising = True
    scene.view_layers[0].adaptive_ppm.use_pass_denoising_data = True
    # Blender's data passes and Cryptomatte's object layer too (issue 22), under 3.4's names.
    from adaptive_ppm_addon import blender_passes, cryptomatte
    for prop in blender_passes.PROPERTIES:
        setattr(scene.view_layers[0], prop, prop not in cryptomatte.PROPERTIES or prop == "use_pass_cryptomatte_object")
    show_tab('RENDER')
    return "render_denoise"


def start_render():
    bpy.ops.render.render('INVOKE_DEFAULT')  # F12: the render window, the engine in a job
    session["render_started"] = True
    return None


# Each step returns the name of the screenshot to take after the next redraw (or None).
STEPS = [
    close_splash,
    lambda: (enable_addon(), None)[1],
    maximize_properties,
    *tab_steps('RENDER'),
    set_fixed_alpha,
    restore_for_render,
    *tab_steps('OUTPUT'),
    *tab_steps('VIEW_LAYER'),
    *tab_steps('WORLD'),
    environment_world,  # kept for the viewport and F12 below
    *tab_steps('DATA', "Light", "light_point"),
    *tab_steps('DATA', "Spot", "light_spot"),
    *tab_steps('DATA', "Camera", "camera"),
    *tab_steps('MATERIAL', "Cube", "material"),
    *tab_steps('OBJECT', "Cube", "object"),  # its Ray Visibility panel
    without_world_and_material,
    material_none,
    without_camera,
    restore_for_render,
    maximize_properties,  # back to the layout
    viewport_step("viewport_solid", lambda: set_shading('SOLID')),
    viewport_step(None, lambda: set_shading('RENDERED')),
    record("rendered", until=lambda state: _first(state, "passes") >= 1),
    screenshot_step("viewport_rendered"),
    record("done", until=done_after()),
    screenshot_step("viewport_done"),
    viewport_step(None, change_a_final_render_setting),
    record("final_setting"),
    screenshot_step("viewport_final_setting"),
    viewport_step(None, move_cube),
    record("moved", until=done_after("done")),
    screenshot_step("viewport_moved"),
    viewport_step(None, move_cube_back),
    record("moved_back", until=done_after("moved")),
    screenshot_step("viewport_moved_back"),
    viewport_step(None, change_beta),
    record("beta", until=done_after("moved_back")),
    screenshot_step("viewport_beta"),
    sky_world,
    record("sky", until=done_after("beta")),
    screenshot_step("viewport_sky"),
    viewport_step(None, first_world_again),
    record("first_world", until=done_after("sky")),
    viewport_step(None, lambda: set_shading('SOLID')),
    record("left", until=lambda state: state["sessions"] == 0 and state["workers"] == 0),
    screenshot_step("viewport_left"),
    denoise_on,
    start_render,  # F12 opens its own render window
]


def record_render():
    """The first F12 render's Render Result (saved) and statistics."""
    render_result = bpy.data.images.get("Render Result")
    session["render_result"] = render_result is not None
    if render_result is not None:
        path = OUTPUT / "render_result.exr"
        scene = bpy.context.scene
        scene.render.image_settings.file_format = 'OPEN_EXR'
        scene.render.image_settings.color_depth = '32'
        render_result.save_render(str(path), scene=scene)
        session["render_result_file"] = path.name
    session["last_render_stats"] = render_stats()
    from adaptive_ppm_addon import engine
    session["export_warnings"] = [str(w) for w in engine.last_render_stats.get("export_warnings", [])]


def render_stats():
    sys.path.insert(0, str(CHECKOUT))
    from adaptive_ppm_addon import engine
    return {key: value for key, value in engine.last_render_stats.items()
            if isinstance(value, (int, float, str, bool)) or key == "refresh_passes"}


def start_timed_render():
    """F12 again, for TIMED_RENDER_SECONDS at 960x540 (where issue 22 measured one refresh in Blender 3.4 at
    1.4 s): no pass count, no noise threshold, no denoising."""
    render = bpy.context.scene.render
    render.resolution_x, render.resolution_y = 960, 540
    settings = bpy.context.scene.adaptive_ppm
    settings.passes, settings.noise_threshold, settings.time_limit = 0, 0.0, TIMED_RENDER_SECONDS
    settings.use_denoising = False
    # The sky world of the viewport step: F12 bakes it from its render thread (issue 21).
    bpy.context.scene.world = bpy.data.worlds["window sky texture"]
    bpy.ops.render.render('INVOKE_DEFAULT')


def finish():
    (OUTPUT / "session.json").write_text(json.dumps(session, indent=1))
    bpy.ops.wm.quit_blender()


def write_progress(index):
    name = step_name(STEPS[index]) if index < len(STEPS) else "the F12 renders"
    progress = {"step": f"step {index + 1} of {len(STEPS) + 1} ({name})", "startup_seconds": session["startup_seconds"]}
    (OUTPUT / "progress.json").write_text(json.dumps(progress))


def step_name(step):
    return getattr(step, "__qualname__", repr(step)).split(".<locals>")[0]


class Driver:
    def __init__(self):
        self.index = 0
        self.pending_screenshot = None
        self.render_started = None
        self.step_start = None
        self.timed_started = None   # monotonic time the timed F12 render was started
        self.timed_shots = list(TIMED_SCREENSHOTS)

    def __call__(self):
        try:
            if self.step_start is None:
                session["startup_seconds"] = process_seconds()
                session["step_seconds"] = []
                self.step_start = time.monotonic()
                write_progress(0)
            if self.pending_screenshot:
                screenshot(self.pending_screenshot)
                self.pending_screenshot = None
            if self.index < len(STEPS):
                step = STEPS[self.index]
                answer = step()
                if answer is AGAIN:
                    return STEP_PAUSE
                session["step_seconds"].append((step_name(step), time.monotonic() - self.step_start))
                self.step_start = time.monotonic()
                self.index += 1
                self.pending_screenshot = answer
                session["steps"].append(self.pending_screenshot or "step")
                write_progress(self.index)
                return STEP_PAUSE
            if self.timed_started is None:
                # Rendering: wait for the job, then screenshot the render window and start the timed render.
                if bpy.app.is_job_running('RENDER'):
                    self.render_started = self.render_started or time.monotonic()
                    check_wait(time.monotonic() - self.render_started, "the F12 render job")
                    return STEP_PAUSE
                session["step_seconds"].append(("the F12 render", time.monotonic() - self.step_start))
                session["render_finished"] = True
                session["windows"] = len(bpy.context.window_manager.windows)
                screenshot("render_window", window_index=-1)  # F12 opened its own window
                record_render()
                start_timed_render()
                self.timed_started = self.step_start = time.monotonic()
                write_progress(len(STEPS))
                return 0.05
            # The timed render: screenshots of its window at the given seconds, then finish.
            elapsed = time.monotonic() - self.timed_started
            if self.timed_shots and elapsed >= self.timed_shots[0]:
                second = self.timed_shots.pop(0)
                screenshot(f"render_{second:g}s", window_index=-1)
                session.setdefault("timed_screenshot_seconds", []).append(elapsed)
            if bpy.app.is_job_running('RENDER') or elapsed < 1.0:
                check_wait(max(elapsed - TIMED_RENDER_SECONDS, 0.0), "the timed F12 render job")
                return 0.05
            session["step_seconds"].append(("the timed F12 render", elapsed))
            session["timed_render_stats"] = render_stats()
            from adaptive_ppm_addon import engine
            session["timed_export_warnings"] = [str(w) for w in engine.last_render_stats.get("export_warnings", [])]
            finish()
        except Exception as error:
            session["errors"].append(str(error) if isinstance(error, StepTooLong) else traceback.format_exc())
            (OUTPUT / "session.json").write_text(json.dumps(session, indent=1))
            bpy.ops.wm.quit_blender()
        return None


bpy.app.timers.register(Driver(), first_interval=1.0, persistent=True)  # survives the file read
