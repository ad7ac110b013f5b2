"""Worlds the engine does not evaluate itself (a Sky Texture, a Mix or Add of Backgrounds, gradients,
noise and any other node Cycles runs on the world) are baked: Cycles renders the world alone through an
equirectangular camera into an environment image, which the engine then projects and importance
samples like any Environment Texture.

The bake runs in a separate Blender (world_bake_job.py): a render cannot start another render in the
process that is rendering. It gets the world through a library file written for it. Bakes are kept
per world content (its fingerprint: every node's settings, socket values, links and images), so an
animation's frames and the viewport's redraws bake a world once until it changes.

Resolution and samples are a measured choice (docs/world.md): at 1024x512 a texel spans 0.35 degrees,
so a 0.545-degree sun disc keeps its power and direction but its edge is a texel wide; 16 samples per
texel, with the texels around a sun rendered again at 64 times that, leave a sky's power within 0.15% of
a bake of 8 times the samples (measure.world_bake).
"""
import contextlib
import os
import subprocess
import sys
import tempfile
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .image import ImagePixels
from .nodes import uses_nodes

BAKE_WIDTH, BAKE_HEIGHT, BAKE_SAMPLES = 1024, 512, 16
BAKE_TIMEOUT_SECONDS = 600
STOP_POLL_SECONDS = 0.1  # how often a running bake asks whether the render was cancelled
_JOB = Path(__file__).with_name("world_bake_job.py")
_KEPT_BAKES = 4
_bakes = OrderedDict()  # fingerprint -> BakedWorld, the most recent last


class BakeError(Exception):
    """The world could not be baked; the message says why."""


class BakeCancelled(BakeError):
    """The render was cancelled (Esc) while its world was being baked."""


_stop = threading.local()  # per thread: F12 renders in its own, the viewport in the main one


@contextlib.contextmanager
def stopped_by(should_stop):
    """Within it, a bake this thread runs ends with BakeCancelled as soon as should_stop() is true (the
    render's Esc), its Blender killed: a bake takes seconds."""
    previous = getattr(_stop, "check", None)
    _stop.check = should_stop
    try:
        yield
    finally:
        _stop.check = previous


@dataclass
class BakedWorld:
    pixels: ImagePixels   # linear RGB, an Environment Texture's equirectangular layout
    seconds: float        # what the bake took (0 when it was kept from before)


def bake_world(world, frame=1, width=BAKE_WIDTH, height=BAKE_HEIGHT, samples=BAKE_SAMPLES):
    """BakedWorld of a bpy World rendered by Cycles, its animation at `frame`; raises BakeError (for any
    failure: a bake that cannot run leaves the render to go on with the approximations, said)."""
    try:
        return _bake(world, frame, width, height, samples)
    except BakeError:
        raise
    except Exception as error:  # noqa: BLE001 - what a separate Blender and the file system can raise
        raise BakeError(f"{type(error).__name__}: {error}") from error


def _bake(world, frame, width, height, samples):
    key = (world_fingerprint(world), frame if is_animated(world) else None, width, height, samples)
    if key in _bakes:
        _bakes.move_to_end(key)
        return BakedWorld(_bakes[key].pixels, 0.0)
    start = time.perf_counter()
    rgba = _render(world, frame, width, height, samples)
    rgb = rgba.reshape(-1, 4)[:, :3]
    rgb = np.ascontiguousarray(np.maximum(np.nan_to_num(rgb, nan=0.0, posinf=0.0, neginf=0.0), 0.0))
    baked = BakedWorld(ImagePixels(rgb, width, height, srgb_encoded=False), time.perf_counter() - start)
    _bakes[key] = baked
    while len(_bakes) > _KEPT_BAKES:
        _bakes.popitem(last=False)
    return baked


def _render(world, frame, width, height, samples):
    import bpy
    with tempfile.TemporaryDirectory(prefix="adaptive_ppm_world_") as folder:
        library = os.path.join(folder, "world.blend")
        output = os.path.join(folder, "world.raw")
        original = world.original
        try:
            bpy.data.libraries.write(library, {original}, fake_user=True, path_remap='ABSOLUTE')
        except (RuntimeError, OSError) as error:
            raise BakeError(f"the world could not be written for the bake: {error}") from error
        arguments = [library, original.name, str(width), str(height), str(samples), str(frame), output]
        command, environment = _blender_command(bpy)
        returncode, said = _run(command + arguments, environment)
        if returncode != 0 or not os.path.exists(output):
            lines = [line for line in said.splitlines() if line.strip()]  # the traceback last
            raise BakeError("Cycles' bake failed: " + (" / ".join(lines[-3:]) or f"exit code {returncode}"))
        rgba = np.fromfile(output, dtype=np.float32)
    if rgba.size != width * height * 4:
        raise BakeError(f"the bake has {rgba.size} values where {width * height * 4} were expected")
    return rgba


def _run(command, environment):
    """(exit code, stdout and stderr) of the bake's Blender, killed at the time-out or when stopped_by's
    check says the render was cancelled."""
    try:
        process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                   encoding='utf-8', errors='replace', env=environment)
    except OSError as error:
        raise BakeError(f"Blender could not be started for the bake: {error}") from error
    deadline = time.monotonic() + BAKE_TIMEOUT_SECONDS
    should_stop = getattr(_stop, "check", None)
    while True:
        try:
            out, err = process.communicate(timeout=max(0.0, min(STOP_POLL_SECONDS, deadline - time.monotonic())))
            return process.returncode, out + err
        except subprocess.TimeoutExpired:
            cancelled = should_stop is not None and should_stop()
            if cancelled or time.monotonic() >= deadline:
                process.kill()
                process.communicate()
                if cancelled:
                    raise BakeCancelled("the render was cancelled during the bake") from None
                raise BakeError(f"the bake took over {BAKE_TIMEOUT_SECONDS} s") from None


def _blender_command(bpy):
    """(the command that runs the job in a separate Blender, its environment): the Blender binary
    itself, or, for the bpy module (no binary), this Python importing bpy from where it is."""
    if bpy.app.binary_path:
        return ([bpy.app.binary_path, "-b", "--factory-startup", "--python-exit-code", "1",
                 "--python", str(_JOB), "--"], None)
    # This process's import path, less Blender's own script folders (which the module adds itself).
    blender_folders = Path(bpy.utils.resource_path('LOCAL')).resolve()
    paths = [p for p in sys.path if p and os.path.isdir(p) and not Path(p).resolve().is_relative_to(blender_folders)]
    return [sys.executable, str(_JOB)], dict(os.environ, PYTHONPATH=os.pathsep.join(paths))


# -- the world's content ------------------------------------------------------
def world_fingerprint(world):
    """A hashable description of everything Cycles reads of a world: its colour, and its node tree's
    nodes (settings, socket values), links and the images and objects they use, groups included."""
    tree = world.node_tree if uses_nodes(world) else None
    return (tuple(world.color), _tree_description(tree, set()) if tree is not None else None)


def _tree_description(tree, trees_seen):
    if tree.name_full in trees_seen:
        return tree.name_full
    trees_seen = trees_seen | {tree.name_full}
    nodes = tuple(_struct_description(node, trees_seen, set(), 0) for node in sorted(tree.nodes, key=lambda n: n.name))
    links = tuple(sorted((link.from_node.name, link.from_socket.identifier, link.to_node.name,
                          link.to_socket.identifier, bool(link.is_muted), bool(link.is_valid))
                         for link in tree.links))
    return nodes, links


def _node_layout_properties():
    """A node's own properties that only place it in the editor (UI), not what it computes."""
    import bpy
    kept = {"name", "type", "bl_idname", "mute", "inputs", "outputs"}
    return {p.identifier for p in bpy.types.Node.bl_rna.properties} - kept


_MAX_DEPTH = 4


def _struct_description(struct, trees_seen, structs_seen, depth):
    import bpy
    structs_seen.add(struct.as_pointer())
    skipped = {"rna_type"}
    if isinstance(struct, bpy.types.Node):
        skipped |= _node_layout_properties()
    items = []
    for prop in struct.bl_rna.properties:
        name = prop.identifier
        if name in skipped:
            continue
        try:
            value = getattr(struct, name)
        except (AttributeError, RuntimeError):
            continue
        if prop.type == 'POINTER':
            if value is None:
                items.append((name, None))
            elif isinstance(value, bpy.types.ID):
                items.append((name, _id_description(value, trees_seen)))
            elif depth < _MAX_DEPTH and value.as_pointer() not in structs_seen:
                items.append((name, _struct_description(value, trees_seen, structs_seen, depth + 1)))
        elif prop.type == 'COLLECTION':
            if depth < _MAX_DEPTH:
                items.append((name, tuple(_struct_description(item, trees_seen, structs_seen, depth + 1)
                                          for item in value if item.as_pointer() not in structs_seen)))
        else:
            items.append((name, _hashable(value)))
    return tuple(items)


def _hashable(value):
    """A property's value as a key: arrays (of any dimension) as nested tuples, enum flags as sorted tuples."""
    if isinstance(value, (set, frozenset)):
        return tuple(sorted(value))
    if isinstance(value, (str, bytes, int, float, bool)) or value is None:
        return value
    try:
        return tuple(_hashable(v) for v in value)
    except TypeError:
        return repr(value)


def _id_description(datablock, trees_seen):
    import bpy
    if isinstance(datablock, bpy.types.NodeTree):
        return _tree_description(datablock, trees_seen)
    if isinstance(datablock, bpy.types.Image):
        path = bpy.path.abspath(datablock.filepath_raw) if datablock.filepath_raw else ""
        modified = os.path.getmtime(path) if path and os.path.exists(path) else None
        packed = datablock.packed_file.size if datablock.packed_file is not None else None
        return ("Image", datablock.name_full, path, modified, packed, datablock.source,
                datablock.colorspace_settings.name, datablock.alpha_mode, datablock.is_dirty,
                datablock.generated_type, tuple(datablock.generated_color), tuple(datablock.size))
    if isinstance(datablock, bpy.types.Object):
        return ("Object", datablock.name_full, tuple(tuple(row) for row in datablock.matrix_world))
    return (type(datablock).__name__, datablock.name_full)


def node_trees(tree):
    """A node tree and every group tree it uses, each once."""
    trees, seen = [tree] if tree is not None else [], set()
    while trees:
        tree = trees.pop()
        if tree.name_full in seen:
            continue
        seen.add(tree.name_full)
        yield tree
        trees.extend(n.node_tree for n in tree.nodes if n.type == 'GROUP' and n.node_tree is not None)


def is_animated(world):
    """Whether the world or a node tree it uses has keyframes or drivers (then a bake is kept per frame:
    the fingerprint reads the values of the frame the scene is at, which a driver need not change)."""
    for datablock in (world, *node_trees(world.node_tree)):
        animation = getattr(datablock, "animation_data", None)
        if animation is not None and (animation.action is not None or len(animation.drivers)):
            return True
    return False


def tree_node_types(tree):
    """The types of every node in a tree and the groups it uses."""
    return {node.type for t in node_trees(tree) for node in t.nodes}
