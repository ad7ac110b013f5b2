"""The evaluated scene (a render depsgraph) to the keyword arrays of native.Scene and native.Camera.

Walks `depsgraph.object_instances` once: objects, collection instances,
geometry-nodes and particle instances each with their own world matrix;
geometry shared by instances is read once. Fatal problems (the camera) raise ExportError,
everything else is collected in the ExportReport.
"""
import time
from dataclasses import dataclass, field

import numpy as np

from .. import cryptomatte
from .camera import border_crop, export_camera, render_size
from .geometry_cache import GeometryCache
from .image import ImageTable
from .light import export_light, light_records
from .material import export_material
from .mesh import is_degenerate_matrix, read_mesh, transform_to_world
from .node_program import TABLE_OPS, ProgramRef, program_rows
from .shader_tree import TextureRef
from .object_attributes import AttributeSlots
from .object_visibility import BOUNCE_RAYS, DEFAULT as DEFAULT_VISIBILITY, object_visibility
from .report import ExportReport
from .world import export_world


# Object types with geometry this engine does not render (they get a warning).
NOT_RENDERED_TYPES = {'CURVES': "hair curves", 'POINTCLOUD': "point cloud", 'VOLUME': "volume"}


@dataclass
class ExportedScene:
    scene_arrays: dict              # keywords of native.Scene
    camera_arrays: dict             # keywords of native.Camera
    report: ExportReport
    object_count: int = 0           # mesh instances placed
    triangle_count: int = 0
    light_count: int = 0            # light objects (emissive meshes and world not counted)
    has_emission: bool = False      # emissive materials or a non-black world
    seconds: float = 0.0
    material_names: list = field(default_factory=list)
    # The names behind each Cryptomatte layer's ids ({layer name: set of names}), for its manifest.
    cryptomatte_names: dict = field(default_factory=dict)


class _MaterialTable:
    """Engine materials in order of first use: one entry per Blender material and object visibility
    (the engine keeps visibility per material row), each material read once."""

    def __init__(self, report):
        self.report = report
        self.images = ImageTable(report)
        self.index_of = {}
        self.read = {}  # name -> EngineMaterial
        self.said = set()  # names whose notes are in the report (materials of exported objects)
        self.entries = []
        self.visibility = []
        self.names = []
        self.pass_index = []  # Material > Settings > Pass Index
        self.cryptomatte_name = []  # the name its Cryptomatte id hashes

    def exported(self, material):
        """The EngineMaterial of a Blender material, read once (without an entry: see index())."""
        key = None if material is None else material.original.name_full
        if key not in self.read:
            self.read[key] = export_material(material, self.images)
        return self.read[key]

    def index(self, material, visibility=DEFAULT_VISIBILITY):
        key = None if material is None else material.original.name_full
        if key not in self.said:  # its first entry: its notes are said once
            self.said.add(key)
            for note in self.exported(material).notes:
                self.report.approximate('Material', key, note)
        if (key, visibility) not in self.index_of:
            self.index_of[(key, visibility)] = len(self.entries)
            self.entries.append(self.read[key])
            self.visibility.append(visibility)
            self.names.append(key or "(no material)")
            self.pass_index.append(0 if material is None else material.pass_index)
            self.cryptomatte_name.append(cryptomatte.NO_MATERIAL if material is None else material.original.name)
        return self.index_of[(key, visibility)]

    def arrays(self, native, world_texture=None, attribute_slots=None):
        """(materials, lobes, textures, images and image_pixels of native.Scene; the index of
        world_texture, the world's Environment Texture, among the textures, or -1). attribute_slots:
        (type, name) -> slot of the objects' attributes (AttributeSlots.slots)."""
        if not self.entries:
            self.index(None)
        ids = {name: cryptomatte.id_of(name) for name in set(self.cryptomatte_name)}
        textures = {}  # TextureRef or ProgramRef -> index: one texture per distinct node setting
        for m in self.entries:
            for ref in (m.color_texture, m.emission_texture, m.mix_texture, m.roughness_texture, m.opacity_texture,
                        m.normal_texture):
                if ref is not None:
                    textures.setdefault(ref, len(textures))
                if isinstance(ref, ProgramRef):  # the images its Image nodes read
                    for inner in ref.textures:
                        textures.setdefault(inner, len(textures))
        if world_texture is not None:
            textures.setdefault(world_texture, len(textures))
        lobes = []
        for index, material in enumerate(self.entries):
            first = len(lobes)  # layers index the material's own lobes; the engine's rows are global
            for lobe in material.lobes:
                lobes.append(dict(material=index, kind=getattr(native, "LOBE_" + lobe.kind), weight=lobe.weight,
                                  color=lobe.color, tint=lobe.tint, roughness=lobe.roughness, ior=lobe.ior,
                                  layer=lobe.layer + first if lobe.layer >= 0 else -1,
                                  textured=native.LOBE_TEXTURED[lobe.textured], mix=native.LOBE_MIX[lobe.mix],
                                  roughness_textured=int(lobe.roughness_textured)))
        arrays = dict(
            materials=native.records("material", [
                dict(emission=m.emission, color_texture=textures.get(m.color_texture, -1),
                     emission_texture=textures.get(m.emission_texture, -1),
                     mix_texture=textures.get(m.mix_texture, -1),
                     roughness_texture=textures.get(m.roughness_texture, -1), opacity=m.opacity,
                     opacity_texture=textures.get(m.opacity_texture, -1),
                     normal_texture=textures.get(m.normal_texture, -1), normal_first=int(m.normal_first),
                     visibility=seen.bits(native),
                     holdout=int(seen.holdout), pass_index=pass_index, cryptomatte=ids[name])
                for m, seen, pass_index, name in zip(self.entries, self.visibility, self.pass_index,
                                                     self.cryptomatte_name)]),
            lobes=native.records("lobe", lobes),  # none at all: every material black or only emitting
        )
        if textures:
            # Each image once, however many textures and materials read it (ramps' tables are images).
            used_images = sorted({ref.image for ref in textures if isinstance(ref, TextureRef)} |
                                 {node.reference for ref in textures if isinstance(ref, ProgramRef)
                                  for node in ref.nodes if node.op in TABLE_OPS})
            image_position = {image: i for i, image in enumerate(used_images)}
            nodes = []
            rows = []
            for r in textures:
                if isinstance(r, ProgramRef):
                    first = len(nodes)
                    nodes.extend(program_rows(r, first, native, textures, image_position, attribute_slots or {}))
                    rows.append(dict(image=-1, first_node=first, last_node=len(nodes) - 1, scale=r.scale))
                    continue
                rows.append(dict(image=image_position[r.image], interpolation=getattr(native, r.interpolation),
                                 extension=getattr(native, r.extension), uv_transform=r.uv_transform,
                                 scale=r.scale))
            arrays["textures"] = native.records("texture", rows)
            if nodes:
                arrays["nodes"] = native.records("node", nodes)
            arrays.update(self.images.arrays(used_images, native))
        return arrays, textures.get(world_texture, -1)

    def emits(self, index):
        entry = self.entries[index]
        return any(entry.emission) or entry.emission_texture is not None

    def reads_uv(self, index):
        return self.entries[index].reads_uv()


def texture_space(mesh):
    """(location, size) of a mesh's texture space, which Generated coordinates map to [0, 1]^3 (the
    bounds of the mesh unless the user set it); the unit space for data without one."""
    location = getattr(mesh, "texspace_location", None)
    size = getattr(mesh, "texspace_size", None)
    if location is None or size is None:
        return ((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
    return (tuple(float(c) for c in location), tuple(float(c) for c in size))


def _geometry_key(obj):
    """Instances of the same evaluated geometry share this key (their data is the same block)."""
    data = obj.data
    return data.as_pointer() if data is not None else obj.original.as_pointer()


def _read_object_mesh(obj, tangents=False, colors=None):
    mesh = obj.to_mesh()
    try:
        return read_mesh(mesh, tangents, colors) if mesh is not None else None
    finally:
        obj.to_mesh_clear()


def _flat_corner_normals(positions, triangles):
    """(m, 3, 3) geometric normals of flat triangles, repeated at the three corners."""
    corners = positions[triangles]
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), np.float32(1e-30))
    return np.repeat(normal[:, None, :], 3, axis=1).astype(np.float32)


def object_random(instance, native):
    """Object Info's Random of a depsgraph instance, as Cycles computes it (blender/object.cpp, object.cpp): an
    instance's own random id, or one from the object's name; over 0xFFFFFFFF in float32, so that a ramp of it
    picks the same colour."""
    random_id = instance.random_id if instance.is_instance else native.object_random_id(instance.object.name)
    return float(np.float32(random_id & 0xFFFFFFFF) * (np.float32(1.0) / np.float32(0xFFFFFFFF)))


def export_scene(depsgraph, native, camera_arrays=None, geometry_cache=None):
    """ExportedScene of a render depsgraph; `native` is the adaptive_ppm_native module.

    The viewport passes its own view as `camera_arrays` (native.Camera keywords) instead of
    the scene camera, and a GeometryCache it keeps between exports, so that only meshes whose
    geometry changed are read again."""
    start = time.perf_counter()
    scene = depsgraph.scene
    report = ExportReport()
    materials = _MaterialTable(report)
    geometry = geometry_cache if geometry_cache is not None else GeometryCache()
    geometry.begin_export()
    parts = []            # (world positions, object-local triangle indices, triangle material, world normals, uvs,
                          # world tangents, color attribute)
    objects = []          # per part: its object record (the Object Index pass, Cryptomatte)
    attributes = AttributeSlots(native.OBJECT_ATTRIBUTES)  # per part: its Object, Instancer, View Layer attributes
    crypto_ids = {}       # name -> its Cryptomatte id (instances share names)
    cryptomatte_names = {"CryptoObject": set(), "CryptoAsset": set()}  # and CryptoMaterial, below
    lights = []
    object_count = 0
    view_layer = getattr(depsgraph, "view_layer", None)
    if getattr(scene.render, "use_motion_blur", False):
        report.warn("Motion blur is not rendered: the camera, the objects and the light stay at the frame's instant")

    for instance in depsgraph.object_instances:
        obj = instance.object
        if not instance.show_self:
            continue
        if obj.type == 'LIGHT':
            if obj.data.type != 'POINT' and is_degenerate_matrix(instance.matrix_world):
                report.warn(f"Light '{obj.name}' has a zero scale; skipped")
                continue
            light = export_light(obj.data, instance.matrix_world, report)
            if light is not None:
                lights.append(light)
            continue
        if obj.type in NOT_RENDERED_TYPES:
            report.approximate('Object', obj.name, f"{NOT_RENDERED_TYPES[obj.type]} not rendered")
            continue
        if obj.type != 'MESH':
            # Curves, surfaces, metaballs and text are listed twice: as themselves and, with
            # their evaluated geometry, as a MESH instance (Blender 3.0+); that one is exported.
            continue
        matrix = np.array(instance.matrix_world, dtype=np.float64)
        if is_degenerate_matrix(matrix):
            report.warn(f"Object '{obj.name}' has a zero scale; skipped")
            continue
        slots = [slot.material for slot in obj.material_slots] or [None]
        # Tangent-space normal maps read the UV map's tangents, which only they need.
        tangents = any(materials.exported(m).reads_tangents() for m in slots)
        # Color Attribute and Attribute nodes read one attribute per mesh (the engine keeps one): the first name
        # asked for.
        color_names = sorted(set().union(*(materials.exported(m).attribute_names() for m in slots)))
        colors = color_names[0] if color_names else None
        if len(color_names) > 1:
            report.approximate('Object', obj.name, f"attributes {', '.join(repr(n) for n in color_names)} "
                                                   f"read as {colors!r}: one per mesh")
        key = (_geometry_key(obj), tangents, colors)
        arrays = geometry.get(key, obj.name, lambda: _read_object_mesh(obj, tangents, colors))
        if arrays is not None and arrays.non_finite_vertices:
            report.warn(f"Object '{obj.name}' has {arrays.non_finite_vertices} vertices with "
                        "NaN or infinite coordinates; their faces were left out")
        if arrays is None or len(arrays.triangles) == 0:
            continue
        for system in getattr(obj, "particle_systems", ()):
            if system.settings.type == 'HAIR' and system.settings.render_type == 'PATH':
                report.approximate('Object', obj.name, f"particle hair '{system.name}' not rendered")
        seen = object_visibility(instance, view_layer, report)
        slot_to_material = np.array([materials.index(m, seen) for m in slots], dtype=np.uint32)
        if arrays.tangent_note:
            report.approximate('Object', obj.name, arrays.tangent_note)
        if seen.hidden & BOUNCE_RAYS and any(materials.emits(i) for i in slot_to_material):
            report.approximate('Object', obj.name, "emits light while hidden from diffuse, glossy or transmission "
                                                   "rays: its light reaches every surface all the same")
        triangle_material = slot_to_material[np.clip(arrays.slot_index, 0, len(slots) - 1)]
        positions, triangles, normals, uvs, tangents, colors = transform_to_world(arrays, matrix)
        if uvs is None and any(materials.reads_uv(i) for i in np.unique(triangle_material)):
            report.warn(f"Object '{obj.name}' has no UV map: its image textures show their colour at UV (0, 0), "
                        "as in Cycles")
        parts.append((positions, triangles, triangle_material, normals, uvs, tangents, colors))
        name, asset = obj.name, cryptomatte.asset_name(obj)
        for n in (name, asset):
            if n not in crypto_ids:
                crypto_ids[n] = cryptomatte.id_of(n)
        objects.append(dict(pass_index=obj.pass_index, cryptomatte_object=crypto_ids[name],
                            cryptomatte_asset=crypto_ids[asset], matrix=matrix[:3],
                            texture_space=texture_space(obj.data), color=tuple(obj.color),
                            random=object_random(instance, native)))
        attributes.add_object(set().union(*(materials.exported(m).object_attributes() for m in slots)), instance,
                              view_layer)
        cryptomatte_names["CryptoObject"].add(name)
        cryptomatte_names["CryptoAsset"].add(asset)
        object_count += 1

    geometry.end_export()
    if camera_arrays is None:
        camera_object = scene.camera
        if camera_object is not None:
            camera_object = camera_object.evaluated_get(depsgraph)
        width, height = render_size(scene.render)
        camera_arrays = export_camera(scene, camera_object, report, crop=border_crop(scene.render, width, height))

    if not parts:
        # An empty view layer renders the world, as in Cycles (a background-only layer, or an
        # animation whose objects appear later).
        parts.append((np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32), np.zeros(0, np.uint32), None, None,
                      None, None))

    vertex_offsets = np.cumsum([0] + [len(p[0]) for p in parts[:-1]]).astype(np.uint32)
    scene_arrays = dict(
        positions=np.concatenate([p[0] for p in parts]),
        triangles=np.concatenate([p[1] + offset for p, offset in zip(parts, vertex_offsets)]),
        triangle_material=np.concatenate([p[2] for p in parts]),
    )
    cryptomatte_names["CryptoMaterial"] = set(materials.cryptomatte_name)
    attribute_slots = attributes.slots()
    if attributes.dropped():
        dropped = ", ".join(f"{name!r} ({kind.replace('_', ' ').title()})" for kind, name in attributes.dropped())
        report.warn(f"More than {native.OBJECT_ATTRIBUTES} object attributes read: {dropped} read as 0")
    for index, record in enumerate(objects):
        record["attributes"] = attributes.values(index, attribute_slots)
    if objects:
        scene_arrays["objects"] = native.records("object", objects)
        scene_arrays["triangle_object"] = np.repeat(np.arange(len(objects), dtype=np.uint32),
                                                    [len(p[1]) for p in parts])  # a part per object
    if any(p[3] is not None for p in parts):
        # Some meshes are smooth: every triangle then needs corner normals, flat ones their face normal.
        scene_arrays["corner_normals"] = np.concatenate([
            normals if normals is not None else _flat_corner_normals(positions, triangles)
            for positions, triangles, _, normals, _, _, _ in parts])
    world = export_world(scene.world, materials.images, report, scene.frame_current)
    material_arrays, world_texture = materials.arrays(native, world.texture, attribute_slots)
    scene_arrays.update(material_arrays)
    if "textures" in scene_arrays:
        # Textured materials read the render UV map; meshes without one read (0, 0), as in Cycles.
        scene_arrays["corner_uvs"] = np.concatenate([
            uvs if uvs is not None else np.zeros((len(triangles), 3, 2), np.float32)
            for _, triangles, _, _, uvs, _, _ in parts])
    if any(p[5] is not None for p in parts):
        # Meshes without them read a zero tangent: their normal maps leave the normal as it is, as in Cycles.
        scene_arrays["corner_tangents"] = np.concatenate([
            tangents if tangents is not None else np.zeros((len(triangles), 3, 4), np.float32)
            for _, triangles, _, _, _, tangents, _ in parts])
    if any(p[6] is not None for p in parts):
        # Meshes without the attribute read 0, as in Cycles.
        scene_arrays["corner_colors"] = np.concatenate([
            colors if colors is not None else np.zeros((len(triangles), 3, 4), np.float32)
            for _, triangles, _, _, _, _, colors in parts])
    scene_arrays["lights"] = light_records(lights, native)
    scene_arrays["world"] = native.records("world", [world.record(world_texture)])

    emissive_material = (scene_arrays["materials"]["emission"] > 0).any(axis=1)
    has_emission = bool(emissive_material[scene_arrays["triangle_material"]].any() or world.emits())
    if not lights and not has_emission:
        report.warn("The scene has no light (no lights, emissive materials or world): the image will be black")

    return ExportedScene(
        scene_arrays=scene_arrays,
        camera_arrays=camera_arrays,
        report=report,
        object_count=object_count,
        triangle_count=len(scene_arrays["triangles"]),
        light_count=len(lights),
        has_emission=has_emission,
        seconds=time.perf_counter() - start,
        material_names=list(materials.names),
        cryptomatte_names=cryptomatte_names,
    )
