"""Materials: a Blender material (its Cycles surface node tree) to one engine material.

The engine has four BSDFs (Lambert diffuse, ideal mirror, smooth glass, GGX
glossy with Cycles' multiple-scattering compensation) plus two-sided emission
on top. Supported exactly (see BLENDER-CONVENTIONS): Diffuse BSDF, Principled
BSDF with Specular IOR Level 0 or Metallic 1 (F82-tint GGX, any roughness),
Glass BSDF at roughness 0, Glossy BSDF (Multiscatter GGX, isotropic, any
roughness), Emission, and Add Shader of a
BSDF with Emission. Anything else becomes the nearest of these, noted in the
ExportReport so the user gets one summary warning naming the material and
what was approximated.

Image Texture nodes (on the active render UV map, directly or through a UV Map
or Mapping node) are textures of the Base Color / Color of diffuse, mirror and
glass surfaces and of the emission; elsewhere (rough glossy and metal colours,
roughness, metallic, ...) they are replaced by their average colour.
"""
import math
from dataclasses import dataclass, field, replace
from typing import Optional

import numpy as np

from .color import blackbody_color
from .image import ImageTable
from .nodes import find_input, linked_node, output_node, uses_nodes
from .report import ExportReport

DEFAULT_GREY = (0.8, 0.8, 0.8)  # Cycles' surface for objects without a material


IDENTITY_UV = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))

# Image Texture node settings to the engine's (Smart is Cubic in Cycles' own kernels).
_INTERPOLATION = {'Closest': 'CLOSEST', 'Linear': 'LINEAR', 'Cubic': 'CUBIC', 'Smart': 'CUBIC'}
_EXTENSION = {'REPEAT': 'REPEAT', 'EXTEND': 'EXTEND', 'CLIP': 'CLIP'}


@dataclass(frozen=True)
class TextureRef:
    """An image read by one Image Texture node: value = scale * image(uv_transform(uv))."""
    image: int                          # index into the export's ImageTable
    interpolation: str = 'LINEAR'       # 'CLOSEST' | 'LINEAR' | 'CUBIC'
    extension: str = 'REPEAT'           # 'REPEAT' | 'EXTEND' | 'CLIP'
    uv_transform: tuple = IDENTITY_UV   # rows (a, b, c), (d, e, f): (u', v') = (a u + b v + c, d u + e v + f)
    scale: tuple = (1.0, 1.0, 1.0)      # the emission strength


@dataclass
class EngineMaterial:
    kind: str = 'DIFFUSE'                     # 'DIFFUSE' | 'MIRROR' | 'GLASS' | 'GLOSSY'
    color: tuple = DEFAULT_GREY               # albedo or tint, linear RGB
    ior: float = 1.45
    roughness: float = 0.0                    # Blender roughness of a GLOSSY or METAL lobe (alpha = roughness^2)
    specular_tint: tuple = (1.0, 1.0, 1.0)    # METAL: the F82 tint (Principled Specular Tint)
    emission: tuple = (0.0, 0.0, 0.0)         # radiance, W/(m^2 sr)
    # Textures replacing color / emission per point (color and emission then hold their averages).
    color_texture: Optional[TextureRef] = None
    emission_texture: Optional[TextureRef] = None
    notes: list = field(default_factory=list)  # what was approximated

    def uses_textures(self):
        return self.color_texture is not None or self.emission_texture is not None


class _MaterialReader:
    """Walks one material's surface tree, collecting approximation notes."""

    def __init__(self, material, images):
        self.material = material
        self.images = images
        self.notes = []

    def note(self, text):
        if text not in self.notes:
            self.notes.append(text)

    # -- socket values --------------------------------------------------------
    def color(self, node, *names, default=(0.8, 0.8, 0.8)):
        socket = find_input(node, *names)
        if socket is None:
            return tuple(default)
        source = linked_node(socket)
        if source is None:
            return tuple(socket.default_value)[:3]
        source_node, _ = source
        if source_node.type == 'BLACKBODY':
            temperature = find_input(source_node, "Temperature")
            if temperature is not None and not temperature.is_linked:
                return tuple(blackbody_color(temperature.default_value))
        if source_node.type == 'RGB':
            return tuple(source_node.outputs[0].default_value)[:3]
        if source_node.type == 'TEX_IMAGE':
            average = self.images.average(self._texture(source_node).image)
            self.note(f"image texture on {socket.name} replaced by its average colour")
            return tuple(float(c) for c in average)
        self.note(f"{source_node.bl_label} on {socket.name} replaced by the socket's value")
        return tuple(socket.default_value)[:3]

    def textured_color(self, node, *names, default=(0.8, 0.8, 0.8)):
        """(colour, TextureRef or None): an Image Texture's Color output on the socket becomes
        a texture, the colour its average; anything else is color()."""
        socket = find_input(node, *names)
        source = linked_node(socket) if socket is not None else None
        if source is None or source[0].type != 'TEX_IMAGE' or source[1].name != "Color":
            return self.color(node, *names, default=default), None
        texture = self._texture(source[0])
        return tuple(float(c) for c in self.images.average(texture.image)), texture

    def _texture(self, node):
        """TextureRef of an Image Texture node."""
        image = node.image
        index = self.images.index(image)
        if self.images.note(index):
            self.note(self.images.note(index))
        if image is not None and image.source in ('SEQUENCE', 'MOVIE', 'TILED'):
            self.note(f"{image.source.lower()} image '{image.name}' read as a still image")
        if node.projection != 'FLAT':
            self.note(f"{node.projection.lower()} projection of an image texture read as flat (UV)")
        extension = _EXTENSION.get(node.extension)
        if extension is None:
            self.note(f"image texture extension {node.extension} read as Repeat")
            extension = 'REPEAT'
        return TextureRef(index, _INTERPOLATION.get(node.interpolation, 'LINEAR'), extension,
                          self._uv_transform(find_input(node, "Vector")))

    def _uv_transform(self, socket):
        """Rows (a, b, c), (d, e, f) of the affine map from the render UV map to the texture's
        coordinates, through Mapping nodes; a 4x4 matrix on (u, v, 0, 1) until the end."""
        matrix = np.eye(4)
        source = linked_node(socket) if socket is not None else None
        while source is not None:
            node, output = source
            if node.type == 'TEX_COORD' and output.name == "UV":
                break
            if node.type == 'UV_MAP':
                if node.uv_map:
                    self.note(f"UV Map node ('{node.uv_map}') read as the render UV map")
                break
            if node.type == 'MAPPING' and node.vector_type in ('POINT', 'TEXTURE'):
                matrix = matrix @ self._mapping_matrix(node)
                source = linked_node(find_input(node, "Vector"))
                continue
            self.note(f"{node.bl_label} on an image texture's Vector read as the render UV map")
            break
        return (tuple(float(x) for x in matrix[0, [0, 1, 3]]), tuple(float(x) for x in matrix[1, [0, 1, 3]]))

    def _mapping_matrix(self, node):
        """4x4 of a Mapping node: Point is T R S, Texture its inverse (Blender's definitions;
        the rotation is an XYZ Euler)."""
        import mathutils

        def vector(name, default):
            socket = find_input(node, name)
            if socket is None:
                return np.array(default, dtype=np.float64)
            if socket.is_linked:
                self.note(f"linked Mapping {name} replaced by its value")
            return np.array(socket.default_value[:3], dtype=np.float64)

        location, rotation, scale = vector("Location", (0, 0, 0)), vector("Rotation", (0, 0, 0)), vector("Scale", (1, 1, 1))
        point = np.eye(4)
        point[:3, :3] = np.array(mathutils.Euler(rotation, 'XYZ').to_matrix()) @ np.diag(scale)
        point[:3, 3] = location
        if node.vector_type == 'POINT':
            return point
        if abs(np.linalg.det(point[:3, :3])) < 1e-30 or not math.isfinite(np.linalg.det(point[:3, :3])):
            self.note("Mapping of type Texture with a zero scale read as identity")
            return np.eye(4)
        return np.linalg.inv(point)

    def emission_texture_of(self, parts):
        """The emission texture of a sum of weighted shaders [(weight, EngineMaterial)]: that of the
        only emitting part, scaled by its weight; None (the average, noted) if it is mixed with others."""
        emitting = [(w, m) for w, m in parts if w > 0 and any(c > 0 for c in m.emission)]
        textured = [(w, m) for w, m in emitting if m.emission_texture is not None]
        if not textured:
            return None
        if len(emitting) == 1:
            weight, m = textured[0]
            return replace(m.emission_texture, scale=tuple(weight * s for s in m.emission_texture.scale))
        self.note("textured emission mixed with another emission replaced by its average")
        return None

    def untextured(self, material, socket_name):
        """The material with its colour texture replaced by the average (a lobe the engine cannot texture)."""
        if material.color_texture is not None:
            self.note(f"image texture on {socket_name} of a {material.kind.lower()} surface replaced by its average colour")
        return replace(material, color_texture=None)

    def value(self, node, *names, default=0.0):
        socket = find_input(node, *names)
        if socket is None:
            return default
        source = linked_node(socket)
        if source is not None:
            source_node, _ = source
            if source_node.type == 'VALUE':
                return float(source_node.outputs[0].default_value)
            self.note(f"{source_node.bl_label} on {socket.name} replaced by the socket's value")
        return float(socket.default_value)

    # -- shaders --------------------------------------------------------------
    def shader(self, socket):
        """EngineMaterial for the shader plugged into a socket."""
        source = linked_node(socket)
        if source is None:
            # An output with nothing plugged in renders black in Cycles.
            return EngineMaterial(color=(0.0, 0.0, 0.0))
        node, _ = source
        handler = getattr(self, "_" + node.type.lower(), None)
        if handler is None:
            return self._unsupported(node)
        return handler(node)

    def _bsdf_diffuse(self, node):
        if self.value(node, "Roughness") > 0.0:
            self.note("Diffuse roughness (Oren-Nayar) rendered as Lambert")
        color, texture = self.textured_color(node, "Color")
        return EngineMaterial('DIFFUSE', color, color_texture=texture)

    def _bsdf_glossy(self, node):
        roughness = min(max(self.value(node, "Roughness"), 0.0), 1.0)
        color, texture = self.textured_color(node, "Color")
        distribution = getattr(node, "distribution", 'MULTI_GGX')
        if distribution != 'MULTI_GGX' and roughness > 0.0:
            # GGX without compensation is darker at high roughness; Beckmann and
            # Ashikhmin-Shirley are other lobe shapes.
            self.note(f"Glossy distribution {distribution} rendered as Multiscatter GGX")
        if self.value(node, "Anisotropy") != 0.0:
            self.note("anisotropic Glossy rendered as isotropic")
        if roughness == 0.0:
            return EngineMaterial('MIRROR', color, color_texture=texture)
        return self.untextured(EngineMaterial('GLOSSY', color, roughness=roughness, color_texture=texture), "Color")

    _bsdf_anisotropic = _bsdf_glossy  # Blender < 4.0 names Glossy with anisotropy so

    def _bsdf_glass(self, node):
        if self.value(node, "Roughness") > 0.0:
            self.note("rough glass rendered as smooth glass")
        color, texture = self.textured_color(node, "Color", default=(1, 1, 1))
        return EngineMaterial('GLASS', color, ior=self.value(node, "IOR", default=1.45), color_texture=texture)

    def _bsdf_refraction(self, node):
        self.note("Refraction BSDF rendered as glass with Fresnel reflection")
        return self._bsdf_glass(node)

    def _bsdf_transparent(self, node):
        self.note("Transparent BSDF rendered as glass of IOR 1")
        return EngineMaterial('GLASS', self.color(node, "Color", default=(1, 1, 1)), ior=1.0)

    def _emission(self, node):
        color, texture = self.textured_color(node, "Color", default=(1, 1, 1))
        strength = self.value(node, "Strength", default=1.0)
        if texture is not None:
            texture = replace(texture, scale=(strength,) * 3)
        return EngineMaterial('DIFFUSE', (0.0, 0.0, 0.0), emission=tuple(np.array(color) * strength),
                              emission_texture=texture)

    def _bsdf_principled(self, node):
        base, base_texture = self.textured_color(node, "Base Color")
        metallic = self.value(node, "Metallic")
        roughness = self.value(node, "Roughness", default=0.5)
        transmission = self.value(node, "Transmission Weight", "Transmission")
        ior = self.value(node, "IOR", default=1.45)
        # 'Specular IOR Level' (4.0+) and 'Specular' (before) both default to 0.5 and
        # mean "no specular layer" at 0.
        specular_names = ("Specular IOR Level", "Specular")
        specular = self.value(node, *specular_names, default=0.5)
        emission_color, emission_texture = self.textured_color(node, "Emission Color", "Emission", default=(0, 0, 0))
        emission_strength = self.value(node, "Emission Strength", default=1.0)
        emission = tuple(np.array(emission_color) * emission_strength)
        if emission_texture is not None:
            emission_texture = replace(emission_texture, scale=(emission_strength,) * 3)
        textures = dict(color_texture=base_texture, emission_texture=emission_texture)

        for label, names in (("coat", ("Coat Weight", "Clearcoat")),
                             ("sheen", ("Sheen Weight", "Sheen")),
                             ("subsurface", ("Subsurface Weight", "Subsurface"))):
            if self.value(node, *names) > 0.0:
                self.note(f"Principled {label} ignored")

        if transmission >= 0.5 and metallic < 0.5:
            if transmission < 1.0:
                self.note(f"Principled transmission {transmission:.2f} rendered as full glass")
            if roughness > 0.0:
                self.note("rough Principled transmission rendered as smooth glass")
            return EngineMaterial('GLASS', base, ior=ior, emission=emission, **textures)
        if metallic >= 0.5:
            # Metallic 1 is exact: GGX with Cycles' F82-tint Fresnel (F0 = base colour) at any roughness.
            if metallic < 1.0:
                self.note(f"Principled metallic {metallic:.2f} rendered as fully metallic")
            if self.value(node, "Anisotropic") != 0.0:
                self.note("anisotropic Principled metal rendered as isotropic")
            tint_socket = find_input(node, "Specular Tint")
            tint = (1.0, 1.0, 1.0)
            if tint_socket is not None and tint_socket.type == 'RGBA':
                tint = self.color(node, "Specular Tint", default=tint)
            elif tint_socket is not None and tint_socket.default_value > 0.0:
                # Before Blender 4.0 Specular Tint was a float of another model.
                self.note("Principled Specular Tint (Blender 3.x) ignored on the metal")
            return self.untextured(
                EngineMaterial('METAL', base, roughness=min(max(roughness, 0.0), 1.0),
                               specular_tint=tuple(float(c) for c in tint), emission=emission, **textures),
                "Base Color")
        if metallic > 0.0:
            self.note(f"Principled metallic {metallic:.2f} rendered as diffuse")
        if transmission > 0.0:
            self.note(f"Principled transmission {transmission:.2f} rendered as diffuse")
        if specular > 0.0:
            # Named as the running Blender names the socket.
            specular_name = getattr(find_input(node, *specular_names), "name", specular_names[0])
            self.note(f"Principled specular layer ignored (set {specular_name} 0 for exact Lambert)")
        return EngineMaterial('DIFFUSE', base, emission=emission, **textures)

    def _add_shader(self, node):
        first, second = (self.shader(node.inputs[i]) for i in (0, 1))
        # BSDF + Emission is exact: emission lies on top of the BSDF.
        bsdfs = [m for m in (first, second) if any(m.color)]
        if len(bsdfs) > 1:
            self.note("Add Shader of two BSDFs: kept the first")
        chosen = bsdfs[0] if bsdfs else first
        emission = tuple(np.add(first.emission, second.emission))
        return replace(chosen, emission=emission, notes=[],
                       emission_texture=self.emission_texture_of([(1.0, first), (1.0, second)]))

    def _mix_shader(self, node):
        factor = self.value(node, "Fac", default=0.5)
        first, second = self.shader(node.inputs[1]), self.shader(node.inputs[2])
        if factor <= 0.0:
            return first
        if factor >= 1.0:
            return second
        self.note(f"Mix Shader (factor {factor:.2f}) rendered as its larger part")
        chosen = first if factor < 0.5 else second
        # Emission mixes linearly, so that part stays exact.
        emission = tuple((1 - factor) * np.array(first.emission) + factor * np.array(second.emission))
        return replace(chosen, emission=emission, notes=[],
                       emission_texture=self.emission_texture_of([(1 - factor, first), (factor, second)]))

    def _unsupported(self, node):
        color_socket = find_input(node, "Color", "Base Color")
        color = self.color(node, "Color", "Base Color") if color_socket is not None else DEFAULT_GREY
        self.note(f"{node.bl_label} rendered as diffuse")
        return EngineMaterial('DIFFUSE', color)


def export_material(material, images=None):
    """EngineMaterial for a Blender material (None: an empty slot, default grey); its textures'
    images go into `images` (an ImageTable shared by the export; by default a table of its own)."""
    if material is None:
        return EngineMaterial()
    reader = _MaterialReader(material, images if images is not None else ImageTable(ExportReport()))
    tree = material.node_tree if uses_nodes(material) else None
    output = output_node(tree, 'OUTPUT_MATERIAL')
    if output is None:
        # No node tree (classic materials, Blender < 5): Cycles uses the viewport colour.
        result = EngineMaterial('DIFFUSE', tuple(material.diffuse_color)[:3])
    else:
        result = reader.shader(find_input(output, "Surface"))
        for socket_name, what in (("Volume", "volume"), ("Displacement", "displacement")):
            socket = find_input(output, socket_name)
            if socket is not None and socket.is_linked:
                reader.note(f"{what} ignored")
    result.color = tuple(float(np.clip(c, 0.0, 1.0)) for c in result.color)
    result.emission = tuple(float(max(c, 0.0)) for c in result.emission)
    result.notes = reader.notes
    return result
