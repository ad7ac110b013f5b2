"""World: the Background node's radiance. Uniform (colour * strength), or an Environment Texture:
its image along each direction times the strength, projected (equirectangular or mirror ball) as
Cycles projects the direction, the Vector through Mapping nodes.

Any other world (a Sky Texture, a Mix or Add of Backgrounds, an Image Texture, gradients, a linked
Strength: whatever the exact reading would approximate) is baked by Cycles into an equirectangular
environment image (world_bake.py), which the engine samples as it samples an Environment Texture.
Where the bake cannot run, the approximations below stand (average colours, the socket's value),
with a warning saying why.
"""
from dataclasses import dataclass
from typing import Optional

import numpy as np

from .color import image_average
from .nodes import find_input, linked_node, output_node, uses_nodes
from .shader_tree import IDENTITY_UV, ShaderTreeReader, TextureRef
from .world_bake import BAKE_HEIGHT, BAKE_WIDTH, BakeCancelled, BakeError, bake_world, tree_node_types

IDENTITY_TRANSFORM = ((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0))
_PROJECTIONS = {'EQUIRECTANGULAR': 0, 'MIRROR_BALL': 1}  # the engine's world projection codes


@dataclass
class EngineWorld:
    """The world as the engine takes it."""
    color: tuple = (0.0, 0.0, 0.0)       # uniform radiance; with a texture, its average (for the warnings)
    texture: Optional[TextureRef] = None  # an Environment Texture, its scale the strength
    projection: str = 'EQUIRECTANGULAR'   # 'EQUIRECTANGULAR' | 'MIRROR_BALL'
    vector_transform: tuple = IDENTITY_TRANSFORM  # rows of the 3x4 map from the direction to the Vector
    camera_visible: bool = True           # Ray Visibility > Camera

    def emits(self):
        return any(c > 0 for c in self.color)

    def record(self, texture_index):
        """The world record of native.Scene, its texture at `texture_index` of the textures (-1: none)."""
        return dict(color=self.color, texture=texture_index, projection=_PROJECTIONS[self.projection],
                    vector_transform=self.vector_transform, camera_visible=int(self.camera_visible))


def export_world(world, images, report, frame=1):
    """EngineWorld of a Blender world (black without one, as in Cycles) at the scene's `frame`; its image
    joins `images` (the export's ImageTable)."""
    if world is None:
        return EngineWorld()
    notes, image_notes = [], []
    exported = _export_radiance(world, images, notes, image_notes)
    if any(note not in image_notes for note in notes):
        exported = _baked(world, images, notes, report, frame) or exported
    else:  # exact but for the image itself (its bad pixels): Cycles' bake mends nothing
        for note in notes:
            report.approximate('World', world.name, note)
    exported.camera_visible = camera_visible(world)
    output = output_node(world.node_tree if uses_nodes(world) else None, 'OUTPUT_WORLD')
    volume = find_input(output, "Volume") if output is not None else None
    if volume is not None and linked_node(volume) is not None:
        report.approximate('World', world.name, "its Volume not rendered")
    return exported


def _baked(world, images, notes, report, frame):
    """EngineWorld of the world baked by Cycles, or None (the exact reading's `notes` reported, and why
    the bake failed) where it could not be baked."""
    try:
        baked = bake_world(world, frame)
    except BakeCancelled:
        return None  # the render ends now: nothing to say about its world
    except BakeError as error:
        for note in notes:
            report.approximate('World', world.name, note)
        report.warn(f"World '{world.name}' could not be baked by Cycles, so it is approximated ({error})")
        return None
    index = images.add_pixels(baked.pixels)
    report.approximate('World', world.name, f"evaluated by Cycles into a {BAKE_WIDTH}x{BAKE_HEIGHT} "
                                            "environment image (sun discs a texel wide)")
    if 'LIGHT_PATH' in tree_node_types(world.node_tree):
        report.approximate('World', world.name, "Light Path read as for camera rays (the bake's), for all rays")
    return EngineWorld(color=tuple(float(c) for c in images.average(index, latitude_weighted=True)),
                       texture=TextureRef(index, 'LINEAR', 'REPEAT', IDENTITY_UV, (1.0, 1.0, 1.0)))


def camera_visible(world):
    """The world's Ray Visibility > Camera (Cycles' setting; True where Cycles is not there to add it)."""
    visibility = getattr(world, "cycles_visibility", None)
    return bool(visibility.camera) if visibility is not None else True


def _export_radiance(world, images, notes, image_notes):
    """EngineWorld of the world's surface: its colour, or its Environment Texture; what it approximates
    is added to `notes`, and those notes that are about an image's own pixels also to `image_notes`."""
    tree = world.node_tree if uses_nodes(world) else None
    output = output_node(tree, 'OUTPUT_WORLD')
    if output is None:
        return EngineWorld(color=tuple(float(c) for c in world.color[:3]))
    surface = find_input(output, "Surface")
    source = linked_node(surface) if surface is not None else None
    if source is None:
        return EngineWorld()
    node, _ = source
    if node.type != 'BACKGROUND':
        notes.append(f"{node.bl_label} shader rendered black")
        return EngineWorld()
    reader = ShaderTreeReader(images)
    strength = _strength(node, notes)
    environment, path = _environment_node(reader, node)
    if environment is not None:
        with reader.within(path):
            texture = reader.environment_texture(environment, strength)
            vector_transform = reader.direction_transform(find_input(environment, "Vector"))
        world_export = EngineWorld(
            color=tuple(float(c) * strength for c in images.average(
                texture.image, latitude_weighted=environment.projection == 'EQUIRECTANGULAR')),
            texture=texture,
            projection=environment.projection if environment.projection in _PROJECTIONS else 'EQUIRECTANGULAR',
            vector_transform=vector_transform)
    else:
        color = _background_color(node, notes) * strength
        world_export = EngineWorld(color=tuple(float(c) for c in color))
    notes.extend(n for n in reader.notes if n not in notes)
    image_notes.extend(reader.image_notes)
    return world_export


def _environment_node(reader, background):
    """(the Environment Texture feeding the Background's Color with its Color output, directly or from
    inside node groups, and the group path it is read in), or (None, None)."""
    _, source, path = reader.resolve(find_input(background, "Color"))
    if source is None:
        return None, None
    node, output = source
    if node.type == 'TEX_ENVIRONMENT' and output.name == "Color":
        return node, path
    return None, None


def _background_color(node, notes):
    socket = find_input(node, "Color")
    source = linked_node(socket)
    if source is None:
        return np.array(socket.default_value[:3], dtype=np.float64)
    texture, _ = source
    if texture.type in ('TEX_ENVIRONMENT', 'TEX_IMAGE'):
        average = image_average(texture.image, latitude_weighted=texture.type == 'TEX_ENVIRONMENT')
        if average is not None:
            notes.append(f"{texture.bl_label} replaced by its average colour")
            return np.asarray(average, dtype=np.float64)
    if texture.type == 'RGB':
        return np.array(texture.outputs[0].default_value[:3], dtype=np.float64)
    notes.append(f"{texture.bl_label} replaced by the background colour value")
    return np.array(socket.default_value[:3], dtype=np.float64)


def _strength(node, notes):
    socket = find_input(node, "Strength")
    if socket.is_linked and linked_node(socket) is not None:
        notes.append("linked background strength replaced by its value")
    return float(socket.default_value)
