"""Reading the node trees of materials and worlds: links through node groups, socket values as
Blender converts them, and Image and Environment Texture nodes as the engine's textures (their
Vector through Mapping nodes)."""
import math
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from .nodes import find_input, linked_node

REC709 = (0.2126, 0.7152, 0.0722)  # a colour on a float socket becomes its luminance, as Blender converts it

IDENTITY_UV = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))

# Image Texture node settings to the engine's (Smart is Cubic in Cycles' own kernels).
INTERPOLATION = {'Closest': 'CLOSEST', 'Linear': 'LINEAR', 'Cubic': 'CUBIC', 'Smart': 'CUBIC'}
EXTENSION = {'REPEAT': 'REPEAT', 'EXTEND': 'EXTEND', 'CLIP': 'CLIP'}


@dataclass(frozen=True)
class TextureRef:
    """An image read by one Image Texture node: value = scale * image(uv_transform(uv))."""
    image: int                          # index into the export's ImageTable
    interpolation: str = 'LINEAR'       # 'CLOSEST' | 'LINEAR' | 'CUBIC'
    extension: str = 'REPEAT'           # 'REPEAT' | 'EXTEND' | 'CLIP'
    uv_transform: tuple = IDENTITY_UV   # rows (a, b, c), (d, e, f): (u', v') = (a u + b v + c, d u + e v + f)
    scale: tuple = (1.0, 1.0, 1.0)      # the emission strength


class ShaderTreeReader:
    """Reads one node tree (a material's or a world's), collecting approximation notes. Node groups are
    read through: a link from a group node continues at its Group Output inside, and a Group Input's at
    the group node's input outside (self._path: the group nodes entered to reach the node being read).
    Image Texture nodes become TextureRefs of the export's shared ImageTable."""

    def __init__(self, images):
        self.images = images
        self.notes = []
        self.image_notes = []  # those about an image's own pixels, which no other reading mends
        self._path = ()

    def note(self, text, about_image=False):
        if text not in self.notes:
            self.notes.append(text)
        if about_image and text not in self.image_notes:
            self.image_notes.append(text)

    # -- links through node groups --------------------------------------------
    def resolve(self, socket):
        """(socket, source, path) for an input socket of a node read within self._path: the socket whose
        value counts (a group node's input where the link came from a Group Input), the (node, output)
        feeding it or None, and the group path of that node."""
        path = self._path
        while socket is not None:
            source = linked_node(socket)
            if source is None:
                return socket, None, path
            node, output = source
            if node.type == 'GROUP' and node.node_tree is not None:
                inside = next((n for n in node.node_tree.nodes
                               if n.type == 'GROUP_OUTPUT' and getattr(n, "is_active_output", True)), None)
                if inside is None:  # a group without an output gives nothing
                    return None, None, path
                socket = matching_socket(inside.inputs, output)
                path = path + (node,)
            elif node.type == 'GROUP_INPUT' and path:
                socket = matching_socket(path[-1].inputs, output)
                path = path[:-1]
            else:
                return socket, source, path
        return None, None, path

    @contextmanager
    def within(self, path):
        """Reads the nodes of `path` (their sockets resolve from there)."""
        outer, self._path = self._path, path
        try:
            yield
        finally:
            self._path = outer

    def texture(self, node, channel=None, uv_transform=None):
        """TextureRef of an Image Texture node (of one channel of its colour, as grey); its UV transform
        read from the node's Vector (Mapping nodes on the UV map) unless given."""
        image = node.image
        alpha = node.outputs.get("Alpha")
        # Cycles multiplies the colour by a straight alpha where the Alpha output is unused.
        index = self.images.index(image, alpha_used=alpha is not None and alpha.is_linked, channel=channel)
        if self.images.note(index):
            self.note(self.images.note(index))
        if image is not None and image.source in ('SEQUENCE', 'MOVIE', 'TILED'):
            self.note(f"{image.source.lower()} image '{image.name}' read as a still image")
        if node.projection != 'FLAT':
            self.note(f"{node.projection.lower()} projection of an image texture read as flat (UV)")
        extension = EXTENSION.get(node.extension)
        if extension is None:
            self.note(f"image texture extension {node.extension} read as Repeat")
            extension = 'REPEAT'
        if uv_transform is None:
            uv_transform = self.uv_transform(find_input(node, "Vector"))
        return TextureRef(index, INTERPOLATION.get(node.interpolation, 'LINEAR'), extension, uv_transform)

    def uv_transform(self, socket):
        """Rows (a, b, c), (d, e, f) of the affine map from the render UV map to the texture's
        coordinates, through Mapping nodes; a 4x4 matrix on (u, v, 0, 1) until the end."""
        matrix, source = self.mapping_chain(socket, ('POINT', 'TEXTURE'))
        if source is not None:
            node, output = source
            if node.type == 'UVMAP':  # the UV Map node (its type has no underscore)
                if node.uv_map:
                    self.note(f"UV Map node ('{node.uv_map}') read as the render UV map")
            elif not (node.type == 'TEX_COORD' and output.name == "UV"):
                self.note(f"{node.bl_label} on an image texture's Vector read as the render UV map")
        return (tuple(float(x) for x in matrix[0, [0, 1, 3]]), tuple(float(x) for x in matrix[1, [0, 1, 3]]))

    def mapping_chain(self, socket, vector_types):
        """(4x4 product of the Mapping nodes of `vector_types` feeding a texture's Vector socket, the
        (node, output) at the chain's start or None when nothing is linked there)."""
        matrix = np.eye(4)
        _, source, path = self.resolve(socket)
        while source is not None and source[0].type == 'MAPPING' and source[0].vector_type in vector_types:
            with self.within(path):
                matrix = matrix @ self.mapping_matrix(source[0])
                _, source, path = self.resolve(find_input(source[0], "Vector"))
        return matrix, source

    def mapping_matrix(self, node):
        """4x4 of a Mapping node: Point is T R S, Texture its inverse, Vector R S, Normal R S^-1
        (Blender's definitions; the rotation is an XYZ Euler)."""
        import mathutils

        def vector(name, default):
            socket, source, _ = self.resolve(find_input(node, name))
            if socket is None:
                return np.array(default, dtype=np.float64)
            if source is not None:
                self.note(f"linked Mapping {name} replaced by its value")
            return np.array(socket_color(socket), dtype=np.float64)  # (a float: all three)

        location, rotation, scale = vector("Location", (0, 0, 0)), vector("Rotation", (0, 0, 0)), vector("Scale", (1, 1, 1))
        point = np.eye(4)
        point[:3, :3] = np.array(mathutils.Euler(rotation, 'XYZ').to_matrix()) @ np.diag(scale)
        point[:3, 3] = location
        if node.vector_type == 'POINT':
            return point
        if node.vector_type in ('VECTOR', 'NORMAL'):
            # A direction: no location; a normal's scale is inverted (its length does not matter, the
            # readers normalize).
            point[:3, 3] = 0
            if node.vector_type == 'VECTOR':
                return point
            rotation_matrix = np.array(mathutils.Euler(rotation, 'XYZ').to_matrix())
            if np.any(scale == 0):
                self.note("Mapping of type Normal with a zero scale read as identity")
                return np.eye(4)
            point[:3, :3] = rotation_matrix @ np.diag(1.0 / scale)
            return point
        if abs(np.linalg.det(point[:3, :3])) < 1e-30 or not math.isfinite(np.linalg.det(point[:3, :3])):
            self.note("Mapping of type Texture with a zero scale read as identity")
            return np.eye(4)
        return np.linalg.inv(point)

    # -- the world's Environment Texture ----------------------------------------
    def environment_texture(self, node, strength):
        """TextureRef of an Environment Texture node, its scale the Background Strength (the engine
        projects the direction onto it: Repeat, as Cycles reads environments)."""
        image = node.image
        alpha = node.outputs.get("Alpha")
        index = self.images.index(image, alpha_used=alpha is not None and alpha.is_linked)
        if self.images.note(index):
            self.note(self.images.note(index), about_image=True)
        if image is not None and image.source in ('SEQUENCE', 'MOVIE', 'TILED'):
            self.note(f"{image.source.lower()} image '{image.name}' read as a still image")  # the bake reads its frame
        return TextureRef(index, INTERPOLATION.get(node.interpolation, 'LINEAR'), 'REPEAT', IDENTITY_UV,
                          (float(strength),) * 3)

    def direction_transform(self, socket):
        """Rows of the 3x4 affine map from the ray's direction to an Environment Texture's Vector, through
        Mapping nodes (the world's Generated and Object coordinates are the direction, as in Cycles)."""
        matrix, source = self.mapping_chain(socket, ('POINT', 'TEXTURE', 'VECTOR', 'NORMAL'))
        if source is not None:
            node, output = source
            if node.type != 'TEX_COORD':
                self.note(f"{node.bl_label} on the environment's Vector read as the direction")
            elif output.name not in ("Generated", "Object"):
                self.note(f"Texture Coordinate {output.name} on the environment read as Generated")
        return tuple(tuple(float(x) for x in row) for row in matrix[:3])


def socket_color(socket):
    """A socket's own value as a colour (a float or an integer as grey, a vector's xyz), as Blender
    converts it on a link: sockets change type across a group's boundary."""
    if socket.type in ('RGBA', 'VECTOR'):
        return tuple(float(c) for c in socket.default_value)[:3]
    if socket.type in ('VALUE', 'INT', 'BOOLEAN'):
        return (float(socket.default_value),) * 3
    return (0.0, 0.0, 0.0)  # a shader socket: nothing


def socket_float(socket):
    """A socket's own value as a float (a colour's luminance, a vector's mean), as Blender converts it."""
    if socket.type == 'RGBA':
        return float(np.dot(tuple(socket.default_value)[:3], REC709))
    if socket.type == 'VECTOR':
        return float(np.mean(tuple(socket.default_value)[:3]))
    if socket.type in ('VALUE', 'INT', 'BOOLEAN'):
        return float(socket.default_value)
    return 0.0


def matching_socket(sockets, other):
    """The socket among `sockets` that stands for `other` across a group's boundary (a group node's
    output and its Group Output's input, a Group Input's output and the group node's input)."""
    for socket in sockets:
        if socket.identifier == other.identifier:
            return socket
    return sockets.get(other.name)
