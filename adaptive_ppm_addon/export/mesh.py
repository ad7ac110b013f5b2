"""Meshes: an evaluated mesh to flat numpy arrays, and its placement in the world.

Reads with foreach_get into arrays of exactly the RNA type (float32, uint32,
int32), which is what keeps 1M triangles under a second (BLENDER-CONVENTIONS).
Newer attribute names are tried first, with fallbacks for Blender 3.4.
"""
from dataclasses import dataclass
from typing import Optional

import numpy as np


@dataclass
class MeshArrays:
    """One mesh in object space."""
    positions: np.ndarray                   # (n, 3) float32
    triangles: np.ndarray                   # (m, 3) uint32 vertex indices
    slot_index: np.ndarray                  # (m,) int32 material slot per triangle
    normals: Optional[np.ndarray]           # (k, 3) float32 shading normals, None when all faces are flat
    normal_index: Optional[np.ndarray]      # (m, 3) index into normals of each triangle corner
    non_finite_vertices: int = 0            # vertices with NaN/inf coordinates (their triangles dropped)
    uvs: Optional[np.ndarray] = None        # (m, 3, 2) float32 active render UV map per corner, None without one
    # (m, 3, 4) float32 the render UV map's tangent and bitangent sign per corner (tangent-space normal
    # maps), None unless asked for and the mesh has UVs
    tangents: Optional[np.ndarray] = None
    tangent_note: str = ""                  # how the tangents were approximated, or ""
    # (m, 3, 4) float32 linear RGBA of a color (or other) attribute per corner, None unless asked for and the
    # mesh has it
    colors: Optional[np.ndarray] = None


def _attribute_array(mesh, name, dtype, components, value_key):
    attribute = mesh.attributes.get(name) if hasattr(mesh, "attributes") else None
    if attribute is None:
        return None
    out = np.empty(len(attribute.data) * components, dtype=dtype)
    attribute.data.foreach_get(value_key, out)
    return out


def read_mesh(mesh, tangents=False, colors=None):
    """MeshArrays of an evaluated Blender mesh; `tangents`: with the render UV map's tangents; `colors`: with
    the attribute of that name ('': the render color attribute), where it has it."""
    mesh.calc_loop_triangles()
    triangle_count = len(mesh.loop_triangles)
    vertex_count = len(mesh.vertices)

    positions = _attribute_array(mesh, "position", np.float32, 3, "vector")
    if positions is None:  # Blender < 3.5
        positions = np.empty(vertex_count * 3, dtype=np.float32)
        mesh.vertices.foreach_get("co", positions)
    positions = positions.reshape(-1, 3)

    corner_loops = np.empty(triangle_count * 3, dtype=np.uint32)
    mesh.loop_triangles.foreach_get("loops", corner_loops)
    corner_vertex = _attribute_array(mesh, ".corner_vert", np.int32, 1, "value")
    if corner_vertex is not None:
        triangles = corner_vertex.view(np.uint32)[corner_loops]
    else:
        triangles = np.empty(triangle_count * 3, dtype=np.uint32)
        mesh.loop_triangles.foreach_get("vertices", triangles)
    triangles = triangles.reshape(-1, 3)

    face_material = _attribute_array(mesh, "material_index", np.int32, 1, "value")
    if face_material is None:
        slot_index = np.zeros(triangle_count, dtype=np.int32)
    elif hasattr(mesh, "loop_triangle_polygons"):
        slot_index = face_material[_triangle_faces(mesh)]
    else:
        slot_index = np.empty(triangle_count, dtype=np.int32)
        mesh.loop_triangles.foreach_get("material_index", slot_index)

    normals, normal_index = _read_normals(mesh, triangles, corner_loops.reshape(-1, 3))
    uvs = _read_uvs(mesh, corner_loops.reshape(-1, 3))
    corner_tangents, tangent_note = (None, "")
    if tangents and uvs is not None:
        corner_tangents, tangent_note = _read_tangents(mesh, corner_loops.reshape(-1, 3), positions, triangles, uvs)

    corner_colors = _read_attribute(mesh, colors, triangles, corner_loops.reshape(-1, 3)) if colors is not None else None

    bad = ~np.isfinite(positions).all(axis=1)
    non_finite = int(bad.sum())
    if non_finite:
        keep = ~bad[triangles].any(axis=1)
        triangles, slot_index = triangles[keep], slot_index[keep]
        if normal_index is not None:
            normal_index = normal_index[keep]
        if uvs is not None:
            uvs = uvs[keep]
        if corner_tangents is not None:
            corner_tangents = corner_tangents[keep]
        if corner_colors is not None:
            corner_colors = corner_colors[keep]
        positions = np.where(bad[:, None], np.float32(0.0), positions)
    return MeshArrays(positions, triangles, slot_index, normals, normal_index, non_finite, uvs, corner_tangents,
                      tangent_note, corner_colors)


# Generic attributes as Cycles reads them into a colour (RGBA): (the data property, its components). A float
# is the same in every channel; a 2D vector's third component is 0; alpha is 1 except for colours.
_ATTRIBUTE_VALUES = {'FLOAT': ("value", 1), 'INT': ("value", 1), 'BOOLEAN': ("value", 1), 'INT8': ("value", 1),
                     'FLOAT_VECTOR': ("vector", 3), 'FLOAT2': ("vector", 2), 'INT32_2D': ("value", 2),
                     'FLOAT_COLOR': ("color", 4), 'BYTE_COLOR': ("color", 4)}


def _read_attribute(mesh, name, triangles, corner_loops):
    """(m, 3, 4) linear RGBA per triangle corner of the attribute `name` ('': the render color attribute), or
    None where the mesh has none (Cycles reads a missing attribute as 0). Colours, floats, integers, booleans
    and 2D and 3D vectors, on points, corners, faces or edges; UV maps by name. Byte colours come linear, as Cycles
    decodes them at the corners."""
    if name:
        attribute = mesh.attributes.get(name) if hasattr(mesh, "attributes") else None
        if attribute is None:  # Blender 3.4: UV maps are not among the attributes
            layer = mesh.uv_layers.get(name) if getattr(mesh, "uv_layers", None) is not None else None
            if layer is None:
                return None
            uv = np.empty(len(layer.data) * 2, dtype=np.float32)
            layer.data.foreach_get("uv", uv)
            return _as_rgba(uv.reshape(-1, 2))[corner_loops]
    else:
        attributes = getattr(mesh, "color_attributes", None)
        if attributes is None or len(attributes) == 0:
            return None
        index = attributes.render_color_index
        attribute = attributes[index] if 0 <= index < len(attributes) else None
    if attribute is None or attribute.data_type not in _ATTRIBUTE_VALUES:
        return None
    key, components = _ATTRIBUTE_VALUES[attribute.data_type]
    raw = np.empty(len(attribute.data) * components,
                   dtype=np.int32 if attribute.data_type in ('INT', 'INT32_2D') else np.int8
                   if attribute.data_type == 'INT8' else bool if attribute.data_type == 'BOOLEAN' else np.float32)
    attribute.data.foreach_get(key, raw)
    values = _as_rgba(raw.astype(np.float32).reshape(-1, components))
    if attribute.domain == 'POINT':
        return np.ascontiguousarray(values[triangles])
    if attribute.domain == 'CORNER':
        return np.ascontiguousarray(values[corner_loops])
    if attribute.domain == 'FACE':
        return np.ascontiguousarray(np.repeat(values[_triangle_faces(mesh)][:, None, :], 3, axis=1))
    if attribute.domain == 'EDGE':  # as Cycles gets it from Blender: on the points, each the mean of its edges
        return np.ascontiguousarray(_edges_to_points(mesh, values)[triangles])
    return None


def _edges_to_points(mesh, values):
    """(n, 4) per vertex: the mean of the values (e, 4) of the edges that meet there (0 where none does)."""
    ends = np.empty(len(mesh.edges) * 2, dtype=np.int32)
    mesh.edges.foreach_get("vertices", ends)
    ends = ends.reshape(-1, 2)
    total = np.zeros((len(mesh.vertices), 4), dtype=np.float64)
    for side in (0, 1):
        np.add.at(total, ends[:, side], values)
    count = np.bincount(ends.ravel(), minlength=len(mesh.vertices))[:, None]
    return (total / np.maximum(count, 1)).astype(np.float32)


def _as_rgba(values):
    """(n, 4) RGBA of (n, k) attribute values, as Cycles converts them (see _ATTRIBUTE_VALUES)."""
    if values.shape[1] == 4:
        return values
    rgba = np.zeros((len(values), 4), dtype=np.float32)
    rgba[:, 3] = 1.0
    if values.shape[1] == 1:
        rgba[:, :3] = values  # a float in every channel
    else:
        rgba[:, :values.shape[1]] = values  # a 2D vector's third component stays 0
    return rgba


def _triangle_faces(mesh):
    """(m,) the face of each loop triangle."""
    faces = np.empty(len(mesh.loop_triangles), dtype=np.int32)
    if hasattr(mesh, "loop_triangle_polygons"):
        mesh.loop_triangle_polygons.foreach_get("value", faces)
    else:
        mesh.loop_triangles.foreach_get("polygon_index", faces)
    return faces


def _render_uv_layer(mesh):
    layers = getattr(mesh, "uv_layers", None)
    if layers is None or len(layers) == 0:
        return None
    return next((layer for layer in layers if layer.active_render), None) or layers.active


def _read_tangents(mesh, corner_loops, positions, triangles, uvs):
    """((m, 3, 4) tangent and bitangent sign per corner as Blender computes them for the render UV map
    (MikkTSpace, as Cycles reads them), a note or ""). Blender computes them for triangles and quads
    only: a mesh with n-gons gets each triangle's own UV tangent instead, noted."""
    layer = _render_uv_layer(mesh)
    try:
        mesh.calc_tangents(uvmap=layer.name)
    except RuntimeError:
        return _face_tangents(positions, triangles, uvs), "tangents of a mesh with n-gons taken per triangle"
    try:
        tangent = np.empty(len(mesh.loops) * 3, dtype=np.float32)
        mesh.loops.foreach_get("tangent", tangent)
        sign = np.empty(len(mesh.loops), dtype=np.float32)
        mesh.loops.foreach_get("bitangent_sign", sign)
    finally:
        mesh.free_tangents()
    per_loop = np.concatenate([tangent.reshape(-1, 3), sign[:, None]], axis=1)
    return per_loop[corner_loops], ""


def _face_tangents(positions, triangles, uvs):
    """(m, 3, 4) each triangle's tangent (the direction of increasing u) and bitangent sign from its UVs."""
    p = positions[triangles].astype(np.float64)
    uv = uvs.astype(np.float64)
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    d1, d2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    safe = np.where(np.abs(det) > 1e-20, det, 1.0)
    tangent = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) / safe[:, None]
    bitangent = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) / safe[:, None]
    normal = np.cross(e1, e2)
    tangent -= normal * (np.sum(tangent * normal, axis=1) / np.maximum(np.sum(normal * normal, axis=1), 1e-30))[:, None]
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-30)
    sign = np.where(np.sum(np.cross(normal, tangent) * bitangent, axis=1) < 0, -1.0, 1.0)
    out = np.concatenate([tangent, sign[:, None]], axis=1).astype(np.float32)
    return np.repeat(out[:, None, :], 3, axis=1)


def _read_uvs(mesh, corner_loops):
    """(m, 3, 2) UVs of the triangle corners from the UV map marked for rendering (the camera
    icon in the UV Maps list, which Cycles uses for image textures), or None without UV maps."""
    layer = _render_uv_layer(mesh)
    if layer is None:
        return None
    uv = _attribute_array(mesh, layer.name, np.float32, 2, "vector")  # UV maps are FLOAT2 corner attributes
    if uv is None:  # Blender < 3.5
        uv = np.empty(len(mesh.loops) * 2, dtype=np.float32)
        layer.data.foreach_get("uv", uv)
    return uv.reshape(-1, 2)[corner_loops]


def _read_normals(mesh, triangles, corner_loops):
    """(normals, index of each triangle corner into them), or (None, None) when every face
    is flat: the engine then uses geometric normals, exactly what flat shading means.
    Smooth meshes without sharp edges or custom normals have one normal per vertex
    (Blender 4.1+ says so by normals_domain), which is 6x less to read and transform."""
    if hasattr(mesh, "normals_domain"):  # Blender 4.1+
        domain = mesh.normals_domain
        if domain == 'FACE':
            return None, None
        if domain == 'POINT':
            normals = np.empty(len(mesh.vertex_normals) * 3, dtype=np.float32)
            mesh.vertex_normals.foreach_get("vector", normals)
            return normals.reshape(-1, 3), triangles
        normals = np.empty(len(mesh.corner_normals) * 3, dtype=np.float32)
        mesh.corner_normals.foreach_get("vector", normals)
        return normals.reshape(-1, 3), corner_loops
    smooth = np.empty(len(mesh.polygons), dtype=bool)
    mesh.polygons.foreach_get("use_smooth", smooth)
    if not smooth.any():
        return None, None
    mesh.calc_normals_split()
    normals = np.empty(len(mesh.loops) * 3, dtype=np.float32)
    mesh.loops.foreach_get("normal", normals)
    return normals.reshape(-1, 3), corner_loops


def transform_to_world(arrays, matrix_world):
    """(positions, triangles, corner_normals, corner_uvs, corner_tangents, corner_colors) of a mesh placed by a 4x4
    world matrix (tangents turn as directions; a mirror flips their bitangent sign).

    A mirroring matrix (negative determinant, e.g. a scale of -1) reverses the
    winding: the triangles are flipped back, since the engine reads a mesh's
    outside (glass) from its winding, as Cycles reads it from the normals."""
    matrix = np.array(matrix_world, dtype=np.float64)
    linear, translation = matrix[:3, :3], matrix[:3, 3]
    positions = (arrays.positions @ linear.T.astype(np.float32)) + translation.astype(np.float32)
    corner_normals = None
    if arrays.normals is not None:
        # Normals transform by the inverse transpose of the linear part.
        normal_matrix = np.linalg.inv(linear).T
        gram = normal_matrix @ normal_matrix.T
        normals = arrays.normals @ normal_matrix.T.astype(np.float32)
        if np.allclose(gram, gram[0, 0] * np.eye(3), rtol=1e-6, atol=0.0):
            normals /= np.float32(np.sqrt(gram[0, 0]))  # rotation and uniform scale: lengths stay equal
        else:
            normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), np.float32(1e-30))
        corner_normals = normals[arrays.normal_index]
    triangles, corner_uvs, corner_colors = arrays.triangles, arrays.uvs, arrays.colors
    corner_tangents = None
    if arrays.tangents is not None:
        # Unit length, as MikkTSpace gives them: a scaled object must not strengthen its normal map.
        corner_tangents = arrays.tangents.copy()
        turned = arrays.tangents[..., :3] @ linear.T.astype(np.float32)
        corner_tangents[..., :3] = turned / np.maximum(np.linalg.norm(turned, axis=-1, keepdims=True), np.float32(1e-30))
    if np.linalg.det(linear) < 0:
        triangles = np.ascontiguousarray(triangles[:, [0, 2, 1]])
        if corner_normals is not None:
            corner_normals = np.ascontiguousarray(corner_normals[:, [0, 2, 1]])
        if corner_uvs is not None:
            corner_uvs = np.ascontiguousarray(corner_uvs[:, [0, 2, 1]])
        if corner_tangents is not None:
            corner_tangents = np.ascontiguousarray(corner_tangents[:, [0, 2, 1]])
            corner_tangents[..., 3] *= -1.0
        if corner_colors is not None:
            corner_colors = np.ascontiguousarray(corner_colors[:, [0, 2, 1]])
    return (positions.astype(np.float32, copy=False), triangles, corner_normals, corner_uvs, corner_tangents,
            corner_colors)


def is_degenerate_matrix(matrix_world):
    """True when the object's scale collapses it (zero determinant of the 3x3 part)."""
    linear = np.array(matrix_world, dtype=np.float64)[:3, :3]
    scale = np.abs(linear).max()
    return not np.isfinite(linear).all() or scale == 0.0 or abs(np.linalg.det(linear)) <= 1e-12 * scale ** 3
