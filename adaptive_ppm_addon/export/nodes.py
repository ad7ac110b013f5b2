"""Reading shader node trees the same way across Blender 3.4 to 5.x.

Socket names changed over versions (Principled 'Specular' became
'Specular IOR Level', 'Transmission' became 'Transmission Weight', 'Emission'
became 'Emission Color'): callers give every known name.
"""
import bpy


def uses_nodes(datablock):
    """Whether a material or world renders from its node tree (always, from Blender 5.0,
    where reading use_nodes is deprecated)."""
    if bpy.app.version >= (5, 0, 0):
        return datablock.node_tree is not None
    return bool(datablock.use_nodes)


def find_input(node, *names):
    """The first of the named input sockets that the node has, else None."""
    for name in names:
        socket = node.inputs.get(name)
        if socket is not None:
            return socket
    return None


def linked_node(socket):
    """The node feeding a socket, skipping reroutes and muted links; None if unlinked."""
    while socket is not None and socket.is_linked:
        link = socket.links[0]
        if getattr(link, "is_muted", False) or not link.is_valid:
            return None
        node = link.from_node
        if node.type == 'REROUTE':
            socket = node.inputs[0]
            continue
        if getattr(node, "mute", False):
            return None
        return node, link.from_socket
    return None


def output_node(node_tree, kind):
    """The active output node Cycles would use (target All or Cycles)."""
    if node_tree is None:
        return None
    node = node_tree.get_output_node('CYCLES')
    if node is not None:
        return node
    # Fallback: any active output node of the kind ('OUTPUT_MATERIAL', 'OUTPUT_WORLD').
    for node in node_tree.nodes:
        if node.type == kind and getattr(node, "is_active_output", True):
            return node
    return None
