"""Shared set-up of the add-on tests: the real bpy 5.0 module, the real native engine,
the add-on registered once from this checkout, and EXR reading with OpenImageIO."""
import sys
from pathlib import Path

import bpy  # first: before anything that loads native libraries
import numpy as np
import OpenImageIO as oiio
import pytest

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import adaptive_ppm_addon  # noqa: E402
from adaptive_ppm_addon import builtin_scene, engine  # noqa: E402
from adaptive_ppm_native import scenes  # noqa: E402
from measure.program_scenes import output_only_material  # noqa: E402,F401

ENGINE_ID = engine.ENGINE_ID


def engine_registered():
    return bool(getattr(engine.AdaptivePPMRenderEngine, "is_registered", False))


@pytest.fixture(scope="session", autouse=True)
def registered_addon():
    if not engine_registered():
        adaptive_ppm_addon.register()
    yield adaptive_ppm_addon
    if engine_registered():
        adaptive_ppm_addon.unregister()


def _factory_file(use_empty):
    bpy.ops.wm.read_factory_settings(use_empty=use_empty)
    if not engine_registered():
        adaptive_ppm_addon.register()
    return bpy.context.scene


@pytest.fixture
def empty_file():
    """An empty Blender file (one empty scene), the add-on still registered."""
    return _factory_file(use_empty=True)


@pytest.fixture
def failing_world_bake(monkeypatch):
    """World bakes (export/world_bake.py) that fail for real: they get no time to run, and no bake is kept
    from before. Returns the message the failure gives."""
    from adaptive_ppm_addon.export import world_bake
    monkeypatch.setattr(world_bake, "BAKE_TIMEOUT_SECONDS", 1e-3)
    monkeypatch.setattr(world_bake, "_bakes", type(world_bake._bakes)())
    return "the bake took over 0.001 s"


@pytest.fixture
def startup_file():
    """Blender's factory startup file (cube, light, camera, grey world), the add-on still registered."""
    return _factory_file(use_empty=False)


def build(spec, width, height, **settings):
    """The SceneSpec as the current bpy scene, set to render with Adaptive PPM."""
    scene = builtin_scene.build_scene(spec, bpy.context.scene)
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    for name, value in settings.items():
        setattr(scene.adaptive_ppm, name, value)
    return scene


def set_exr_output(scene, path, multilayer=False):
    image_settings = scene.render.image_settings
    image_settings.media_type = 'MULTI_LAYER_IMAGE' if multilayer else 'IMAGE'
    image_settings.file_format = 'OPEN_EXR_MULTILAYER' if multilayer else 'OPEN_EXR'
    image_settings.color_depth = '32'
    scene.render.filepath = str(path)
    scene.render.use_file_extension = False


def render_exr(scene, path, multilayer=False):
    """Render the current frame through bpy.ops.render.render(write_still=True); returns the EXR parts."""
    path = Path(path)
    if path.exists():
        path.unlink()
    set_exr_output(scene, path, multilayer)
    bpy.ops.render.render(write_still=True, scene=scene.name)
    assert path.exists(), f"no image written to {path} (last render: {dict(engine.last_render_stats)})"
    return read_exr(path)


def with_export(render):
    """(render()'s result, the engine's ExportedScene of that render): the export is kept for the call."""
    engine.keep_last_export = True
    try:
        result = render()
        exported = engine.last_export
    finally:
        engine.keep_last_export = False
        engine.last_export = None
    assert exported is not None, engine.last_render_stats.get("error")
    return result, exported


def read_exr(path):
    """{part name: {channel name: (height, width) float32}} of every part of an EXR file
    (Blender 5 writes multilayer EXR as one part per pass)."""
    image = oiio.ImageInput.open(str(path))
    assert image is not None, oiio.geterror()
    parts = {}
    try:
        index = 0
        while image.seek_subimage(index, 0):
            spec = image.spec()
            pixels = image.read_image(index, 0, 0, spec.nchannels, oiio.FLOAT)
            pixels = pixels.reshape(spec.height, spec.width, spec.nchannels)
            name = spec.get_string_attribute("name") or f"part{index}"
            parts[name] = {channel: pixels[:, :, c].copy() for c, channel in enumerate(spec.channelnames)}
            index += 1
    finally:
        image.close()
    return parts


def rgba(parts):
    """(height, width, 4) RGBA of the combined image of a single-layer EXR."""
    (channels,) = parts.values()
    return np.stack([channels[c] for c in "RGBA"], axis=-1)


def image_xy(scene, world_point, image):
    """(column, row) of a world point in a rendered image (row 0 = top, as in EXR)."""
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector
    u, v, depth = world_to_camera_view(scene, scene.camera, Vector(world_point))
    assert depth > 0 and 0 < u < 1 and 0 < v < 1, f"{world_point} is not in view"
    height, width = image.shape[:2]
    return int(u * width), int((1.0 - v) * height)


def patch(scene, image, world_point, half):
    """Pixels (n, channels) of the square patch (2 half + 1 wide) around the image of a world point."""
    x, y = image_xy(scene, world_point, image)
    return image[y - half:y + half + 1, x - half:x + half + 1].reshape((2 * half + 1) ** 2, -1)


def compositor(scene, name):
    """An empty compositor node tree for the scene, as the Blender version makes one: (tree, the
    node whose first input is the composited image). Blender 5: a node group with a Group Output;
    before: the scene's node tree with a Composite node."""
    if hasattr(scene, "compositing_node_group"):
        tree = bpy.data.node_groups.new(name, "CompositorNodeTree")
        tree.interface.new_socket("Image", in_out='OUTPUT', socket_type='NodeSocketColor')
        scene.compositing_node_group = tree
        return tree, tree.nodes.new("NodeGroupOutput")
    scene.use_nodes = True
    tree = scene.node_tree
    tree.nodes.clear()
    return tree, tree.nodes.new("CompositorNodeComposite")
