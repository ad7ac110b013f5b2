"""World: constant background radiance = colour * strength of the Background node.

A texture on the colour becomes its average (an equirectangular environment
weighted by solid angle), noted for the summary warning.
"""
import numpy as np

from .color import image_average
from .nodes import find_input, linked_node, output_node, uses_nodes


def export_world(world, report):
    """(3,) float32 background radiance; black without a world, as in Cycles."""
    if world is None:
        return np.zeros(3, dtype=np.float32)
    tree = world.node_tree if uses_nodes(world) else None
    output = output_node(tree, 'OUTPUT_WORLD')
    if output is None:
        return np.array(world.color[:3], dtype=np.float32)
    surface = find_input(output, "Surface")
    source = linked_node(surface) if surface is not None else None
    if source is None:
        return np.zeros(3, dtype=np.float32)
    node, _ = source
    if node.type != 'BACKGROUND':
        report.approximate('World', world.name, f"{node.bl_label} shader rendered black")
        return np.zeros(3, dtype=np.float32)
    return (_background_color(world, node, report) * _strength(world, node, report)).astype(np.float32)


def _background_color(world, node, report):
    socket = find_input(node, "Color")
    source = linked_node(socket)
    if source is None:
        return np.array(socket.default_value[:3], dtype=np.float64)
    texture, _ = source
    if texture.type in ('TEX_ENVIRONMENT', 'TEX_IMAGE'):
        average = image_average(texture.image, latitude_weighted=texture.type == 'TEX_ENVIRONMENT')
        if average is not None:
            report.approximate('World', world.name, f"{texture.bl_label} replaced by its average colour")
            return np.asarray(average, dtype=np.float64)
    if texture.type == 'RGB':
        return np.array(texture.outputs[0].default_value[:3], dtype=np.float64)
    report.approximate('World', world.name,
                       f"{texture.bl_label} replaced by the background colour value")
    return np.array(socket.default_value[:3], dtype=np.float64)


def _strength(world, node, report):
    socket = find_input(node, "Strength")
    if socket.is_linked and linked_node(socket) is not None:
        report.approximate('World', world.name, "linked background strength replaced by its value")
    return float(socket.default_value)
