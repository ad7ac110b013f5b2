"""Region masks (flat, edges, caustic, indirect) derived from the scene geometry.

Nothing here looks at a rendered image: every mask comes from rays through the
pixel centres (the engine's Camera.generate_rays and Scene.intersect, which are
geometry only) and from the light and glass geometry of the SceneSpec.

- `diffuse`: the pixel centre sees a diffuse surface directly (not glass, not
  a mirror, not the background).
- `visibility`: fraction of a fixed 8x8 grid of points on each area light (one
  point for point/spot, one direction for sun) that the visible point sees,
  power-weighted over lights.
- `crease`: the visible point lies within CREASE_PIXELS pixel footprints of other
  geometry (probe rays over its hemisphere): room corners, wall joints, the
  block standing on the floor.
- `silhouette`: a 4-neighbour sees a different object.
- `edges` = diffuse and (penumbra 0 < visibility < 1, or crease, or
  silhouette), dilated by EDGE_DILATE pixels (within the diffuse pixels).
- `caustic`: diffuse pixels whose visible point receives, through a glass
  sphere, more than CAUSTIC_FRACTION of the light's unoccluded direct
  irradiance there (photons traced in numpy through the analytic sphere fitted
  to the glass mesh, Fresnel ignored), minus the edge band.
- `flat` = diffuse, not edges, not caustic (either fully lit or in umbra).
- `indirect` = flat and visibility 0: lit only by interreflection.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

LIGHT_GRID = 8
CREASE_PIXELS = 2.0
CREASE_PROBES = 64
EDGE_DILATE = 1
CAUSTIC_FRACTION = 0.5
CAUSTIC_PHOTONS = 400_000
REGIONS = ("all", "flat", "edges", "caustic", "indirect")


@dataclass
class Masks:
    all: np.ndarray  # (h, w) bool: diffuse pixels (where metrics are taken)
    flat: np.ndarray
    edges: np.ndarray
    caustic: np.ndarray
    indirect: np.ndarray
    visibility: np.ndarray  # (h, w) float, NaN off the diffuse pixels
    object_id: np.ndarray  # (h, w) int, -1 for the background

    def region(self, name: str) -> np.ndarray:
        return getattr(self, name)

    def counts(self) -> dict[str, int]:
        return {r: int(self.region(r).sum()) for r in REGIONS}


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-30)


def _frame(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two tangents orthogonal to unit normals n (k, 3)."""
    helper = np.where(np.abs(n[:, :1]) > 0.9, [[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]])
    t = _unit(np.cross(helper, n))
    return t, np.cross(n, t)


def light_points(light) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sample points of a light for shadow rays: (positions (k,3), emitting normal (3,)
    or zeros, weights (k,) summing to 1). A sun gives a far point along -direction."""
    m = light.matrix
    normal = -_unit(m[:3, 2])  # emits towards local -Z
    if light.kind == "AREA":
        g = (np.arange(LIGHT_GRID) + 0.5) / LIGHT_GRID - 0.5
        x, y = np.meshgrid(g, g)
        sx, sy = light.area_size
        local = np.stack([x.ravel() * sx, y.ravel() * sy, np.zeros(x.size), np.ones(x.size)], axis=1)
        if light.shape in ("DISK", "ELLIPSE"):
            local = local[(x.ravel() * 2) ** 2 + (y.ravel() * 2) ** 2 <= 1.0]
        world = local @ m.T
        return world[:, :3], normal, np.full(len(world), 1.0 / len(world))
    if light.kind == "SUN":
        return (m[:3, 3] - normal * 1e7)[None, :], np.zeros(3), np.ones(1)
    return m[:3, 3][None, :], np.zeros(3), np.ones(1)


def _shadow_visibility(scene, points, normals, spec) -> np.ndarray:
    """Power-weighted fraction of light sample points visible from each point."""
    power = np.array([float(np.sum(x.strength)) for x in spec.lights]) if spec.lights else np.zeros(0)
    if power.sum() <= 0:
        return np.zeros(len(points))
    total = np.zeros(len(points))
    scale = max(float(np.abs(points).max()), 1e-6)
    eps = 1e-4 * scale
    for light, p in zip(spec.lights, power):
        targets, emit_normal, weights = light_points(light)
        seen = np.zeros(len(points))
        origin = (points + normals * eps).astype(np.float32)
        for target, w in zip(targets, weights):
            d = target[None, :] - points
            dist = np.linalg.norm(d, axis=1)
            d = d / dist[:, None]
            facing = (np.sum(d * normals, axis=1) > 0) & (
                (np.sum(-d * emit_normal, axis=1) > 0) if emit_normal.any() else True)
            t, _ = scene.intersect(origin, d.astype(np.float32))
            seen += w * (facing & (t >= dist - 2 * eps))
        total += p * seen
    return total / power.sum()


def _crease(scene, points, normals, footprint) -> np.ndarray:
    """True where a probe ray over the hemisphere hits geometry within CREASE_PIXELS footprints."""
    rng = np.random.default_rng(12345)
    t1, t2 = _frame(normals)
    near = np.zeros(len(points), dtype=bool)
    reach = CREASE_PIXELS * footprint
    eps = 1e-4 * max(float(np.abs(points).max()), 1e-6)
    origin = (points + normals * eps).astype(np.float32)
    for _ in range(CREASE_PROBES):
        u1, u2 = rng.random(len(points)), rng.random(len(points))
        # Nearly grazing directions find the joints; uniform over the hemisphere in cos from 0 to 0.5.
        cos_t = 0.5 * u1
        sin_t = np.sqrt(1 - cos_t ** 2)
        phi = 2 * math.pi * u2
        d = (t1 * (sin_t * np.cos(phi))[:, None] + t2 * (sin_t * np.sin(phi))[:, None] + normals * cos_t[:, None])
        t, _ = scene.intersect(origin, d.astype(np.float32))
        near |= t < reach / np.maximum(sin_t, 1e-3)
    return near


def _dilate(mask: np.ndarray, steps: int) -> np.ndarray:
    out = mask.copy()
    for _ in range(steps):
        grown = out.copy()
        grown[1:, :] |= out[:-1, :]
        grown[:-1, :] |= out[1:, :]
        grown[:, 1:] |= out[:, :-1]
        grown[:, :-1] |= out[:, 1:]
        out = grown
    return out


def _silhouette(object_id: np.ndarray) -> np.ndarray:
    s = np.zeros(object_id.shape, dtype=bool)
    diff_v = object_id[1:, :] != object_id[:-1, :]
    diff_h = object_id[:, 1:] != object_id[:, :-1]
    s[1:, :] |= diff_v
    s[:-1, :] |= diff_v
    s[:, 1:] |= diff_h
    s[:, :-1] |= diff_h
    return s


def _sphere_fit(obj) -> tuple[np.ndarray, float]:
    p = obj.positions.astype(np.float64)
    c = 0.5 * (p.min(axis=0) + p.max(axis=0))
    return c, float(np.mean(np.linalg.norm(p - c, axis=1)))


def _refract(d, n, eta):
    """Refracts unit d at unit normal n (facing against d), eta = n_from / n_to; None rows for TIR -> nan."""
    cos_i = -np.sum(d * n, axis=1, keepdims=True)
    k = 1 - eta ** 2 * (1 - cos_i ** 2)
    out = eta * d + (eta * cos_i - np.sqrt(np.maximum(k, 0))) * n
    out[k[:, 0] < 0] = np.nan
    return out


def _caustic_irradiance(spec, points, normals, footprint) -> np.ndarray:
    """Irradiance at `points` from light refracted twice through each glass sphere (per unit
    light radiance-weighted power), and the unoccluded direct irradiance, both in the same units.
    Returns the ratio caustic / direct (0 where there is no glass)."""
    glass = [o for o in spec.objects if spec.materials[o.material].kind == "GLASS"]
    ratio = np.zeros(len(points))
    if not glass or not spec.lights:
        return ratio
    rng = np.random.default_rng(4242)
    direct = np.zeros(len(points))
    caustic = np.zeros(len(points))
    cell = None
    for light in [x for x in spec.lights if x.kind == "AREA"]:
        targets, emit_normal, weights = light_points(light)
        sx, sy = light.area_size
        area = sx * sy * (math.pi / 4 if light.shape in ("DISK", "ELLIPSE") else 1.0)
        radiance = float(np.sum(light.strength)) / (math.pi * area)
        for t in targets:  # unoccluded direct irradiance E = sum L cos cos / d^2 dA
            d = t[None, :] - points
            r2 = np.sum(d * d, axis=1)
            d /= np.sqrt(r2)[:, None]
            cos_p = np.clip(np.sum(d * normals, axis=1), 0, None)
            cos_l = np.clip(np.sum(-d * emit_normal, axis=1), 0, None)
            direct += radiance * cos_p * cos_l / r2 * area / len(targets)
        m = light.matrix
        for obj in glass:
            center, radius = _sphere_fit(obj)
            ior = spec.materials[obj.material].ior
            n = CAUSTIC_PHOTONS
            local = np.stack([(rng.random(n) - 0.5) * sx, (rng.random(n) - 0.5) * sy, np.zeros(n), np.ones(n)], 1)
            origin = (local @ m.T)[:, :3]
            to_c = center - origin
            dist = np.linalg.norm(to_c, axis=1)
            axis = to_c / dist[:, None]
            cos_max = np.sqrt(np.maximum(1 - (radius / dist) ** 2, 0))
            cos_t = 1 - rng.random(n) * (1 - cos_max)  # uniform in the cone towards the sphere
            sin_t = np.sqrt(1 - cos_t ** 2)
            phi = 2 * math.pi * rng.random(n)
            a1, a2 = _frame(axis)
            d = a1 * (sin_t * np.cos(phi))[:, None] + a2 * (sin_t * np.sin(phi))[:, None] + axis * cos_t[:, None]
            cos_l = np.clip(np.sum(d * emit_normal, axis=1), 0, None)
            # Photon flux: L cos_l dA dOmega, dA = area / n, dOmega = 2 pi (1 - cos_max).
            flux = radiance * cos_l * area * 2 * math.pi * (1 - cos_max) / n
            # Enter the sphere, leave it.
            oc = origin - center
            b = np.sum(oc * d, axis=1)
            c = np.sum(oc * oc, axis=1) - radius ** 2
            t0 = -b - np.sqrt(np.maximum(b * b - c, 0))
            hit = origin + t0[:, None] * d
            d = _refract(d, _unit(hit - center), 1.0 / ior)
            b = np.sum((hit - center) * d, axis=1)
            t1 = -b + np.sqrt(np.maximum(b * b, 0))  # hit is on the sphere: c = 0
            exit_ = hit + t1[:, None] * d
            d = _refract(d, -_unit(exit_ - center), ior)
            ok = np.all(np.isfinite(d), axis=1)
            exit_, d, flux = exit_[ok], d[ok], flux[ok]
            # Splat on the tangent planes of the query points: bin by nearest query point along d.
            caustic += _splat(exit_, d, flux, points, normals, footprint)
    ratio = np.where(direct > 0, caustic / np.maximum(direct, 1e-30), 0.0)
    return ratio


def _splat(origins, dirs, flux, points, normals, footprint) -> np.ndarray:
    """Irradiance at each query point from photon rays (no occlusion test: the caller's points are
    the visible floor points): photons landing on each point's plane within a disc of radius h."""
    out = np.zeros(len(points))
    if len(points) == 0:
        return out
    # Use the dominant plane of the query points (the floor): intersect rays with each point's plane
    # by grouping points by their normal.
    keys = np.round(normals, 3)
    for key in np.unique(keys, axis=0):
        sel = np.all(keys == key, axis=1)
        n = key / np.linalg.norm(key)
        offset = float(np.median(points[sel] @ n))
        denom = dirs @ n
        t = (offset - origins @ n) / np.where(np.abs(denom) > 1e-9, denom, np.nan)
        good = np.isfinite(t) & (t > 0)
        land = origins[good] + t[good, None] * dirs[good]
        w = flux[good]
        q = points[sel]
        # Cells of two pixel footprints (median over the plane's points).
        h = 2.0 * float(np.median(footprint[sel]))
        # Histogram the landing points on a grid of cell h and read it at the query points.
        t1, t2 = _frame(n[None, :])
        u_l, v_l = land @ t1[0], land @ t2[0]
        u_q, v_q = q @ t1[0], q @ t2[0]
        inside = (u_l >= u_q.min() - h) & (u_l <= u_q.max() + h) & (v_l >= v_q.min() - h) & (v_l <= v_q.max() + h)
        u_l, v_l, w = u_l[inside], v_l[inside], w[inside]
        u0, v0 = u_q.min() - h, v_q.min() - h
        iu_l, iv_l = np.floor((u_l - u0) / h).astype(np.int64), np.floor((v_l - v0) / h).astype(np.int64)
        iu_q, iv_q = np.floor((u_q - u0) / h).astype(np.int64), np.floor((v_q - v0) / h).astype(np.int64)
        nu = int(max(iu_l.max(initial=0), iu_q.max()) + 1)
        nv = int(max(iv_l.max(initial=0), iv_q.max()) + 1)
        grid = np.zeros((nu, nv))
        np.add.at(grid, (iu_l, iv_l), w)
        out[sel] = grid[iu_q, iv_q] / (h * h)
    return out


def compute(spec, width: int, height: int, native_scene=None) -> Masks:
    """Masks for `spec` rendered at width x height (full frame)."""
    if native_scene is None:
        native_scene = spec.native_scene()
    camera = spec.native_camera(width, height)
    ys, xs = np.mgrid[0:height, 0:width]
    u = (xs.ravel() + 0.5).astype(np.float32)
    v = (ys.ravel() + 0.5).astype(np.float32)
    origins, dirs = camera.generate_rays(u, v)
    origins, dirs = np.asarray(origins, np.float64), np.asarray(dirs, np.float64)
    t, tri = native_scene.intersect(origins.astype(np.float32), dirs.astype(np.float32))
    t, tri = np.asarray(t, np.float64), np.asarray(tri, np.int64)
    tri_object = spec.triangle_object()
    hit = np.isfinite(t) & (tri >= 0)
    object_id = np.where(hit, tri_object[np.clip(tri, 0, None)], -1)
    kinds = np.array([spec.materials[o.material].kind for o in spec.objects])
    diffuse = hit & (kinds[np.clip(object_id, 0, None)] == "DIFFUSE")

    idx = np.flatnonzero(diffuse)
    points = origins[idx] + t[idx, None] * dirs[idx]
    mesh = spec.mesh_arrays()
    corners = mesh["positions"][mesh["triangles"][tri[idx]]].astype(np.float64)
    normals = _unit(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]))
    normals = np.where(np.sum(normals * dirs[idx], axis=1, keepdims=True) > 0, -normals, normals)
    # Pixel footprint at the visible point: distance x angle subtended by one pixel.
    d_right = np.asarray(camera.generate_rays(u[idx] + 1.0, v[idx])[1], np.float64)
    pixel_angle = np.arccos(np.clip(np.sum(_unit(d_right) * dirs[idx], axis=1), -1, 1))
    footprint = t[idx] * pixel_angle  # across the view ray: the crease band is CREASE_PIXELS wide on screen

    vis = _shadow_visibility(native_scene, points, normals, spec)
    crease = _crease(native_scene, points, normals, footprint)
    ratio = _caustic_irradiance(spec, points, normals, footprint)

    def image(values, fill):
        out = np.full(width * height, fill, dtype=np.asarray(values).dtype)
        out[idx] = values
        return out.reshape(height, width)

    diffuse_img = diffuse.reshape(height, width)
    vis_img = image(vis, np.nan)
    penumbra = image((vis > 0) & (vis < 1), False)
    edges = penumbra | image(crease, False) | (_silhouette(object_id.reshape(height, width)) & diffuse_img)
    edges = _dilate(edges, EDGE_DILATE) & diffuse_img
    caustic = image(ratio > CAUSTIC_FRACTION, False) & ~edges
    flat = diffuse_img & ~edges & ~_dilate(caustic, EDGE_DILATE)
    indirect = flat & (vis_img == 0)
    return Masks(diffuse_img, flat, edges, caustic, indirect, vis_img, object_id.reshape(height, width))
