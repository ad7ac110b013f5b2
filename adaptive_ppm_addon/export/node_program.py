"""Shader-node programs: the node tree behind one material socket compiled into the engine's node
records (native/src/shader_program.h), which it evaluates at every shading point as Cycles' SVM does.

A program is a list of nodes; each reads earlier nodes' values or constants, and the last node's
value is the socket's. Blender's implicit conversions are kept: a float on a colour or vector socket
is the same value in all three components (the engine stores floats that way), and a colour or
vector on a float socket becomes its luminance or its mean (a CONVERT node).

What compiles: Texture Coordinate (UV, Generated, Object, Normal, Reflection), Geometry (Position, Normal,
Incoming), Light Path (Is Camera Ray), Color Attribute, Attribute (every type), Object Info, UV Map, Mapping, Vector Rotate, Image Texture, Checker Texture, Math, Vector Math, Mix (float, vector,
colour in every blend mode) and the legacy MixRGB, Color Ramp (Cycles' 256-entry table), Invert,
Gamma, Bright/Contrast, Hue/Saturation/Value, Separate and Combine (XYZ, RGB, Color in RGB and HSV),
Clamp, Map Range (float), Fresnel, Layer Weight, Value and RGB, Noise Texture (1D to 4D, every
type), Voronoi (2D and 3D: every feature, metric and output but W), Gradient, White Noise (1D to 4D),
Wave, Magic, Brick, RGB, Vector and Float Curves, Vector Transform (world and object), Wireframe (world
units), Bump, Displacement, and Normal Map (on a BSDF's Normal it makes the material's shading normal; so does
a Material Output's Displacement, as bump mapping), through node groups and reroutes.
Any other node makes the socket fall back to what the reader did before (its value, noted)."""
import sys
from dataclasses import dataclass

from ..native_module import import_native
from .image import ALPHA
from .nodes import find_input
from .shader_tree import IDENTITY_UV, socket_color, socket_float

RAMP_TABLE_SIZE = 256  # Cycles' RAMP_TABLE_SIZE: a Color Ramp is this many entries, read between two
TABLE_OPS = ('COLOR_RAMP', 'CURVES')  # ops whose reference is a table among the export's images

# Output sockets of the coordinate nodes, to the engine's coordinate modes.
_TEXTURE_COORDINATE = {"UV": 'UV', "Generated": 'GENERATED', "Object": 'OBJECT', "Normal": 'OBJECT_NORMAL',
                       "Reflection": 'REFLECTION'}
_GEOMETRY = {"Position": 'POSITION', "Normal": 'NORMAL', "Incoming": 'INCOMING'}
_COLOR_ATTRIBUTE_MODES = ('COLOR_ATTRIBUTE', 'COLOR_ATTRIBUTE_ALPHA')
_OBJECT_ATTRIBUTE_MODES = ('OBJECT_ATTRIBUTE', 'OBJECT_ATTRIBUTE_ALPHA')  # reference_name: (type, name)
_OBJECT_INFO = {"Location": 'OBJECT_LOCATION', "Color": 'OBJECT_COLOR', "Alpha": 'OBJECT_ALPHA',
                "Object Index": 'OBJECT_INDEX', "Random": 'OBJECT_RANDOM'}
_COMPONENT = {"X": 0, "Y": 1, "Z": 2, "R": 0, "G": 1, "B": 2, "Red": 0, "Green": 1, "Blue": 2,
              "Hue": 0, "Saturation": 1, "Value": 2}
# The curve nodes: (the value's input, its type, the curves read, whether it is the Float Curve).
_CURVES = {'CURVE_RGB': ("Color", 'RGBA', 4, False), 'CURVE_VEC': ("Vector", 'VECTOR', 3, False),
           'CURVE_FLOAT': ("Value", 'VALUE', 1, True)}
# Vector Math operations whose output is the Value socket.
_VECTOR_MATH_VALUE = ('DOT_PRODUCT', 'DISTANCE', 'LENGTH')


@dataclass(frozen=True)
class ProgramNode:
    """One node record: op and mode by name, inputs as indices of earlier nodes of the program or
    None (then the constant), `reference`: an index into the program's textures (IMAGE) or an image
    of the export's ImageTable (TABLE_OPS)."""
    op: str
    mode: object = 0                       # an int, or a Blender identifier the engine's NODE_MODES lists
    inputs: tuple = ()                     # up to NODE_INPUTS: int or None
    constants: tuple = ()                  # per input: (x, y, z)
    parameters: tuple = (0.0, 0.0, 0.0, 0.0)
    reference: int = -1
    reference_name: str = ""               # a Color Attribute coordinate: the attribute's name


@dataclass(frozen=True)
class ProgramRef:
    """The program of one socket: its nodes (the last one's value is the socket's), the image
    textures its IMAGE nodes read, and the value's scale (an emission's strength)."""
    nodes: tuple
    textures: tuple = ()
    scale: tuple = (1.0, 1.0, 1.0)

    def reads_uv(self):
        return any(n.op == 'IMAGE' or (n.op == 'COORDINATE' and n.mode == 'UV') for n in self.nodes)

    def reads_tangents(self):
        return any(n.op == 'NORMAL_MAP' and n.mode == 'TANGENT' for n in self.nodes)

    def attribute_names(self):
        """The names of the attributes its Color Attribute and Attribute nodes read ('': the mesh's render color
        attribute)."""
        return {n.reference_name for n in self.nodes if n.op == 'COORDINATE' and n.mode in _COLOR_ATTRIBUTE_MODES}

    def object_attributes(self):
        """The (type, name) of the attributes its Attribute nodes of the Object, Instancer and View Layer types
        read (export/object_attributes.py)."""
        return {n.reference_name for n in self.nodes if n.op == 'COORDINATE' and n.mode in _OBJECT_ATTRIBUTE_MODES}


def constant_node(value):
    """A node whose value is `value` (x, y, z): a Mix whose factor 0 takes its first input."""
    return ProgramNode('MIX', 'MIX', (None, None, None), ((0.0,) * 3, tuple(value), (0.0,) * 3))


class Unsupported(Exception):
    """A node the programs cannot evaluate; its text names it."""


class ProgramCompiler:
    """Compiles the tree behind one socket of a ShaderTreeReader's tree (links through groups, images
    through its ImageTable)."""

    def __init__(self, reader):
        self.reader = reader
        self.nodes = []
        self.textures = []
        self._done = {}  # (node pointer, output identifier, group path) -> node index
        self._depth = 0  # nodes being compiled, one inside the other
        self._bump_step = 0  # 1 or 2 while compiling a Bump's Height for its step (its coordinates moved)
        self.native = import_native()  # its op modes and program limit

    def compile(self, socket, as_float, want=None):
        """ProgramRef of the value at `socket` (a float socket's value if as_float, else `want` or a
        colour), or None with a note naming what could not be compiled."""
        return self._program(socket, lambda: self.value(socket, 'VALUE' if as_float else (want or 'RGBA')))

    def compile_displacement(self, socket):
        """ProgramRef of the shading normal that a Material Output's Displacement socket gives as Cycles
        renders it by its default method, Bump Only (ShaderGraph::bump_from_displacement): a Bump of
        Strength 1 and Distance 1 on the shading normal, its Height the socket's vector along that normal.
        None, noted, when a node in it cannot be compiled."""
        def bump():
            normal = self._coordinate('NORMAL')  # the same at every step: a step moves the point only
            zero = (0.0,) * 3

            def height_here():
                index, constant = self.value(socket, 'VECTOR')
                return self._add(ProgramNode('VECTOR_MATH', 'DOT_PRODUCT', (index, normal),
                                             (constant if constant is not None else zero, zero),
                                             (1.0, 0.0, 0.0, 0.0))), None
            return self._bump_node((None, None), ((1.0,) * 3, (1.0,) * 3), height_here, None, invert=False), None
        return self._program(socket, bump)

    def _program(self, socket, build):
        """ProgramRef of the nodes `build` adds ((index or None, constant) of its value), or None, noted."""
        # Each node nests a few calls: a chain as long as a program may be needs more than Python's
        # default depth (3.11 keeps Python calls off the C stack).
        limit = sys.getrecursionlimit()
        sys.setrecursionlimit(max(limit, 20 * self.native.MAX_PROGRAM_NODES))
        try:
            index, constant = build()
            if index is None:  # a constant: a one-node program of it
                self._constant_node(constant)
        except Unsupported as why:
            self.reader.note(f"{why} on {socket.name} not evaluated: read as without its nodes")
            return None
        finally:
            sys.setrecursionlimit(limit)
        return ProgramRef(tuple(self.nodes), tuple(self.textures))

    # -- values -----------------------------------------------------------------
    def _within_program(self, count):
        if count > self.native.MAX_PROGRAM_NODES:
            raise Unsupported(f"a node tree of more than {self.native.MAX_PROGRAM_NODES} operations")

    def _add(self, node):
        self._within_program(len(self.nodes) + 1)
        names = self.native.NODE_MODES.get(node.op)
        kind = node.mode[0] if node.op in ('NOISE', 'VORONOI') else node.mode
        if isinstance(kind, str) and (names is None or kind not in names):
            raise Unsupported(f"{node.op.replace('_', ' ').title()} {kind.replace('_', ' ').lower()}")
        self.nodes.append(node)
        return len(self.nodes) - 1

    def value(self, socket, want):
        """(index or None, constant) of the value at an input socket, converted to `want` ('VALUE',
        'VECTOR', 'RGBA'): a node's index, or None and the socket's own value."""
        resolved, source, path = self.reader.resolve(socket)
        if resolved is None:  # a group without an output gives nothing
            return None, (0.0, 0.0, 0.0)
        if source is None:
            return None, self._constant(resolved, want)
        node, output = source
        if node.type in ('VALUE', 'RGB'):  # a constant
            return None, self._constant(node.outputs[0], want)
        key = (node.as_pointer(), output.identifier, tuple(n.as_pointer() for n in path), self._bump_step)
        if key not in self._done:
            # A chain longer than a program can be is refused before Python's recursion limit is met.
            self._depth += 1
            try:
                self._within_program(self._depth)
                with self.reader.within(path):
                    self._done[key] = self._node(node, output)
            finally:
                self._depth -= 1
        index = self._done[key]
        have = output.type
        if want == 'VALUE' and have in ('RGBA', 'VECTOR'):
            return self._add(ProgramNode('CONVERT', 0 if have == 'RGBA' else 1, (index,), ((0.0,) * 3,))), None
        return index, None

    @staticmethod
    def _constant(socket, want):
        if want == 'VALUE' and socket.type in ('RGBA', 'VECTOR'):
            return (socket_float(socket),) * 3
        return socket_color(socket)

    def _inputs(self, node, *specs):
        """Node inputs by (socket identifiers or a position, wanted type): (indices, constants)."""
        indices, constants = [], []
        for names, want in specs:
            socket = _enabled_input(node, names)
            if socket is None:
                index, constant = None, (0.0, 0.0, 0.0)
            else:
                index, constant = self.value(socket, want)
            indices.append(index)
            constants.append(constant if constant is not None else (0.0, 0.0, 0.0))
        return tuple(indices), tuple(constants)

    def _op(self, op, node, specs, mode=0, parameters=(), reference=-1):
        inputs, constants = self._inputs(node, *specs)
        parameters = tuple(float(p) for p in parameters) + (0.0,) * (4 - len(parameters))
        return self._add(ProgramNode(op, mode, inputs, constants, parameters, reference))

    def _constant_node(self, value):
        return self._add(constant_node(value))

    def _coordinate(self, mode):
        return self._add(ProgramNode('COORDINATE', mode, parameters=(float(self._bump_step), 0.0, 0.0, 0.0)))

    def _vector_or_uv(self, node, default):
        """(index, constant) of a texture node's Vector input: the coordinate Cycles uses when it is
        unlinked, else its value (a node's, or a constant one: a Value node, a group's input)."""
        socket = find_input(node, "Vector")
        if socket is None or not socket.is_linked:
            return self._coordinate(default), (0.0, 0.0, 0.0)
        index, constant = self.value(socket, 'VECTOR')
        return index, constant if constant is not None else (0.0, 0.0, 0.0)

    # -- nodes ------------------------------------------------------------------
    def _node(self, node, output):
        kind = node.type
        name = output.identifier  # stable across Blender versions, where names change ("Fac", "Factor")
        if kind == 'TEX_COORD' and name in _TEXTURE_COORDINATE:
            if node.object is not None and name == "Object":  # the node's object changes its Object output only
                return self._in_frame_of(node.object)
            return self._coordinate(_TEXTURE_COORDINATE[name])
        if kind == 'NEW_GEOMETRY' and name in _GEOMETRY:
            return self._coordinate(_GEOMETRY[name])
        if kind == 'VERTEX_COLOR' and name in ("Color", "Alpha"):
            mode = 'COLOR_ATTRIBUTE' if name == "Color" else 'COLOR_ATTRIBUTE_ALPHA'
            return self._add(ProgramNode('COORDINATE', mode, parameters=(float(self._bump_step), 0.0, 0.0, 0.0),
                                         reference_name=node.layer_name))
        if kind == 'ATTRIBUTE':
            return self._attribute(node, name)
        if kind == 'OBJECT_INFO' and name == "Material Index":
            # Cycles' shader pass id: the material's Pass Index, the same wherever this program runs.
            index = float(getattr(getattr(self.reader, "material", None), "pass_index", 0))
            return self._constant_node((index,) * 3)
        if kind == 'OBJECT_INFO' and name in _OBJECT_INFO:
            return self._coordinate(_OBJECT_INFO[name])
        if kind == 'UVMAP':
            if node.uv_map:
                self.reader.note(f"UV Map node ('{node.uv_map}') read as the render UV map")
            return self._coordinate('UV')
        if kind == 'MAPPING':
            return self._op('MAPPING', node, ((("Vector",), 'VECTOR'), (("Location",), 'VECTOR'),
                                              (("Rotation",), 'VECTOR'), (("Scale",), 'VECTOR')),
                            mode=node.vector_type)
        if kind == 'TEX_IMAGE' and name in ("Color", "Alpha"):
            return self._image(node, name)
        if kind == 'TEX_CHECKER':
            vector, at = self._vector_or_uv(node, 'GENERATED')
            inputs, constants = self._inputs(node, (("Color1",), 'RGBA'), (("Color2",), 'RGBA'),
                                             (("Scale",), 'VALUE'))
            return self._add(ProgramNode('CHECKER', 1 if name == "Fac" else 0, (vector,) + inputs, (at,) + constants))
        if kind == 'MATH':
            # Its three inputs share one name: they are found by position.
            return self._op('MATH', node, ((0, 'VALUE'), (1, 'VALUE'), (2, 'VALUE')),
                            mode=node.operation, parameters=(float(node.use_clamp), 0.0))
        if kind == 'VECT_MATH':
            value = node.operation in _VECTOR_MATH_VALUE
            if name == "Value" and not value or name == "Vector" and value:
                raise Unsupported(f"Vector Math {node.operation.lower()}'s unused {name} output")
            return self._op('VECTOR_MATH', node, ((0, 'VECTOR'), (1, 'VECTOR'), (2, 'VECTOR'),
                                                  (("Scale",), 'VALUE')),
                            mode=node.operation, parameters=(float(value), 0.0))
        if kind == 'MIX':
            return self._mix(node)
        if kind == 'MIX_RGB':
            return self._op('MIX', node, ((("Fac",), 'VALUE'), (("Color1",), 'RGBA'), (("Color2",), 'RGBA')),
                            mode=node.blend_type, parameters=(1.0, float(node.use_clamp)))
        if kind == 'VALTORGB':
            return self._color_ramp(node, name)
        if kind == 'INVERT':
            return self._op('INVERT', node, ((("Fac",), 'VALUE'), (("Color",), 'RGBA')))
        if kind == 'GAMMA':
            return self._op('GAMMA', node, ((("Color",), 'RGBA'), (("Gamma",), 'VALUE')))
        if kind == 'BRIGHTCONTRAST':
            return self._op('BRIGHT_CONTRAST', node, ((("Color",), 'RGBA'), (("Bright",), 'VALUE'),
                                                      (("Contrast",), 'VALUE')))
        if kind == 'HUE_SAT':
            return self._op('HUE_SATURATION', node, ((("Hue",), 'VALUE'), (("Saturation",), 'VALUE'),
                                                     (("Value",), 'VALUE'), (("Fac",), 'VALUE'),
                                                     (("Color",), 'RGBA')))
        if kind in ('SEPXYZ', 'SEPRGB', 'SEPARATE_COLOR') and name in _COMPONENT:
            hsv = _color_mode(node)
            return self._op('SEPARATE', node, ((("Vector", "Image", "Color"), 'RGBA'),),
                            mode=_COMPONENT[name], parameters=(float(hsv), 0.0))
        if kind in ('COMBXYZ', 'COMBRGB', 'COMBINE_COLOR'):
            hsv = _color_mode(node)
            names = (("X", "R", "Red", "Hue"), ("Y", "G", "Green", "Saturation"), ("Z", "B", "Blue", "Value"))
            return self._op('COMBINE', node, tuple((n, 'VALUE') for n in names), parameters=(float(hsv), 0.0))
        if kind == 'CLAMP':
            return self._op('CLAMP', node, ((("Value",), 'VALUE'), (("Min",), 'VALUE'), (("Max",), 'VALUE')),
                            mode=0 if node.clamp_type == 'MINMAX' else 1)
        if kind == 'MAP_RANGE' and getattr(node, "data_type", 'FLOAT') == 'FLOAT':
            return self._op('MAP_RANGE', node, tuple(((n,), 'VALUE') for n in (
                "Value", "From Min", "From Max", "To Min", "To Max", "Steps")),
                mode=node.interpolation_type, parameters=(float(node.clamp), 0.0))
        if kind == 'FRESNEL':
            return self._op('FRESNEL', node, ((("IOR",), 'VALUE'), (("Normal",), 'VECTOR')))
        if kind == 'LAYER_WEIGHT' and name in ("Fresnel", "Facing"):
            return self._op('LAYER_WEIGHT', node, ((("Blend",), 'VALUE'), (("Normal",), 'VECTOR')),
                            mode=0 if name == "Fresnel" else 1)
        if kind == 'TEX_NOISE':
            return self._noise(node, name)
        if kind == 'TEX_GRADIENT':
            vector, at = self._vector_or_uv(node, 'GENERATED')
            return self._add(ProgramNode('GRADIENT', node.gradient_type, (vector,), (at,)))
        if kind == 'TEX_WHITE_NOISE':
            # Cycles gives its Vector no default coordinate: unlinked, the socket's own value.
            dimensions = int(node.noise_dimensions[0])
            return self._op('WHITE_NOISE', node, ((("Vector",), 'VECTOR'), (("W",), 'VALUE')),
                            mode=1 if name == "Color" else 0, parameters=(dimensions,))
        if kind == 'TEX_VORONOI':
            return self._voronoi(node, name)
        if kind == 'TEX_WAVE':
            settings = self.native.NODE_SETTINGS['WAVE']
            direction = node.bands_direction if node.wave_type == 'BANDS' else node.rings_direction
            directions = settings['bands_direction' if node.wave_type == 'BANDS' else 'rings_direction']
            vector, at = self._vector_or_uv(node, 'GENERATED')
            inputs, constants = self._inputs(node, *(((n,), 'VALUE') for n in (
                "Scale", "Distortion", "Detail", "Detail Scale", "Detail Roughness", "Phase Offset")))
            parameters = (_setting(settings, 'wave_type', node.wave_type), _setting(directions, None, direction),
                          _setting(settings, 'wave_profile', node.wave_profile), 0.0)
            return self._add(ProgramNode('WAVE', 0, (vector,) + inputs, (at,) + constants, parameters))
        if kind == 'TEX_BRICK':
            vector, at = self._vector_or_uv(node, 'GENERATED')
            inputs, constants = self._inputs(node, (("Color1",), 'RGBA'), (("Color2",), 'RGBA'), (("Mortar",), 'RGBA'),
                                             *(((n,), 'VALUE') for n in ("Scale", "Mortar Size", "Mortar Smooth",
                                                                         "Bias", "Brick Width", "Row Height")))
            parameters = (node.offset, node.offset_frequency, node.squash, node.squash_frequency)
            return self._add(ProgramNode('BRICK', 1 if name == "Fac" else 0, (vector,) + inputs, (at,) + constants,
                                         tuple(float(p) for p in parameters)))
        if kind == 'TEX_MAGIC':
            vector, at = self._vector_or_uv(node, 'GENERATED')
            inputs, constants = self._inputs(node, (("Scale",), 'VALUE'), (("Distortion",), 'VALUE'))
            return self._add(ProgramNode('MAGIC', 1 if name == "Fac" else 0, (vector,) + inputs, (at,) + constants,
                                         (float(node.turbulence_depth), 0.0, 0.0, 0.0)))
        if kind == 'VECTOR_ROTATE':
            return self._op('VECTOR_ROTATE', node, ((("Vector",), 'VECTOR'), (("Center",), 'VECTOR'),
                                                    (("Axis",), 'VECTOR'), (("Angle",), 'VALUE'),
                                                    (("Rotation",), 'VECTOR')),
                            mode=node.rotation_type, parameters=(float(node.invert),))
        if kind == 'BUMP':
            return self._bump(node)
        if kind == 'VECT_TRANSFORM':
            spaces = (node.convert_from, node.convert_to)
            if 'CAMERA' in spaces and spaces[0] != spaces[1]:
                raise Unsupported("Vector Transform to or from camera space")
            direction = 2 if spaces[0] == spaces[1] else (1 if spaces[0] == 'OBJECT' else 0)
            return self._op('VECTOR_TRANSFORM', node, ((("Vector",), 'VECTOR'),), mode=node.vector_type,
                            parameters=(float(direction),))
        if kind == 'LIGHT_PATH' and name == "Is Camera Ray":
            return self._coordinate('IS_CAMERA_RAY')
        if kind == 'WIREFRAME':
            if node.use_pixel_size:
                raise Unsupported("Wireframe in pixel size")
            return self._op('WIREFRAME', node, ((("Size",), 'VALUE'),), parameters=(float(self._bump_step),))
        if kind == 'DISPLACEMENT':
            return self._op('DISPLACEMENT', node, ((("Height",), 'VALUE'), (("Midlevel",), 'VALUE'),
                                                   (("Scale",), 'VALUE'), (("Normal",), 'VECTOR')), mode=node.space)
        if kind in _CURVES:
            return self._curves(node, *_CURVES[kind])
        if kind == 'NORMAL_MAP':
            if node.space == 'TANGENT' and node.uv_map:
                self.reader.note(f"Normal Map's UV map ('{node.uv_map}') read as the render UV map")
            return self._op('NORMAL_MAP', node, ((("Strength",), 'VALUE'), (("Color",), 'RGBA')), mode=node.space)
        raise Unsupported(node.bl_label if len(node.outputs) < 2 else f"{node.bl_label}'s {name}")

    def _in_frame_of(self, obj):
        """Texture Coordinate's Object output with its Object set: the point in that object's frame, Cycles'
        inverse of its matrix_world; the same at every point, so a Mapping of the Texture type (R^T (p - L) / S)
        of the world position does it, the matrix taken apart into location, rotation and scale."""
        import mathutils
        matrix = obj.matrix_world
        location, rotation, scale = matrix.decompose()
        rebuilt = mathutils.Matrix.LocRotScale(location, rotation, scale)
        reach = max(1.0, max(abs(v) for row in matrix for v in row))
        if max(abs(a - b) for row, again in zip(matrix, rebuilt) for a, b in zip(row, again)) > 1e-5 * reach:
            raise Unsupported(f"Texture Coordinate of object '{obj.name}' (its transform is sheared)")
        position = self._coordinate('POSITION')
        constants = ((0.0,) * 3, tuple(location), tuple(rotation.to_euler('XYZ')), tuple(scale))
        return self._add(ProgramNode('MAPPING', 'TEXTURE', (position, None, None, None), constants))

    def _attribute(self, node, output_name):
        """Attribute of the Geometry type: a mesh attribute by name (a colour, float, integer, boolean, vector or
        UV map; export/mesh.py reads it per corner as Cycles converts it). Color and Vector are its value, Fac
        the mean of its components (a 2D vector's, a UV map's: its first, as Cycles reads a float2), Alpha a
        colour's alpha (1 for the others). Of the Object, Instancer and View Layer types: a value per object
        (export/object_attributes.py), its Fac the mean of its colour."""
        if not node.attribute_name:  # no attribute of that name: Cycles reads 0
            return self._constant_node((0.0,) * 3)
        if node.attribute_type != 'GEOMETRY':
            mode = 'OBJECT_ATTRIBUTE_ALPHA' if output_name == "Alpha" else 'OBJECT_ATTRIBUTE'
            value = self._add(ProgramNode('COORDINATE', mode, parameters=(float(self._bump_step), 0.0, 0.0, 0.0),
                                          reference_name=(node.attribute_type, node.attribute_name)))
            return self._add(ProgramNode('CONVERT', 1, (value,), ((0.0,) * 3,))) if output_name == "Fac" else value
        mode = 'COLOR_ATTRIBUTE_ALPHA' if output_name == "Alpha" else 'COLOR_ATTRIBUTE'
        value = self._add(ProgramNode('COORDINATE', mode, parameters=(float(self._bump_step), 0.0, 0.0, 0.0),
                                      reference_name=node.attribute_name))
        if output_name == "Fac" and _two_dimensional(node.attribute_name):
            return self._add(ProgramNode('SEPARATE', 0, (value,), ((0.0,) * 3,), (0.0, 0.0, 0.0, 0.0)))
        if output_name == "Fac":
            return self._add(ProgramNode('CONVERT', 1, (value,), ((0.0,) * 3,)))
        return value

    def _noise(self, node, output_name):
        """Noise Texture in 1D to 4D, every type, Offset and Gain linked or not (Blender 4.1+ merged Musgrave
        into it; 3.x's is fBM, normalized, of lacunarity 2)."""
        dimensions = getattr(node, "noise_dimensions", '3D')
        vector, at = self._vector_or_uv(node, 'GENERATED')
        lacunarity = (("Lacunarity",), 'VALUE')
        inputs, constants = self._inputs(node, (("Scale",), 'VALUE'), (("Detail",), 'VALUE'),
                                         (("Roughness",), 'VALUE'), lacunarity, (("Distortion",), 'VALUE'),
                                         (("W",), 'VALUE'), (("Offset",), 'VALUE'), (("Gain",), 'VALUE'))
        if _enabled_input(node, ("Lacunarity",)) is None:  # Blender 3.x: fixed at 2
            constants = constants[:3] + ((2.0,) * 3,) + constants[4:]
        # The mode: (its type, whether the Color output is read), numbered by program_rows.
        mode = (getattr(node, "noise_type", 'FBM'), output_name == "Color")
        parameters = (0.0, 0.0, float(getattr(node, "normalize", True)), float(int(dimensions[0])))
        return self._add(ProgramNode('NOISE', mode, (vector,) + inputs, (at,) + constants, parameters))

    def _voronoi(self, node, output_name):
        """Voronoi Texture in 2D and 3D, every feature and metric, its fractal octaves (Blender 4.0+; 3.x's
        has none: Detail reads 0). Blender 5.0 hashes the cells otherwise than 4.5 and earlier: the mode
        says which this Blender's Cycles uses."""
        import bpy
        dimensions = node.voronoi_dimensions
        if dimensions not in ('2D', '3D'):
            raise Unsupported(f"Voronoi Texture in {dimensions}")
        settings = self.native.NODE_SETTINGS['VORONOI']
        vector, at = self._vector_or_uv(node, 'GENERATED')
        inputs, constants = self._inputs(node, *(((n,), 'VALUE') for n in (
            "Scale", "Detail", "Roughness", "Lacunarity", "Smoothness", "Exponent", "Randomness")))
        parameters = (_setting(settings, 'feature', node.feature), _setting(settings, 'distance', node.distance),
                      2.0 if dimensions == '2D' else 3.0, float(getattr(node, "normalize", False)))
        mode = (output_name, bpy.app.version < (5, 0, 0))  # numbered by program_rows
        return self._add(ProgramNode('VORONOI', mode, (vector,) + inputs, (at,) + constants, parameters))

    def _curves(self, node, value, want, channels, float_curve):
        """RGB, Vector and Float Curves as Cycles bakes them: a table of RAMP_TABLE_SIZE entries over the curves'
        x range (the first point's x to the last's, over all curves), RGB Curves' combined curve before each
        channel's; read between two entries, past the range along the end's slope where the mapping extrapolates."""
        mapping = node.mapping
        mapping.initialize()
        curves = list(mapping.curves)[:channels]
        low = min(c.points[0].location[0] for c in curves)
        high = max(c.points[-1].location[0] for c in curves)
        rows = []
        for i in range(RAMP_TABLE_SIZE):
            x = low + i / (RAMP_TABLE_SIZE - 1) * (high - low)
            if float_curve:
                rows.append((mapping.evaluate(curves[0], x),) * 3)
            elif channels == 4:  # RGB Curves: the combined curve (the fourth) first
                combined = mapping.evaluate(curves[3], x)
                rows.append(tuple(mapping.evaluate(curves[k], combined) for k in range(3)))
            else:
                rows.append(tuple(mapping.evaluate(curves[k], x) for k in range(3)))
        # Images hold no negative values, curves may (a Vector Curves' range is -1 to 1): the table is stored
        # less its lowest value, which the engine adds back.
        offset = min(0.0, min(min(row) for row in rows))
        image = self.reader.images.add_table([tuple(c - offset for c in row) for row in rows])
        extrapolate = getattr(mapping, "extend", 'EXTRAPOLATED') == 'EXTRAPOLATED'
        return self._op('CURVES', node, ((("Fac", "Factor"), 'VALUE'), ((value,), want)),
                        mode=1 if float_curve else 0, parameters=(low, high, float(extrapolate), offset),
                        reference=image)

    def _bump(self, node):
        """Bump (Strength, Distance, Invert; its Normal linked or the shading normal; chained Bumps)."""
        strength_distance, constants = self._inputs(node, (("Strength",), 'VALUE'), (("Distance",), 'VALUE'))
        height = _enabled_input(node, ("Height",))

        def height_here():
            return self.value(height, 'VALUE') if height is not None else (None, (0.0,) * 3)
        normal_socket = _enabled_input(node, ("Normal",))
        normal = None
        if normal_socket is not None and self.reader.resolve(normal_socket)[1] is not None:
            normal, _ = self.value(normal_socket, 'VECTOR')
        return self._bump_node(strength_distance, constants, height_here, normal, invert=node.invert)

    def _bump_node(self, strength_distance, constants, height_here, normal, invert):
        """A BUMP node: its height compiled once per step by height_here() ((index or None, constant) of
        it), as Cycles evaluates a Bump's Height at the point and one step along each differential; on
        `normal` (a node's index, None: the shading normal)."""
        if self._bump_step:
            raise Unsupported("Bump inside a Bump's Height")
        heights, height_constants = [], []
        for step in range(self.native.BUMP_STEPS):
            self._bump_step = step
            try:
                index, constant = height_here()
            finally:
                self._bump_step = 0
            heights.append(index)
            height_constants.append(constant if constant is not None else (0.0,) * 3)
        return self._add(ProgramNode('BUMP', 0, tuple(strength_distance) + tuple(heights) + (normal,),
                                     tuple(constants) + tuple(height_constants) + ((0.0,) * 3,),
                                     (float(invert), 0.0, 0.0, 0.0)))

    def _image(self, node, output_name):
        vector, at = self._vector_or_uv(node, 'UV')
        texture = self.reader.texture(node, ALPHA if output_name == "Alpha" else None, uv_transform=IDENTITY_UV)
        self.textures.append(texture)
        return self._add(ProgramNode('IMAGE', 0, (vector,), (at,), reference=len(self.textures) - 1))

    def _mix(self, node):
        data_type = node.data_type
        if data_type == 'VECTOR' and node.factor_mode == 'NON_UNIFORM':
            return self._op('MIX_VECTOR', node, ((("Factor_Vector",), 'VECTOR'), (("A_Vector",), 'VECTOR'),
                                                 (("B_Vector",), 'VECTOR')), parameters=(float(node.clamp_factor),))
        want, suffix = {'FLOAT': ('VALUE', "Float"), 'VECTOR': ('VECTOR', "Vector"),
                        'RGBA': ('RGBA', "Color")}.get(data_type, (None, None))
        if want is None:
            raise Unsupported(f"Mix of {data_type.lower()}")
        blend = node.blend_type if data_type == 'RGBA' else 'MIX'
        clamp_result = data_type == 'RGBA' and node.clamp_result
        return self._op('MIX', node, ((("Factor_Float",), 'VALUE'), ((f"A_{suffix}",), want),
                                      ((f"B_{suffix}",), want)),
                        mode=blend, parameters=(float(node.clamp_factor), float(clamp_result)))

    def _color_ramp(self, node, output_name):
        ramp = node.color_ramp
        table = [ramp.evaluate(i / (RAMP_TABLE_SIZE - 1)) for i in range(RAMP_TABLE_SIZE)]
        image = self.reader.images.add_table([tuple(c[:3]) for c in table], [(c[3],) * 3 for c in table])
        interpolate = ramp.interpolation != 'CONSTANT'
        return self._op('COLOR_RAMP', node, ((("Fac",), 'VALUE'),), mode=1 if output_name == "Alpha" else 0,
                        parameters=(float(interpolate), 0.0), reference=image)


def _enabled_input(node, identifiers):
    """The node's input by position (an int) or by the first of `identifiers` that it has enabled
    (identifiers stay across Blender versions where names change; a disabled socket, such as Map
    Range's Steps outside Stepped, is None: its input reads as 0)."""
    if isinstance(identifiers, int):
        return node.inputs[identifiers] if identifiers < len(node.inputs) else None
    for identifier in identifiers:
        for socket in node.inputs:
            if socket.identifier == identifier and getattr(socket, "enabled", True):
                return socket
    return None


def _two_dimensional(name):
    """Whether the meshes' attribute `name` is a 2D vector (a UV map, FLOAT2, INT32_2D), judged by the first mesh
    of the file that has it (a program is per material, not per mesh; attributes that only modifiers make are
    taken as 3D)."""
    import bpy
    for mesh in bpy.data.meshes:
        attribute = mesh.attributes.get(name) if hasattr(mesh, "attributes") else None
        if attribute is not None:
            return attribute.data_type in ('FLOAT2', 'INT32_2D')
        if name in getattr(mesh, "uv_layers", ()):  # Blender 3.4: UV maps are not attributes
            return True
    return False


def _setting(settings, prop, identifier):
    """The number of a node's setting among the identifiers the engine lists (NODE_SETTINGS[op][prop], or the
    list itself where prop is None)."""
    names = settings if prop is None else settings[prop]
    if identifier not in names:
        raise Unsupported(f"{identifier.replace('_', ' ').lower()} {prop.replace('_', ' ') if prop else 'setting'}")
    return float(names.index(identifier))


def _color_mode(node):
    """Whether a Separate/Combine Color node works in HSV (HSL is refused)."""
    mode = getattr(node, "mode", 'RGB')
    if mode == 'HSL':
        raise Unsupported(f"{node.bl_label} in HSL")
    return mode == 'HSV'


def compile_socket(reader, socket, as_float, want=None):
    """ProgramRef of what feeds `socket`, or None (noted) when a node in it cannot be compiled."""
    return ProgramCompiler(reader).compile(socket, as_float, want)


def compile_displacement(reader, socket):
    """ProgramRef of the shading normal a Material Output's Displacement gives (bump mapping), or None (noted)."""
    return ProgramCompiler(reader).compile_displacement(socket)


def program_rows(program, first, native, texture_index, image_position, attribute_slots):
    """The node records of a program placed at row `first`: op and mode numbers from the engine's
    NODE_OPS and NODE_MODES, inputs as rows, references as texture rows (`texture_index`: TextureRef ->
    row) or image rows (`image_position`: the ImageTable's index -> row), an object attribute's
    (type, name) as its slot (`attribute_slots`; parameter 1)."""
    rows = []
    for node in program.nodes:
        if node.op == 'COORDINATE' and node.mode in _OBJECT_ATTRIBUTE_MODES:
            slot = attribute_slots.get(node.reference_name)
            if slot is None:  # past the slots the engine has (the export names it): 0, as a missing attribute
                node = constant_node((0.0, 0.0, 0.0))
            else:
                node = ProgramNode('COORDINATE', node.mode, parameters=(node.parameters[0], float(slot), 0.0, 0.0))
        mode = node.mode
        if node.op == 'NOISE':
            kind, color = mode
            mode = native.NODE_MODES['NOISE'].index(kind) + (native.NOISE_COLOR if color else 0)
        elif node.op == 'VORONOI':
            output, legacy = mode
            mode = native.NODE_MODES['VORONOI'].index(output) + (native.VORONOI_LEGACY_HASH if legacy else 0)
        elif isinstance(mode, str):
            mode = native.NODE_MODES[node.op].index(mode)
        inputs = [-1 if i is None else first + i for i in node.inputs]
        constants = list(node.constants)
        inputs += [-1] * (native.NODE_INPUTS - len(inputs))
        constants += [(0.0, 0.0, 0.0)] * (native.NODE_INPUTS - len(constants))
        reference = node.reference
        if node.op == 'IMAGE':
            reference = texture_index[program.textures[reference]]
        elif node.op in TABLE_OPS:
            reference = image_position[reference]
        rows.append(dict(op=native.NODE_OPS[node.op], mode=mode, reference=reference, inputs=inputs,
                         constants=constants, parameters=node.parameters))
    return rows
