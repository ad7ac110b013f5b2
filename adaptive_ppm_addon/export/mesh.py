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
    corner_normals: Optional[np.ndarray]    # (m, 3, 3) float32, None when all faces are flat
    non_finite_vertices: int = 0            # vertices with NaN/inf coordinates (their triangles dropped)


def _attribute_array(mesh, name, dtype, components, value_key):
    attribute = mesh.attributes.get(name) if hasattr(mesh, "attributes") else None
    if attribute is None:
        return None
    out = np.empty(len(attribute.data) * components, dtype=dtype)
    attribute.data.foreach_get(value_key, out)
    return out


def read_mesh(mesh):
    """MeshArrays of an evaluated Blender mesh."""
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
        triangle_face = np.empty(triangle_count, dtype=np.int32)
        mesh.loop_triangle_polygons.foreach_get("value", triangle_face)
        slot_index = face_material[triangle_face]
    else:
        slot_index = np.empty(triangle_count, dtype=np.int32)
        mesh.loop_triangles.foreach_get("material_index", slot_index)

    corner_normals = _read_corner_normals(mesh, corner_loops)

    bad = ~np.isfinite(positions).all(axis=1)
    non_finite = int(bad.sum())
    if non_finite:
        keep = ~bad[triangles].any(axis=1)
        triangles, slot_index = triangles[keep], slot_index[keep]
        if corner_normals is not None:
            corner_normals = corner_normals[keep]
        positions = np.where(bad[:, None], np.float32(0.0), positions)
    return MeshArrays(positions, triangles, slot_index, corner_normals, non_finite)


def _read_corner_normals(mesh, corner_loops):
    """Per-corner shading normals, or None when every face is flat (the engine then
    uses geometric normals, exactly what flat shading means)."""
    if hasattr(mesh, "normals_domain"):  # Blender 4.1+
        if mesh.normals_domain == 'FACE':
            return None
        normals = np.empty(len(mesh.corner_normals) * 3, dtype=np.float32)
        mesh.corner_normals.foreach_get("vector", normals)
    else:
        smooth = np.empty(len(mesh.polygons), dtype=bool)
        mesh.polygons.foreach_get("use_smooth", smooth)
        if not smooth.any():
            return None
        mesh.calc_normals_split()
        normals = np.empty(len(mesh.loops) * 3, dtype=np.float32)
        mesh.loops.foreach_get("normal", normals)
    return normals.reshape(-1, 3)[corner_loops].reshape(-1, 3, 3)


def transform_to_world(arrays, matrix_world):
    """(positions, corner_normals) of a mesh placed by a 4x4 world matrix."""
    matrix = np.array(matrix_world, dtype=np.float64)
    linear, translation = matrix[:3, :3], matrix[:3, 3]
    positions = (arrays.positions @ linear.T.astype(np.float32)) + translation.astype(np.float32)
    normals = None
    if arrays.corner_normals is not None:
        # Normals transform by the inverse transpose; renormalised by the engine's use.
        normal_matrix = np.linalg.inv(linear).T.astype(np.float32)
        normals = arrays.corner_normals @ normal_matrix.T
        length = np.linalg.norm(normals, axis=2, keepdims=True)
        normals /= np.maximum(length, np.float32(1e-30))
    return positions.astype(np.float32, copy=False), normals


def is_degenerate_matrix(matrix_world):
    """True when the object's scale collapses it (zero determinant of the 3x3 part)."""
    linear = np.array(matrix_world, dtype=np.float64)[:3, :3]
    scale = np.abs(linear).max()
    return not np.isfinite(linear).all() or scale == 0.0 or abs(np.linalg.det(linear)) <= 1e-12 * scale ** 3
