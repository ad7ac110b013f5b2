"""Materials: a Blender material (its Cycles surface node tree) to the engine's lobes.

The engine renders a material as Cycles does: a short list of weighted lobes
(closures) plus two-sided emission. Lobes: Lambert or Oren-Nayar diffuse, GGX reflection
with a constant colour (Glossy BSDF, any roughness; 0 is a mirror), GGX with
the F82-tint Fresnel (Principled metallic), the Principled dielectric
specular layered over its diffuse base (Fresnel from IOR and Specular IOR
Level, energy-conserving layering as in Cycles 4.x), and glass (GGX reflection and refraction, any roughness). Mix
and Add shaders of these are exact: their lobes are weighted and summed.
Node groups are read through. Anything else becomes the nearest of these, noted in the
ExportReport so the user gets one summary warning naming the material and what was approximated.

Alpha cutouts: a material whose surface is a Mix Shader of a white Transparent BSDF (first)
and another shader, or a Principled BSDF with an Alpha below 1, has an opacity, the probability
that a ray stops at it (the factor, the Alpha: a constant, an Image Texture's Alpha or Color,
or their product). The engine lets camera rays, photons and shadow rays through by it, as Cycles
does. Inside a Mix or Add Shader (or on an emitting material) the opacity becomes its exact sum
instead: the lobes weighted by it plus a Transparent lobe (glass of IOR 1) weighted by the rest;
shadow rays stop there, so the light through it comes by photons. A Surface left unlinked beside
a Volume renders the object fully transparent, as Cycles does when the volume is ignored.

Image Texture nodes (on the active render UV map, directly or through a UV Map
or Mapping node) are textures of the Base Color / Color of diffuse, glossy,
metal and glass lobes, of the emission and of a Mix Shader's factor (its
luminance), of the roughness and the metallic; elsewhere (the specular tint, ...)
they are replaced by their average colour or the socket's value. Other node trees on
those sockets, and on a BSDF's Normal, are compiled into shader-node programs
(node_program.py) that the engine evaluates per point.
"""
import math
from dataclasses import dataclass, field, replace
from typing import Optional

import numpy as np

from ..native_module import import_native
from .color import blackbody_color
from .image import ALPHA, ImageTable
from .node_program import ProgramRef, compile_displacement, compile_socket
from .nodes import find_input, output_node, uses_nodes
from .report import ExportReport
from .shader_tree import REC709, ShaderTreeReader, TextureRef, socket_color, socket_float

DEFAULT_GREY = (0.8, 0.8, 0.8)  # Cycles' surface for objects without a material
_SEPARATE_RGB = ('SEPARATE_COLOR', 'SEPRGB')  # Separate Color (3.3+; its RGB mode) and Separate RGB
_CHANNELS = {"Red": 0, "Green": 1, "Blue": 2, "R": 0, "G": 1, "B": 2}  # their outputs, to channels
# Sources that a socket's own reading handles without a program: constants, an image, a blackbody.
_NOT_PROGRAMS = ('TEX_IMAGE', 'RGB', 'VALUE', 'BLACKBODY')
# What the exporter takes as a program's value where one number is needed (a lobe's colour or
# roughness, a Mix factor's): not an average, a stand-in. The engine reads the program at every
# point, and uses this only to know that the lobe may reflect, and where a second per-point value
# meets it (noted there).
PROGRAM_STAND_IN = 0.5


@dataclass
class EngineLobe:
    kind: str = 'DIFFUSE'              # 'DIFFUSE' | 'GLOSSY' | 'METAL' | 'SPECULAR' | 'GLASS'
    weight: tuple = (1.0, 1.0, 1.0)    # the closure weight (mix factors, Principled component weights)
    color: tuple = DEFAULT_GREY        # albedo; Glossy colour; metal or specular F0; glass transmission tint
    tint: tuple = (1.0, 1.0, 1.0)      # metal: the F82 tint; glass: the reflection tint
    roughness: float = 0.0             # Blender roughness (alpha = roughness^2; diffuse: Oren-Nayar, 0 Lambert)
    ior: float = 1.45                  # specular (the IOR its F0 implies) and glass
    layer: int = -1                    # a diffuse base: the index of the specular lobe above it
    textured: str = 'NONE'             # native LOBE_TEXTURED: colours from the material's color_texture (diffuse, glass)
    mix: str = 'NONE'                  # native LOBE_MIX: a part of a Mix Shader whose factor is the mix_texture
    roughness_textured: bool = False   # roughness from the material's roughness_texture (roughness: its average)

    def scaled(self, factor):
        return replace(self, weight=tuple(float(w * factor) for w in self.weight))


@dataclass
class EngineMaterial:
    lobes: list = field(default_factory=lambda: [EngineLobe()])
    emission: tuple = (0.0, 0.0, 0.0)         # radiance, W/(m^2 sr)
    # Textures (TextureRef: an image; ProgramRef: a shader-node program) replacing the textured lobes'
    # colours / the emission per point (the lobes' colours and the emission then hold their averages).
    color_texture: Optional[TextureRef] = None
    emission_texture: Optional[TextureRef] = None
    mix_texture: Optional[TextureRef] = None  # a Mix Shader's factor (its luminance), per point
    mix_average: float = 0.5                  # that factor's average over the image
    roughness_texture: Optional[TextureRef] = None  # the roughness of the lobes that say so (luminance), per point
    # Alpha cutout: a ray stops at the surface with probability opacity, times the opacity texture's luminance
    # per point when there is one (opacity_average: their product's average over the image).
    opacity: float = 1.0
    opacity_texture: Optional[TextureRef] = None
    opacity_average: float = 1.0
    # The shading normal of every lobe, per point: the program of the BSDFs' Normal (a Normal Map node), or of
    # the Material Output's Displacement (normal_first: then the other programs read it too, as in Cycles).
    normal_texture: Optional[ProgramRef] = None
    normal_first: bool = False
    notes: list = field(default_factory=list)  # what was approximated

    def _textures(self):
        return (self.color_texture, self.emission_texture, self.mix_texture, self.roughness_texture,
                self.opacity_texture, self.normal_texture)

    def reads_tangents(self):
        """Whether a program of it has a tangent-space Normal Map (which reads the UV map's tangents)."""
        return any(isinstance(t, ProgramRef) and t.reads_tangents() for t in self._textures())

    def attribute_names(self):
        """The names of the mesh attributes its programs read ('': the mesh's render color attribute)."""
        return set().union(*(t.attribute_names() for t in self._textures() if isinstance(t, ProgramRef)))

    def object_attributes(self):
        """The (type, name) of the Object, Instancer and View Layer attributes its programs read."""
        return set().union(*(t.object_attributes() for t in self._textures() if isinstance(t, ProgramRef)))

    def reads_uv(self):
        """Whether some texture of it reads the UV map (an image, or a program's UV coordinates)."""
        return any(t is not None and (not isinstance(t, ProgramRef) or t.reads_uv() or t.reads_tangents())
                   for t in self._textures())

    def cuts(self):
        """Whether rays pass through it at random (an alpha cutout)."""
        return self.opacity < 1.0 or self.opacity_texture is not None

    def clear(self):
        """Whether it is nothing but a white Transparent BSDF: every ray passes."""
        return not self.lobes and not any(self.emission) and self.opacity == 0.0 and self.opacity_texture is None

    def with_opacity(self, factor, texture=None, average=None):
        """This material cut out further: opacity times `factor` (times `texture` per point, whose average
        times factor is `average`). A second texture is for the caller to replace by its average."""
        average = factor if average is None else average
        return replace(self, opacity=self.opacity * factor, opacity_texture=texture or self.opacity_texture,
                       opacity_average=self.opacity_average * average)


TRANSPARENT_LOBE = dict(kind='GLASS', color=(1.0, 1.0, 1.0), tint=(1.0, 1.0, 1.0), ior=1.0)  # passes, unbent


def _opaque_sum(material):
    """A cutout as the exact sum Cycles builds: its lobes and emission weighted by its (average) opacity,
    plus a Transparent lobe weighing the rest; it no longer cuts."""
    a = material.opacity_average
    lobes = [lobe.scaled(a) for lobe in material.lobes]
    if a < 1.0:
        lobes.append(EngineLobe(weight=(1.0 - a,) * 3, **TRANSPARENT_LOBE))
    emission_texture = material.emission_texture  # the engine reads it instead of the emission
    if emission_texture is not None:
        emission_texture = replace(emission_texture, scale=tuple(a * s for s in emission_texture.scale))
    return replace(material, lobes=lobes, emission=tuple(a * c for c in material.emission),
                   emission_texture=emission_texture, opacity=1.0, opacity_texture=None, opacity_average=1.0)


def _black():
    """What an unplugged output renders: nothing (Cycles shows black)."""
    return EngineMaterial(lobes=[])


def _clear():
    """Nothing at all: every ray passes (a white Transparent BSDF, a volume-only object here)."""
    return EngineMaterial(lobes=[], opacity=0.0, opacity_average=0.0)


def _one(kind, color, **fields):
    return EngineMaterial(lobes=[EngineLobe(kind, color=tuple(color), **fields)])


def _f0_from_ior(ior):
    return ((ior - 1.0) / (ior + 1.0)) ** 2


def _ior_from_f0(f0):
    root = math.sqrt(min(max(f0, 0.0), 0.99))
    return (1.0 + root) / (1.0 - root)


def principled_specular_ior(ior, level):
    """The IOR of the Principled specular layer (Cycles 4.x): Specular IOR
    Level scales F0 by 2 level, 0.5 leaves the IOR as it is."""
    if level == 0.5:
        return ior
    eta = _ior_from_f0(_f0_from_ior(ior) * 2.0 * level)
    return 1.0 / eta if ior < 1.0 else eta


class _MaterialReader(ShaderTreeReader):
    """Walks one material's surface tree into lobes (ShaderTreeReader: links, notes, textures)."""

    def __init__(self, material, images):
        super().__init__(images)
        self.material = material

    # -- socket values --------------------------------------------------------
    def color(self, node, *names, default=(0.8, 0.8, 0.8)):
        socket = find_input(node, *names)
        if socket is None:
            return tuple(default)
        socket, source, path = self.resolve(socket)
        if socket is None:  # a group without an output: nothing
            return (0.0, 0.0, 0.0)
        if source is None:
            return socket_color(socket)
        source_node, _ = source
        if source_node.type == 'BLACKBODY':
            with self.within(path):
                temperature, linked, _ = self.resolve(find_input(source_node, "Temperature"))
            if temperature is not None and linked is None:
                return tuple(blackbody_color(socket_float(temperature)))
        if source_node.type in ('RGB', 'VALUE'):
            return socket_color(source_node.outputs[0])
        if source_node.type == 'TEX_IMAGE':
            with self.within(path):
                value = self._image_average(source_node, source[1], socket, as_color=True)
            return value if len(value) == 3 else (value[0],) * 3
        value = socket_color(socket)
        self.note(f"{source_node.bl_label} on {socket.name} replaced by the socket's value "
                  f"({', '.join(f'{c:.3g}' for c in value)})")
        return value

    def _image_average(self, node, output, socket, as_color):
        """An Image Texture's output averaged over the image (noted): its colour (3,), or its alpha (1,),
        for a colour socket (as_color) or a float one, where a colour becomes its luminance as Blender
        converts it."""
        index = self.texture(node).image
        if output.name == "Alpha":
            value = (float(self.images.alpha_average(index)),)
            self.note(f"image texture's Alpha on {socket.name} replaced by its average ({value[0]:.3g})")
        elif as_color:
            value = tuple(float(c) for c in self.images.average(index))
            self.note(f"image texture on {socket.name} replaced by its average colour "
                      f"({', '.join(f'{c:.3g}' for c in value)})")
        else:
            value = (float(np.dot(self.images.average(index), REC709)),)
            self.note(f"image texture on {socket.name} replaced by its average ({value[0]:.3g})")
        return value

    def program(self, socket, as_float):
        """ProgramRef of a socket that a node tree computes (not an image or a constant alone), or None:
        then the socket is read as before, with the node the programs lack named (noted)."""
        _, source, _ = self.resolve(socket)
        if source is None or source[0].type in _NOT_PROGRAMS:
            return None
        return compile_socket(self, socket, as_float)

    def textured_color(self, node, *names, default=(0.8, 0.8, 0.8)):
        """(colour, TextureRef, ProgramRef or None): an Image Texture's Color output on the socket
        becomes a texture, the colour its average; a tree of nodes a program; anything else is color()."""
        socket = find_input(node, *names)
        _, source, path = self.resolve(socket)
        program = self.program(socket, as_float=False) if socket is not None else None
        if program is not None:
            return (PROGRAM_STAND_IN,) * 3, program
        if source is None or source[0].type != 'TEX_IMAGE' or source[1].name != "Color":
            return self.color(node, *names, default=default), None
        with self.within(path):
            texture = self.texture(source[0])
        return tuple(float(c) for c in self.images.average(texture.image)), texture

    def emission_texture_of(self, parts):
        """The emission texture of a sum of weighted shaders [(EngineMaterial, weight)]: that of the
        only emitting part, scaled by its weight; None (the average, noted) if it is mixed with others."""
        emitting = [(w, m) for m, w in parts if w > 0 and any(c > 0 for c in m.emission)]
        textured = [(w, m) for w, m in emitting if m.emission_texture is not None]
        if not textured:
            return None
        if len(emitting) == 1:
            weight, m = textured[0]
            return replace(m.emission_texture, scale=tuple(weight * s for s in m.emission_texture.scale))
        self.note("textured emission mixed with another emission replaced by its average")
        return None

    def textured_value(self, node, *names, default=0.0, programs=True):
        """(value in [0, 1], TextureRef, ProgramRef or None): an image on the socket (_value_texture)
        becomes a texture of the value, the value its average; a tree of nodes a program (`programs`);
        anything else is value()."""
        socket = find_input(node, *names)
        found = self._value_texture(socket)
        if found is None and programs and socket is not None:
            program = self.program(socket, as_float=True)
            found = None if program is None else (program, PROGRAM_STAND_IN)
        if found is not None:
            texture, value = found
        else:
            value, texture = self.value(node, *names, default=default), None
        return min(max(value, 0.0), 1.0), texture

    def _value_texture(self, socket):
        """(TextureRef, its average) of an image feeding a float socket per point, or None: an Image
        Texture's Color (its luminance per point, as Blender converts a colour on a float socket), its Alpha,
        or one channel of its colour through Separate Color (a packed map: glTF's roughness in G, metallic
        in B)."""
        _, source, path = self.resolve(socket)
        if source is not None and source[0].type == 'TEX_IMAGE' and source[1].name == "Alpha":
            with self.within(path):
                texture = self.texture(source[0], ALPHA)
            return texture, float(np.dot(self.images.average(texture.image), REC709))
        channel = None
        if (source is not None and source[0].type in _SEPARATE_RGB and source[1].name in _CHANNELS
                and getattr(source[0], "mode", 'RGB') == 'RGB'):
            channel = _CHANNELS[source[1].name]
            with self.within(path):
                _, source, path = self.resolve(source[0].inputs[0])
        if source is None or source[0].type != 'TEX_IMAGE' or source[1].name != "Color":
            return None
        with self.within(path):
            texture = self.texture(source[0], channel)
        return texture, float(np.dot(self.images.average(texture.image), REC709))

    def value(self, node, *names, default=0.0):
        socket = find_input(node, *names)
        if socket is None:
            return default
        socket, source, path = self.resolve(socket)
        if socket is None:  # a group without an output: nothing
            return 0.0
        if source is not None:
            source_node, output = source
            if source_node.type in ('VALUE', 'RGB'):
                return socket_float(source_node.outputs[0])
            if source_node.type == 'TEX_IMAGE':
                with self.within(path):
                    return self._image_average(source_node, output, socket, as_color=False)[0]
            self.note(f"{source_node.bl_label} on {socket.name} replaced by the socket's value "
                      f"({socket_float(socket):.3g})")
        return socket_float(socket)

    # -- shaders --------------------------------------------------------------
    def shader(self, socket):
        """EngineMaterial for the shader plugged into a socket (read within self._path)."""
        _, source, path = self.resolve(socket)
        if source is None:
            return _black()
        node, _ = source
        with self.within(path):
            handler = getattr(self, "_" + node.type.lower(), None)
            if handler is None:
                return self._unsupported(node)
            material = handler(node)
            normal_socket = find_input(node, "Normal")
            _, normal, _ = self.resolve(normal_socket)
            if normal is not None and material.lobes:
                program = compile_socket(self, normal_socket, as_float=False, want='VECTOR')
                if program is not None:
                    material = replace(material, normal_texture=program)
                else:
                    self.note(f"{normal[0].bl_label} on {node.bl_label}'s Normal ignored")
            return material

    def displaced(self, material, socket):
        """The material with the Material Output's Displacement as Cycles renders it by the material's
        displacement method: Bump Only as bump mapping of the shading normal; the true displacement of
        the other two methods moves the mesh, which the engine does not (noted: bump mapping instead)."""
        if not material.lobes:
            return material
        method = _displacement_method(self.material)
        if method != 'BUMP':
            self.note("true displacement not done: bump mapping from the displacement instead")
        if material.normal_texture is not None:
            self.note("displacement ignored: the BSDF's own Normal input is its shading normal")
            return material
        program = compile_displacement(self, socket)
        return material if program is None else replace(material, normal_texture=program, normal_first=True)

    def _bsdf_diffuse(self, node):
        # Roughness above 0 is Cycles' Oren-Nayar lobe (the engine's DIFFUSE with that roughness).
        roughness = min(max(self.value(node, "Roughness"), 0.0), 1.0)
        color, texture = self.textured_color(node, "Color")
        return self._textured(_one('DIFFUSE', color, roughness=roughness, textured='COLOR' if texture else 'NONE'),
                              texture)

    def _bsdf_glossy(self, node):
        roughness, rough_texture = self.textured_value(node, "Roughness", default=0.0)
        color, texture = self.textured_color(node, "Color")
        distribution = getattr(node, "distribution", 'MULTI_GGX')
        if distribution != 'MULTI_GGX' and roughness > 0.0:
            # GGX without compensation is darker at high roughness; Beckmann and
            # Ashikhmin-Shirley are other lobe shapes.
            self.note(f"Glossy distribution {distribution} rendered as Multiscatter GGX")
        if self.value(node, "Anisotropy") != 0.0:
            self.note("anisotropic Glossy rendered as isotropic")
        glossy = _one('GLOSSY', color, roughness=roughness, textured='COLOR' if texture else 'NONE',
                      roughness_textured=rough_texture is not None)
        return self._rough(self._textured(glossy, texture), rough_texture)

    _bsdf_anisotropic = _bsdf_glossy  # Blender < 4.0 names Glossy with anisotropy so

    def _bsdf_glass(self, node):
        distribution = getattr(node, "distribution", 'MULTI_GGX')
        roughness, rough_texture = self.textured_value(node, "Roughness", default=0.0)
        if distribution not in ('MULTI_GGX', 'SHARP') and roughness > 0.0:
            self.note(f"Glass distribution {distribution} rendered as Multiscatter GGX")
        color, texture = self.textured_color(node, "Color", default=(1, 1, 1))
        glass = _one('GLASS', color, tint=tuple(color), ior=self.value(node, "IOR", default=1.45), roughness=roughness,
                     textured='COLOR_AND_TINT' if texture else 'NONE', roughness_textured=rough_texture is not None)
        return self._rough(self._textured(glass, texture), rough_texture)

    def _bsdf_refraction(self, node):
        self.note("Refraction BSDF rendered as glass with Fresnel reflection")
        return self._bsdf_glass(node)

    def _bsdf_transparent(self, node):
        color = self.color(node, "Color", default=(1, 1, 1))
        if all(abs(c - 1.0) < 1e-6 for c in color):
            return _clear()  # white: a cutout's hole
        # Glass of IOR 1 reflects nothing and bends nothing: exactly transparent, tinted.
        return _one('GLASS', color, tint=tuple(color), ior=1.0)

    def _emission(self, node):
        color, texture = self.textured_color(node, "Color", default=(1, 1, 1))
        strength = self.value(node, "Strength", default=1.0)
        if texture is not None:
            texture = replace(texture, scale=(strength,) * 3)
        return EngineMaterial(lobes=[], emission=tuple(np.array(color) * strength), emission_texture=texture)

    def _bsdf_principled(self, node):
        """Cycles 4.x's Principled BSDF: metallic over everything, then
        transmission, then the dielectric specular layered over the diffuse base."""
        base, base_texture = self.textured_color(node, "Base Color")
        base = tuple(min(max(c, 0.0), 1.0) for c in base)
        diffuse_roughness = min(max(self.value(node, "Diffuse Roughness"), 0.0), 1.0)  # Blender 4.3+: Oren-Nayar
        metallic, metallic_texture = self.textured_value(node, "Metallic")
        roughness, rough_texture = self.textured_value(node, "Roughness", default=0.5)
        rough = rough_texture is not None
        transmission = min(max(self.value(node, "Transmission Weight", "Transmission"), 0.0), 1.0)
        ior = max(self.value(node, "IOR", default=1.45), 1e-5)
        # 'Specular IOR Level' (4.0+) and 'Specular' (before) both default to 0.5 and
        # mean "no specular layer" at 0.
        level = max(self.value(node, "Specular IOR Level", "Specular", default=0.5), 0.0)
        if find_input(node, "Specular IOR Level") is None and level > 0.0 and metallic < 1.0:
            # Blender 3.x's Principled BSDF (its socket 'Specular') is another model (F0 = 0.08 Specular,
            # whatever the IOR): read as 4.x's level, which it becomes when a file is opened in 4.x.
            self.note(f"Principled BSDF of Blender 3.x (Specular {level:.2f}) rendered as Blender 4's: exact "
                      "materials need Blender 4.0 or later")
        emission_color, emission_texture = self.textured_color(node, "Emission Color", "Emission", default=(0, 0, 0))
        emission_strength = self.value(node, "Emission Strength", default=1.0)
        emission = tuple(np.array(emission_color) * emission_strength)
        if emission_texture is not None:
            emission_texture = replace(emission_texture, scale=(emission_strength,) * 3)

        for label, names in (("coat", ("Coat Weight", "Clearcoat")),
                             ("sheen", ("Sheen Weight", "Sheen")),
                             ("subsurface", ("Subsurface Weight", "Subsurface")),
                             ("thin film", ("Thin Film Thickness",))):
            if self.value(node, *names) > 0.0:
                self.note(f"Principled {label} ignored")
        # Cutouts are read where rays are traced, from images only: no program on the Alpha.
        alpha, alpha_texture = self.textured_value(node, "Alpha", default=1.0, programs=False)
        if self.value(node, "Anisotropic") != 0.0:
            self.note("anisotropic Principled rendered as isotropic")

        tint = (1.0, 1.0, 1.0)
        tint_socket = find_input(node, "Specular Tint")  # the node's own: a colour from Blender 4.0
        if tint_socket is not None and tint_socket.type == 'RGBA':
            tint = tuple(max(c, 0.0) for c in self.color(node, "Specular Tint", default=tint))
        elif tint_socket is not None and self.value(node, "Specular Tint") > 0.0:
            # Before Blender 4.0 Specular Tint was a float of another model.
            self.note("Principled Specular Tint (Blender 3.x) ignored")

        average_metallic = metallic
        if metallic_texture is not None:
            # Metallic per point is a Mix of the metal (factor t) and the rest (1 - t): both are built at
            # full weight, and the texture weighs them.
            metallic = 1.0
        lobes = []
        weight = 1.0
        textured = 'NONE' if base_texture is None else None  # per lobe below
        if metallic > 0.0:
            lobes.append(EngineLobe('METAL', (metallic,) * 3, base, tuple(min(c, 1.0) for c in tint), roughness,
                                    textured=textured or 'COLOR', roughness_textured=rough))
            weight *= 1.0 - metallic if metallic_texture is None else 1.0
        if transmission > 0.0 and weight > 0.0:
            if tint != (1.0, 1.0, 1.0):
                self.note("Principled Specular Tint ignored on the transmission")
            # Light crosses the surface twice: each crossing takes the square root of the colour.
            lobes.append(EngineLobe('GLASS', (weight * transmission,) * 3, tuple(math.sqrt(c) for c in base),
                                    (1.0, 1.0, 1.0), roughness, ior, textured=textured or 'COLOR_SQRT',
                                    roughness_textured=rough))
            weight *= 1.0 - transmission
        if weight > 0.0:
            eta = principled_specular_ior(ior, level)
            layer = -1
            if eta != 1.0:
                f0 = _f0_from_ior(eta)
                layer = len(lobes)
                lobes.append(EngineLobe('SPECULAR', (weight,) * 3, tuple(min(f0 * t, 1.0) for t in tint),
                                        (1.0, 1.0, 1.0), roughness, eta, roughness_textured=rough))
            lobes.append(EngineLobe('DIFFUSE', (weight,) * 3, base, roughness=diffuse_roughness, layer=layer,
                                    textured=textured or 'COLOR'))
        material = EngineMaterial(lobes=lobes, emission=emission, emission_texture=emission_texture)
        if metallic_texture is not None:
            lobes = [replace(lobe, mix='FACTOR' if i == 0 else 'ONE_MINUS_FACTOR') for i, lobe in enumerate(lobes)]
            material = replace(material, lobes=lobes, mix_texture=metallic_texture, mix_average=average_metallic)
        if alpha_texture is not None:
            material = material.with_opacity(1.0, alpha_texture, alpha)
        elif alpha < 1.0:
            material = material.with_opacity(alpha)
        return self._rough(self._textured(material, base_texture), rough_texture)

    @staticmethod
    def _rough(material, texture):
        """The material with its roughness texture, if any of its lobes reads it."""
        if texture is None or not any(lobe.roughness_textured for lobe in material.lobes):
            return material
        return replace(material, roughness_texture=texture)

    @staticmethod
    def _textured(material, texture):
        """The material with its colour texture, if any of its lobes reads it."""
        if texture is None or all(lobe.textured == 'NONE' for lobe in material.lobes):
            return material
        return replace(material, color_texture=texture)

    # The per-point textures a material has at most one of, and what is said when a sum meets a second.
    _ONE_PER_MATERIAL = (
        ("normal_texture", "two shaders of different Normal inputs mixed: the first one's normal used for both"),
        ("roughness_texture", "two roughness textures mixed: the second replaced by its average"),
        ("mix_texture", "two textured Mix Shaders added: the second's factor replaced by its average"),
        ("color_texture", "two image textures mixed: the second replaced by its average colour"),
    )

    def _combined(self, parts):
        """The lobes of weighted materials, summed (layer indices follow their lobes). One texture of
        each kind per material: a second, different one is replaced by its average."""
        lobes = []
        kept = {name: None for name, _ in self._ONE_PER_MATERIAL}
        mix_average = 0.5
        parts = [(self.summable(material), factor) for material, factor in parts]
        for material, factor in parts:
            offset = len(lobes)
            keeps = {}
            for name, note in self._ONE_PER_MATERIAL:
                own = getattr(material, name)
                keeps[name] = own is None or kept[name] in (None, own)
                if own is not None and keeps[name]:
                    kept[name] = own
                    if name == "mix_texture":
                        mix_average = material.mix_average
                elif not keeps[name]:
                    self.note(note)
            for lobe in material.lobes:
                moved = lobe.scaled(factor)
                if lobe.layer >= 0:
                    moved = replace(moved, layer=lobe.layer + offset)
                if not keeps["color_texture"]:
                    moved = replace(moved, textured='NONE')
                if not keeps["roughness_texture"]:
                    moved = replace(moved, roughness_textured=False)
                if not keeps["mix_texture"] and lobe.mix != 'NONE':
                    share = material.mix_average if lobe.mix == 'FACTOR' else 1.0 - material.mix_average
                    moved = replace(moved.scaled(share), mix='NONE')
                lobes.append(moved)
        if kept["normal_texture"] is not None and any(m.lobes and m.normal_texture is None for m, _ in parts):
            self.note("one shader's Normal given to the others it is mixed with (the engine keeps one per material)")
        emission = tuple(float(sum(f * m.emission[k] for m, f in parts)) for k in range(3))
        return EngineMaterial(lobes=lobes, emission=emission, emission_texture=self.emission_texture_of(parts),
                              mix_average=mix_average, **kept)

    def summable(self, material):
        """A material as a part of a sum: a cutout becomes its exact sum with a Transparent lobe (the
        engine cuts whole materials only), its opacity texture replaced by its average (noted)."""
        if not material.cuts():
            return material
        if material.opacity_texture is not None:
            self.note(f"alpha texture inside a Mix or Add Shader replaced by its average "
                      f"({material.opacity_average:.3g}): shadows through it are not cut out")
        return _opaque_sum(material)

    def _add_shader(self, node):
        first, second = (self.shader(node.inputs[i]) for i in (0, 1))
        return self._combined([(first, 1.0), (second, 1.0)])

    def _mix_shader(self, node):
        first, second = self.shader(node.inputs[1]), self.shader(node.inputs[2])
        found = self._value_texture(find_input(node, "Fac"))
        cutout = self._cutout_mix(first, second, node, found)
        if cutout is not None:
            return cutout
        if found is None:  # a factor from nodes (Fresnel, Layer Weight, a ramped texture) per point
            program = self.program(find_input(node, "Fac"), as_float=True)
            found = None if program is None else (program, PROGRAM_STAND_IN)
        if found is not None:
            texture, average = found
            if first.mix_texture is None and second.mix_texture is None:
                return self._mixed_by_texture(first, second, texture, average)
            self.note("a textured Mix Shader inside another replaced by its average factor")
            factor = average
        else:
            factor = self.value(node, "Fac", default=0.5)
        factor = min(max(factor, 0.0), 1.0)
        parts = [(m, f) for m, f in ((first, 1.0 - factor), (second, factor)) if f > 0.0]
        return self._combined(parts)

    def _cutout_mix(self, first, second, node, found):
        """A Mix Shader of a white Transparent BSDF and another shader: that shader cut out by the
        factor (1 - factor when the Transparent BSDF is second); None for any other Mix."""
        if first.clear() == second.clear():
            return None
        if found is None:
            factor = min(max(self.value(node, "Fac", default=0.5), 0.0), 1.0)
            return (second.with_opacity(factor) if first.clear() else first.with_opacity(1.0 - factor))
        texture, average = found
        if second.clear():
            self.note("a Transparent BSDF as the second shader of a textured Mix Shader is a Transparent "
                      "lobe: shadows through it are not cut out (make it the first shader)")
            return None
        if second.opacity_texture is not None:
            self.note("an alpha texture under a textured Mix Shader beside a Transparent BSDF: the Mix's "
                      "factor replaced by its average")
            return second.with_opacity(average)
        return second.with_opacity(1.0, texture, average)

    def _mixed_by_texture(self, first, second, texture, average):
        """A Mix Shader whose factor is an image: the first shader's lobes weigh 1 - t, the second's t, t
        read per point. Emission mixes at the image's average factor (noted when there is any)."""
        # Cutouts as their sums first: the split below counts each shader's lobes, Transparent one included.
        first, second = self.summable(first), self.summable(second)
        combined = self._combined([(first, 1.0), (second, 1.0)])
        lobes = [replace(lobe, mix='ONE_MINUS_FACTOR' if i < len(first.lobes) else 'FACTOR')
                 for i, lobe in enumerate(combined.lobes)]
        emission = tuple(float((1 - average) * a + average * b) for a, b in zip(first.emission, second.emission))
        if any(emission):
            self.note("emission under a textured Mix Shader mixed at the image's average factor")
        return replace(combined, lobes=lobes, emission=emission, emission_texture=None, mix_texture=texture,
                       mix_average=average)

    def _unsupported(self, node):
        color_socket = find_input(node, "Color", "Base Color")
        color = self.color(node, "Color", "Base Color") if color_socket is not None else DEFAULT_GREY
        tree = getattr(node, "node_tree", None)
        what = f"node group '{tree.name}'" if node.type == 'GROUP' and tree is not None else node.bl_label
        self.note(f"{what} rendered as diffuse")
        return _one('DIFFUSE', color)


def _keep_lobes(result, kept):
    """The material with only the lobes of indices `kept`; a base whose layer
    went loses its layering."""
    position = {old: new for new, old in enumerate(kept)}
    lobes = [replace(result.lobes[i], layer=position.get(result.lobes[i].layer, -1)) for i in kept]
    return replace(result, lobes=lobes)


def _within_lobe_limit(result, note):
    """Lobes that weigh something, at most the engine's lobes per material: the heaviest."""
    kept = [i for i, lobe in enumerate(result.lobes) if max(lobe.weight) > 0.0]
    max_lobes = import_native().MAX_LOBES
    if len(kept) > max_lobes:
        note(f"more than {max_lobes} BSDFs mixed: kept the {max_lobes} of largest weight")
        kept = sorted(sorted(kept, key=lambda i: -max(result.lobes[i].weight))[:max_lobes])
    return _keep_lobes(result, kept)


def _displacement_method(material):
    """'BUMP', 'DISPLACEMENT' or 'BOTH': Material.displacement_method (Blender 4.1+), before that Cycles'
    material settings; Bump Only, the default, where neither is there."""
    method = getattr(material, "displacement_method", None)
    if method is None:
        method = getattr(getattr(material, "cycles", None), "displacement_method", 'BUMP')
    return method


def export_material(material, images=None):
    """EngineMaterial for a Blender material (None: an empty slot, default grey); its textures'
    images go into `images` (an ImageTable shared by the export; by default a table of its own)."""
    if material is None:
        return EngineMaterial()
    reader = _MaterialReader(material, images if images is not None else ImageTable(ExportReport()))
    tree = material.node_tree if uses_nodes(material) else None
    output = output_node(tree, 'OUTPUT_MATERIAL')
    if tree is None:
        # No node tree (classic materials, Blender < 5): Cycles uses the viewport colour.
        result = _one('DIFFUSE', tuple(material.diffuse_color)[:3])
    elif output is None:
        # A node tree without a Material Output (or an empty one): Cycles renders no surface, black.
        reader.note("no Material Output node: black, as Cycles renders it")
        result = _black()
    else:
        surface, volume = (find_input(output, name) for name in ("Surface", "Volume"))
        if surface is not None and not surface.is_linked and volume is not None and volume.is_linked:
            # Cycles renders a volume-only object as its volume, with no surface: without volumes, nothing.
            reader.note("volume ignored: the object is left out (transparent)")
            result = _clear()
        else:
            result = reader.shader(surface)
            if volume is not None and volume.is_linked:
                reader.note("volume ignored")
        displacement = find_input(output, "Displacement")
        if displacement is not None and displacement.is_linked:
            result = reader.displaced(result, displacement)
        if result.cuts() and any(result.emission):
            # Light samples of an emitter see it whole: its emission must not be cut out at random.
            result = reader.summable(result)
    result = _within_lobe_limit(result, reader.note)
    if result.color_texture is not None and all(lobe.textured == 'NONE' for lobe in result.lobes):
        result = replace(result, color_texture=None)
    if result.roughness_texture is not None and not any(lobe.roughness_textured for lobe in result.lobes):
        result = replace(result, roughness_texture=None)
    result.emission = tuple(float(max(c, 0.0)) for c in result.emission)
    result.notes = reader.notes
    return result
