"""Built-in scenes, in Blender's terms, shared by the tests, the benchmarks and
the add-on's default scene.

A scene is plain data (numpy arrays and numbers): meshes in world space, one
material per object, lights and a camera with the fields Blender stores
(BLENDER-CONVENTIONS.md). `SceneSpec.native_scene()` and
`SceneSpec.native_camera()` turn it into the engine's objects; a bpy builder
can read the same fields to make the identical Blender scene for Cycles.

Units: Blender units = metres, Z up. Radiance in W/(m^2 sr).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

MATERIAL_KINDS = ("DIFFUSE", "MIRROR", "GLASS")
LIGHT_KINDS = ("POINT", "SPOT", "AREA", "SUN")
AREA_SHAPES = ("SQUARE", "RECTANGLE", "DISK", "ELLIPSE")


# --------------------------------------------------------------------------
# Data


@dataclass
class ObjectSpec:
    """One triangle mesh in world space with one material."""

    name: str
    positions: np.ndarray  # float32 (n, 3), world space
    triangles: np.ndarray  # uint32 (m, 3), counter-clockwise seen from the front
    material: int  # index into SceneSpec.materials
    normals: Optional[np.ndarray] = None  # float32 (n, 3) smooth shading normals per vertex, or None (flat)

    def __post_init__(self) -> None:
        self.positions = np.ascontiguousarray(self.positions, dtype=np.float32).reshape(-1, 3)
        self.triangles = np.ascontiguousarray(self.triangles, dtype=np.uint32).reshape(-1, 3)
        if self.normals is not None:
            self.normals = np.ascontiguousarray(self.normals, dtype=np.float32).reshape(-1, 3)


@dataclass
class MaterialSpec:
    """Diffuse (albedo `color`), mirror or glass (tint `color`), with optional emission."""

    name: str
    kind: str  # 'DIFFUSE' | 'MIRROR' | 'GLASS'
    color: tuple = (0.8, 0.8, 0.8)
    ior: float = 1.5
    emission: tuple = (0.0, 0.0, 0.0)  # radiance = emission colour * strength, two-sided

    def __post_init__(self) -> None:
        if self.kind not in MATERIAL_KINDS:
            raise ValueError(f"material {self.name!r}: kind {self.kind!r} not in {MATERIAL_KINDS}")


@dataclass
class LightSpec:
    """A Blender light: the fields of bpy.types.Light plus the object's world matrix."""

    name: str
    kind: str  # 'POINT' | 'SPOT' | 'AREA' | 'SUN'
    matrix: np.ndarray  # (4, 4) world matrix; the light faces local -Z
    color: tuple = (1.0, 1.0, 1.0)
    energy: float = 10.0  # W (point, spot, area) or W/m^2 (sun)
    normalize: bool = True
    radius: float = 0.0  # point/spot: shadow_soft_size
    spot_size: float = math.radians(45.0)  # full cone angle
    spot_blend: float = 0.15
    shape: str = "SQUARE"  # area: 'SQUARE' | 'RECTANGLE' | 'DISK' | 'ELLIPSE'
    size: float = 0.25  # area: size (x), local units
    size_y: float = 0.25  # area: size_y, used by RECTANGLE and ELLIPSE

    def __post_init__(self) -> None:
        self.matrix = np.asarray(self.matrix, dtype=np.float64).reshape(4, 4)
        if self.kind not in LIGHT_KINDS:
            raise ValueError(f"light {self.name!r}: kind {self.kind!r} not in {LIGHT_KINDS}")
        if self.shape not in AREA_SHAPES:
            raise ValueError(f"light {self.name!r}: shape {self.shape!r} not in {AREA_SHAPES}")

    @property
    def strength(self) -> np.ndarray:
        """color * energy (exposure 0), the engine's light_strength."""
        return np.asarray(self.color, dtype=np.float64) * self.energy

    @property
    def area_size(self) -> tuple[float, float]:
        """(size, size_y) as Blender uses them: square and disk use `size` on both axes."""
        if self.shape in ("SQUARE", "DISK"):
            return (self.size, self.size)
        return (self.size, self.size_y)


@dataclass
class CameraSpec:
    """A Blender perspective camera: object world matrix and camera data fields."""

    matrix_world: np.ndarray  # (4, 4), looks along local -Z, up is local +Y
    lens: float = 50.0  # mm
    sensor_width: float = 36.0  # mm
    sensor_height: float = 24.0  # mm
    sensor_fit: str = "AUTO"
    clip_start: float = 0.1
    clip_end: float = 100.0

    def __post_init__(self) -> None:
        self.matrix_world = np.asarray(self.matrix_world, dtype=np.float64).reshape(4, 4)


@dataclass
class SceneSpec:
    """A whole scene: objects, their materials, lights, camera and world radiance."""

    name: str
    objects: list[ObjectSpec]
    materials: list[MaterialSpec]
    lights: list[LightSpec]
    camera: CameraSpec
    world_color: tuple = (0.0, 0.0, 0.0)  # background radiance, colour * strength

    # -- flat arrays ---------------------------------------------------------

    def triangle_ranges(self) -> dict[str, tuple[int, int]]:
        """Object name -> (first, end) triangle index in the concatenated arrays."""
        ranges, start = {}, 0
        for obj in self.objects:
            ranges[obj.name] = (start, start + len(obj.triangles))
            start += len(obj.triangles)
        return ranges

    def triangle_object(self) -> np.ndarray:
        """(m,) int32: index of the object each concatenated triangle belongs to."""
        return np.concatenate(
            [np.full(len(o.triangles), i, dtype=np.int32) for i, o in enumerate(self.objects)]
        )

    def mesh_arrays(self) -> dict[str, np.ndarray]:
        """The objects concatenated: positions, triangles, triangle_material and,
        when any object has smooth normals, corner_normals (flat objects get
        their face normal at every corner)."""
        positions, triangles, materials, corners = [], [], [], []
        offset = 0
        any_smooth = any(o.normals is not None for o in self.objects)
        for obj in self.objects:
            positions.append(obj.positions)
            triangles.append(obj.triangles + np.uint32(offset))
            materials.append(np.full(len(obj.triangles), obj.material, dtype=np.uint32))
            if any_smooth:
                corners.append(_corner_normals(obj))
            offset += len(obj.positions)
        arrays = {
            "positions": np.ascontiguousarray(np.concatenate(positions), dtype=np.float32),
            "triangles": np.ascontiguousarray(np.concatenate(triangles), dtype=np.uint32),
            "triangle_material": np.ascontiguousarray(np.concatenate(materials), dtype=np.uint32),
        }
        if any_smooth:
            arrays["corner_normals"] = np.ascontiguousarray(np.concatenate(corners), dtype=np.float32)
        return arrays

    def native_scene_arrays(self) -> dict:
        """Keyword arrays and records of adaptive_ppm_native.Scene."""
        import adaptive_ppm_native as native

        arrays = self.mesh_arrays()
        arrays["materials"] = native.records("material", [
            dict(kind=getattr(native, x.kind), color=x.color, ior=x.ior, emission=x.emission)
            for x in self.materials])
        arrays["lights"] = native.records("light", [
            dict(kind=getattr(native, x.kind), matrix=x.matrix, strength=x.strength, normalize=x.normalize,
                 radius=x.radius, spot_size=x.spot_size, spot_blend=x.spot_blend,
                 area_shape=getattr(native, x.shape), area_size=x.area_size)
            for x in self.lights])
        arrays["world"] = native.records("world", [dict(color=self.world_color)])
        return arrays

    def native_scene(self):
        """The engine's validated scene (adaptive_ppm_native.Scene)."""
        import adaptive_ppm_native as native

        return native.Scene(**self.native_scene_arrays())

    def native_camera(self, width: int, height: int, crop: Optional[tuple[int, int, int, int]] = None):
        """The engine's camera at width x height pixels; crop = (x_min, y_min, x_max, y_max), row 0 = top."""
        import adaptive_ppm_native as native

        c = self.camera
        return native.Camera(
            matrix_world=np.asarray(c.matrix_world, dtype=np.float32),
            resolution=(int(width), int(height)),
            lens=float(c.lens),
            sensor_width=float(c.sensor_width),
            sensor_height=float(c.sensor_height),
            sensor_fit=c.sensor_fit,
            clip_start=float(c.clip_start),
            clip_end=float(c.clip_end),
            crop=crop,
        )

    def material_index(self, name: str) -> int:
        return [m.name for m in self.materials].index(name)

    def object(self, name: str) -> ObjectSpec:
        return next(o for o in self.objects if o.name == name)

    def light(self, name: str) -> LightSpec:
        return next(x for x in self.lights if x.name == name)


def _corner_normals(obj: ObjectSpec) -> np.ndarray:
    """(m, 3, 3): the object's vertex normals at each triangle corner, or its face normals."""
    if obj.normals is not None:
        return obj.normals[obj.triangles]
    p = obj.positions[obj.triangles].astype(np.float64)
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
    return np.repeat(n[:, None, :], 3, axis=1)


# --------------------------------------------------------------------------
# Transforms


def translation(t) -> np.ndarray:
    """4x4 world matrix translating by t."""
    m = np.eye(4)
    m[:3, 3] = t
    return m


def rotation_z(angle: float) -> np.ndarray:
    """4x4 rotation about world Z by `angle` radians."""
    c, s = math.cos(angle), math.sin(angle)
    m = np.eye(4)
    m[:2, :2] = [[c, -s], [s, c]]
    return m


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Blender world matrix of a camera or light at `eye` whose local -Z points at
    `target` and whose local +Y is as close to `up` as possible."""
    eye = np.asarray(eye, dtype=np.float64)
    forward = np.asarray(target, dtype=np.float64) - eye
    forward /= np.linalg.norm(forward)
    z = -forward
    x = np.cross(np.asarray(up, dtype=np.float64), z)
    if np.linalg.norm(x) < 1e-9:  # looking along up: any perpendicular will do
        x = np.cross((0.0, 1.0, 0.0), z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, z, eye
    return m


def transform_points(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    return points @ matrix[:3, :3].T + matrix[:3, 3]


# --------------------------------------------------------------------------
# Mesh helpers


def quad(name: str, center, u, v, material: int) -> ObjectSpec:
    """Rectangle with corners center +- u +- v; its front faces u x v.
    Split along the diagonal from (center - u - v) to (center + u + v)."""
    c, u, v = (np.asarray(a, dtype=np.float64) for a in (center, u, v))
    positions = np.array([c - u - v, c + u - v, c + u + v, c - u + v])
    return ObjectSpec(name, positions, np.array([[0, 1, 2], [0, 2, 3]]), material)


def box(name: str, center, size, material: int, angle_z: float = 0.0) -> ObjectSpec:
    """Closed axis-aligned box of full extents `size`, rotated about Z, faces outward."""
    half = np.asarray(size, dtype=np.float64) / 2.0
    corners = np.array([[sx, sy, sz] for sz in (-1, 1) for sy in (-1, 1) for sx in (-1, 1)]) * half
    matrix = translation(center) @ rotation_z(angle_z)
    positions = transform_points(matrix, corners)
    # Corner index = x + 2y + 4z (bits); each face counter-clockwise seen from outside.
    faces = [
        (0, 2, 3, 1),  # -z
        (4, 5, 7, 6),  # +z
        (0, 1, 5, 4),  # -y
        (2, 6, 7, 3),  # +y
        (0, 4, 6, 2),  # -x
        (1, 3, 7, 5),  # +x
    ]
    triangles = [t for a, b, c, d in faces for t in ((a, b, c), (a, c, d))]
    return ObjectSpec(name, positions, np.array(triangles), material)


def uv_sphere(name: str, center, radius: float, material: int, segments: int = 64, rings: int = 32) -> ObjectSpec:
    """UV sphere with smooth vertex normals, triangles facing outward, no degenerate triangles."""
    theta = np.linspace(0.0, math.pi, rings + 1)[1:-1]  # latitudes strictly between the poles
    phi = np.linspace(0.0, 2.0 * math.pi, segments, endpoint=False)
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    ring = np.stack([st * np.cos(phi), st * np.sin(phi), np.broadcast_to(ct, (len(theta), segments))], axis=-1)
    normals = np.concatenate([[[0.0, 0.0, 1.0]], ring.reshape(-1, 3), [[0.0, 0.0, -1.0]]])
    north, south = 0, len(normals) - 1

    def vid(r: int, s: int) -> int:
        return 1 + r * segments + (s % segments)

    triangles = []
    for s in range(segments):
        triangles.append((north, vid(0, s), vid(0, s + 1)))
        triangles.append((south, vid(rings - 2, s + 1), vid(rings - 2, s)))
    for r in range(rings - 2):
        for s in range(segments):
            a, b, c, d = vid(r, s), vid(r + 1, s), vid(r + 1, s + 1), vid(r, s + 1)
            triangles.append((a, b, c))
            triangles.append((a, c, d))
    positions = np.asarray(center, dtype=np.float64) + radius * normals
    return ObjectSpec(name, positions, np.array(triangles), material, normals=normals)


# --------------------------------------------------------------------------
# Scenes


CORNELL_HALF = 1.0  # interior is [-1, 1] x [-1, 1] x [0, 2] metres; the open side faces -Y
CORNELL_LIGHT_SIZE = 0.5
CORNELL_LIGHT_HEIGHT = 1.98
CORNELL_SPHERE_CENTER = (-0.4, -0.05, 0.6)  # floating, so its caustic on the floor is visible
CORNELL_SPHERE_RADIUS = 0.3
CORNELL_BLOCK_CENTER = (0.42, 0.35, 0.3)
CORNELL_BLOCK_SIZE = (0.55, 0.55, 0.6)
CORNELL_BLOCK_ANGLE = math.radians(-18.0)


def cornell_box(glass_sphere: bool = True, block: bool = True) -> SceneSpec:
    """The paper's Figure 1 scene: a Cornell box (white floor, ceiling and back
    wall, red left wall, green right wall) lit by a one-sided 0.5 m square area
    light just below the ceiling, facing down; a floating glass sphere whose
    caustic falls on the floor in view of the camera; a diffuse block for shadow
    edges and contact corners. The camera looks into the open side along +Y."""
    materials = [
        MaterialSpec("white", "DIFFUSE", (0.73, 0.73, 0.73)),
        MaterialSpec("red", "DIFFUSE", (0.63, 0.065, 0.05)),
        MaterialSpec("green", "DIFFUSE", (0.14, 0.45, 0.091)),
        MaterialSpec("glass", "GLASS", (1.0, 1.0, 1.0), ior=1.5),
    ]
    white, red, green, glass = range(4)
    h = CORNELL_HALF
    objects = [
        quad("floor", (0, 0, 0), (h, 0, 0), (0, h, 0), white),
        quad("ceiling", (0, 0, 2 * h), (h, 0, 0), (0, -h, 0), white),
        quad("back_wall", (0, h, h), (h, 0, 0), (0, 0, h), white),
        quad("left_wall", (-h, 0, h), (0, h, 0), (0, 0, h), red),
        quad("right_wall", (h, 0, h), (0, 0, h), (0, h, 0), green),
    ]
    if block:
        objects.append(box("block", CORNELL_BLOCK_CENTER, CORNELL_BLOCK_SIZE, white, CORNELL_BLOCK_ANGLE))
    if glass_sphere:
        objects.append(uv_sphere("glass_sphere", CORNELL_SPHERE_CENTER, CORNELL_SPHERE_RADIUS, glass))
    lights = [
        LightSpec(
            "ceiling_light", "AREA", translation((0.0, 0.0, CORNELL_LIGHT_HEIGHT)),
            color=(1.0, 1.0, 1.0), energy=30.0, shape="SQUARE",
            size=CORNELL_LIGHT_SIZE, size_y=CORNELL_LIGHT_SIZE,
        )
    ]
    camera = CameraSpec(look_at((0.0, -3.6, 1.0), (0.0, 0.0, 1.0)), lens=50.0, sensor_width=36.0)
    return SceneSpec("cornell_box", objects, materials, lights, camera)


OCCLUDED_SLAB_CENTER = (0.0, 0.3, 0.45)
OCCLUDED_SLAB_SIZE = (1.2, 1.2, 0.04)
OCCLUDED_LIGHT_HEIGHT = 3.0
OCCLUDED_LIGHT_SIZE = 1.0


def occluded_plane() -> SceneSpec:
    """The paper's second scene: a white diffuse floor (6 m square) with a small
    diffuse ceiling slab (1.2 m square, 4 cm thick, 0.45 m up) above part of it,
    under a 1 m square area light 3 m up centred over the slab. The light's
    umbra covers the whole floor under the slab, so that region is lit only
    indirectly (floor -> slab underside -> floor)."""
    materials = [MaterialSpec("white", "DIFFUSE", (0.8, 0.8, 0.8))]
    slab_top = OCCLUDED_SLAB_CENTER[2] + OCCLUDED_SLAB_SIZE[2] / 2
    objects = [
        quad("floor", (0, 0, 0), (3.0, 0, 0), (0, 3.0, 0), 0),
        box("slab", OCCLUDED_SLAB_CENTER, OCCLUDED_SLAB_SIZE, 0),
    ]
    assert slab_top < OCCLUDED_LIGHT_HEIGHT
    cx, cy, _ = OCCLUDED_SLAB_CENTER
    lights = [
        LightSpec(
            "overhead_light", "AREA", translation((cx, cy, OCCLUDED_LIGHT_HEIGHT)),
            energy=60.0, shape="SQUARE", size=OCCLUDED_LIGHT_SIZE, size_y=OCCLUDED_LIGHT_SIZE,
        )
    ]
    camera = CameraSpec(look_at((0.0, -3.2, 1.1), (0.0, 0.3, 0.15)), lens=35.0, sensor_width=36.0)
    return SceneSpec("occluded_plane", objects, materials, lights, camera)


PLANE_LIGHT_HEIGHT = 1.0


def lit_plane(kind: str = "POINT", energy: float = 10.0, albedo: float = 0.5) -> SceneSpec:
    """An analytic scene: a 4 m square diffuse plane at z = 0 under one light
    (POINT at 1 m, SPOT at 1 m pointing down, AREA 0.5 m square at 1 m facing
    down, or SUN from straight above), black world, camera looking straight down
    from 2 m at the central 1.2 m square. Nothing reflects back, so the radiance
    is albedo / pi times the light's direct irradiance."""
    materials = [MaterialSpec("plane", "DIFFUSE", (albedo, albedo, albedo))]
    objects = [quad("plane", (0.0, 0.0, 0.0), (2.0, 0.0, 0.0), (0.0, 2.0, 0.0), 0)]
    matrix = translation((0.0, 0.0, PLANE_LIGHT_HEIGHT))
    light = LightSpec("light", kind, matrix, energy=energy, spot_size=math.radians(90.0), spot_blend=0.2,
                      shape="SQUARE", size=0.5, size_y=0.5)
    # 1.2 m across at 2 m: tan(half fov) = 0.3 = sensor / (2 lens).
    camera = CameraSpec(look_at((0.0, 0.0, 2.0), (0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0)), lens=60.0, sensor_width=36.0)
    return SceneSpec(f"lit_plane_{kind.lower()}", objects, materials, [light], camera)


def furnace(emission: float = 0.5, albedo: float = 0.5, sphere: Optional[str] = None) -> SceneSpec:
    """A closed 2 m cube whose walls all emit `emission` and reflect with
    `albedo`; radiance is emission / (1 - albedo) everywhere. `sphere` = 'MIRROR'
    or 'GLASS' puts a lossless sphere in the middle (the field stays uniform).
    The camera is inside, looking at a corner."""
    materials = [MaterialSpec("wall", "DIFFUSE", (albedo,) * 3, emission=(emission,) * 3)]
    walls = box("walls", (0.0, 0.0, 0.0), (2.0, 2.0, 2.0), 0)
    walls.triangles = walls.triangles[:, ::-1].copy()  # face inward
    objects = [walls]
    if sphere is not None:
        materials.append(MaterialSpec("sphere", sphere, (1.0, 1.0, 1.0), ior=1.5))
        objects.append(uv_sphere("sphere", (0.0, 0.0, 0.0), 0.4, 1))
    camera = CameraSpec(look_at((-0.6, -0.6, -0.3), (1.0, 1.0, 0.5)), lens=24.0, sensor_width=36.0)
    return SceneSpec("furnace", objects, materials, [], camera)


# --------------------------------------------------------------------------
# Variants


def diffuse_variant(spec: SceneSpec, albedo: float = 0.8) -> SceneSpec:
    """The same scene with every mirror and glass material made Lambertian,
    albedo = tint * `albedo`, emission kept (for references that a path tracer
    and a long photon-mapping run must agree on)."""
    materials = [
        m if m.kind == "DIFFUSE" else dataclasses.replace(
            m, kind="DIFFUSE", color=tuple(float(c) * albedo for c in m.color))
        for m in spec.materials
    ]
    return dataclasses.replace(spec, name=spec.name + "_diffuse", materials=materials)


def scaled(spec: SceneSpec, factor: float) -> SceneSpec:
    """The scene scaled by `factor` about the origin, with light energies scaled
    so that the image is unchanged (areas grow by factor^2; sun irradiance and
    emission radiance do not change)."""
    f = float(factor)
    s = np.diag([f, f, f, 1.0])

    def scale_matrix(m: np.ndarray) -> np.ndarray:  # move the origin, keep the orientation
        out = m.copy()
        out[:3, 3] *= f
        return out

    objects = [
        dataclasses.replace(o, positions=(o.positions.astype(np.float64) @ s[:3, :3]).astype(np.float32))
        for o in spec.objects
    ]
    lights = [
        dataclasses.replace(
            x, matrix=scale_matrix(x.matrix), radius=x.radius * f, size=x.size * f, size_y=x.size_y * f,
            energy=x.energy if x.kind == "SUN" else x.energy * f * f,
        )
        for x in spec.lights
    ]
    c = spec.camera
    camera = dataclasses.replace(c, matrix_world=scale_matrix(c.matrix_world),
                                 clip_start=c.clip_start * f, clip_end=c.clip_end * f)
    return dataclasses.replace(spec, name=f"{spec.name}_x{f:g}", objects=objects, lights=lights, camera=camera)


def with_light_power(spec: SceneSpec, factor: float) -> SceneSpec:
    """The scene with every light's energy and every emission multiplied by `factor`
    (the image scales by `factor`)."""
    lights = [dataclasses.replace(x, energy=x.energy * factor) for x in spec.lights]
    materials = [dataclasses.replace(m, emission=tuple(float(e) * factor for e in m.emission)) for m in spec.materials]
    return dataclasses.replace(spec, lights=lights, materials=materials)


BUILTIN_SCENES = {
    "cornell_box": cornell_box,
    "occluded_plane": occluded_plane,
}
