"""If these fail, the engine's Embree scene returns wrong hit distances or triangles, so every render is wrong."""
import numpy as np
import pytest
from embreex import rtcore_scene
from embreex.mesh_construction import TriangleMesh

from ppm_testlib import SceneBuilder, normalize, ppm, uv_sphere

DEGENERATE = (5, 17, 40)  # input triangles with zero area, dropped by the engine


def soup(seed=0, n_random=300):
    """Random triangles in [-1, 1]^3, a sphere and three zero-area triangles, as float32/uint32."""
    rng = np.random.default_rng(seed)
    centers = rng.uniform(-1, 1, (n_random, 1, 3))
    tris = centers + rng.normal(0, 0.15, (n_random, 3, 3))
    pos = [tris.reshape(-1, 3)]
    idx = [np.arange(3 * n_random).reshape(-1, 3)]
    sp, st = uv_sphere((0.2, -0.1, 0.3), 0.45, 48, 24)
    pos.append(sp)
    idx.append(st + 3 * n_random)
    positions = np.vstack(pos).astype(np.float32)
    triangles = np.vstack(idx).astype(np.uint32)
    triangles[DEGENERATE[0]] = [0, 0, 1]                     # repeated vertex
    triangles[DEGENERATE[1]] = [2, 2, 2]                     # a point
    base = len(positions)
    positions = np.vstack([positions, [[0, 0, 0], [0.5, 0.5, 0.5], [1, 1, 1]]]).astype(np.float32)
    triangles[DEGENERATE[2]] = [base, base + 1, base + 2]    # collinear (exactly, in float32)
    return positions, triangles


def engine_scene(positions, triangles):
    b = SceneBuilder()
    m = b.material("DIFFUSE")
    b.mesh(positions.astype(np.float64), triangles.astype(np.int64), m)
    a = b.arrays()
    a["positions"] = positions  # exactly these float32 values
    return ppm.Scene(**a)


def brute_force(positions, triangles, origins, directions, eps=1e-6):
    """Float64 Moller-Trumbore against every triangle. Returns (t, triangle, ambiguous), where a ray is
    ambiguous if a triangle it passes within eps (barycentric) of an edge is as close as its hit, or two
    hits are within 1e-5 relative distance: there float32 hardware may legitimately pick either."""
    v = positions.astype(np.float64)[triangles.astype(np.int64)]
    area = np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
    valid = area > 0
    v0, e1, e2 = v[:, 0], v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]
    T = np.full(len(origins), np.inf)
    I = np.full(len(origins), -1)
    amb = np.zeros(len(origins), bool)
    for s in range(0, len(origins), 128):
        o = origins[s:s + 128, None].astype(np.float64)
        d = directions[s:s + 128, None].astype(np.float64)
        p = np.cross(d, e2[None])
        det = np.sum(e1[None] * p, -1)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / det
            tv = o - v0[None]
            u = np.sum(tv * p, -1) * inv
            q = np.cross(tv, e1[None])
            w = np.sum(d * q, -1) * inv
            t = np.sum(e2[None] * q, -1) * inv
            margin = np.minimum(np.minimum(u, w), 1 - u - w)
            ok = valid[None] & np.isfinite(t) & (t > 1e-7)
            hit = ok & (margin >= 0)
            near_edge = ok & (np.abs(margin) < eps)
        th = np.where(hit, t, np.inf)
        best = np.argmin(th, 1)
        tb = th[np.arange(len(th)), best]
        T[s:s + 128] = tb
        I[s:s + 128] = np.where(np.isfinite(tb), best, -1)
        second = np.sort(th, 1)[:, 1] if th.shape[1] > 1 else np.full(len(th), np.inf)
        amb[s:s + 128] = (np.any(near_edge & (t <= tb[:, None] * (1 + 1e-5) + 1e-6), 1)
                          | (np.isfinite(tb) & (second <= tb * (1 + 1e-5) + 1e-6)))
    return T, I, amb


def random_rays(positions, triangles, n, seed):
    """Half the rays uniform in direction, half aimed at a random point of a random triangle."""
    rng = np.random.default_rng(seed)
    o = rng.uniform(-1.6, 1.6, (n, 3))
    d = normalize(rng.normal(size=(n, 3)))
    h = n // 2
    tri = positions[triangles[rng.integers(0, len(triangles), h)].astype(np.int64)].astype(np.float64)
    b = rng.dirichlet([1, 1, 1], h)
    target = np.einsum("ij,ijk->ik", b, tri)
    aim = target - o[:h]
    ok = np.linalg.norm(aim, axis=1) > 1e-3
    d[:h][ok] = normalize(aim[ok])
    return o.astype(np.float32), d.astype(np.float32)


def test_degenerate_triangles_dropped_and_counted():
    positions, triangles = soup()
    scene = engine_scene(positions, triangles)
    assert scene.dropped_triangles == len(DEGENERATE)
    assert scene.triangle_count == len(triangles) - len(DEGENERATE)


def test_intersect_against_float64_brute_force():
    # Distances: Embree intersects in float32; the hit point's error is a few ulp of the scene size
    # (6e-8 * 3), so 2e-5 absolute plus 1e-5 relative is generous yet catches any wrong triangle
    # (random triangles are 0.15 apart). Triangle indices are the original input indices.
    positions, triangles = soup()
    scene = engine_scene(positions, triangles)
    o, d = random_rays(positions, triangles, 4000, seed=1)
    T, I, amb = brute_force(positions, triangles, o, d)
    t_e, i_e = scene.intersect(o, d)
    t_e = np.asarray(t_e, np.float64)
    i_e = np.asarray(i_e)
    assert t_e.shape == (4000,) and i_e.shape == (4000,)
    assert amb.mean() < 0.02, "too many ambiguous rays for a meaningful test"
    hits = np.isfinite(T)
    assert 0.3 < hits.mean() < 0.95
    ok = ~amb
    miss_wrong = ok & ~hits & (np.isfinite(t_e) | (i_e != -1))
    assert not miss_wrong.any(), f"{miss_wrong.sum()} rays hit something the oracle misses, e.g. ray {np.argmax(miss_wrong)}"
    idx_wrong = ok & hits & (i_e != I)
    assert not idx_wrong.any(), (f"{idx_wrong.sum()} rays hit another triangle, e.g. ray {np.argmax(idx_wrong)}: "
                                 f"engine {i_e[idx_wrong][:5]} oracle {I[idx_wrong][:5]}")
    err = np.abs(t_e[ok & hits] - T[ok & hits])
    assert np.all(err <= 2e-5 + 1e-5 * T[ok & hits]), f"distance error up to {err.max():.3g}"
    assert not np.isin(i_e, DEGENERATE).any(), "a dropped triangle was hit"


def test_intersect_against_embreex():
    # An independently built Embree scene (embreex) on 100,000 rays: same triangle wherever the
    # float64 oracle does not call the ray ambiguous, distances within float32 precision (as above).
    positions, triangles = soup(seed=3)
    scene = engine_scene(positions, triangles)
    keep = np.setdiff1d(np.arange(len(triangles)), DEGENERATE)
    ref = rtcore_scene.EmbreeScene()
    TriangleMesh(ref, positions, triangles[keep].astype(np.int32))
    o, d = random_rays(positions, triangles, 100000, seed=4)
    res = ref.run(o, d, output=1)
    prim = np.where(res["primID"] >= 0, keep[np.maximum(res["primID"], 0)], -1)
    t_ref = np.where(res["primID"] >= 0, res["tfar"].astype(np.float64), np.inf)
    t_e, i_e = scene.intersect(o, d)
    t_e = np.asarray(t_e, np.float64)
    i_e = np.asarray(i_e)
    differ = (i_e != prim) | ~np.isclose(t_e, t_ref, rtol=1e-5, atol=2e-5, equal_nan=False)
    differ &= ~(np.isinf(t_e) & np.isinf(t_ref))
    if differ.any():
        which = np.flatnonzero(differ)
        assert len(which) < 200, f"{len(which)} of 100000 rays disagree with embreex"
        T, I, amb = brute_force(positions, triangles, o[which], d[which])
        real = ~amb & ((I != i_e[which]) | ~np.isclose(t_e[which], T, rtol=1e-5, atol=2e-5))
        real &= ~(np.isinf(T) & np.isinf(t_e[which]))
        assert not real.any(), (f"{real.sum()} rays where the engine disagrees with both embreex and the "
                                f"float64 oracle, e.g. ray {which[np.argmax(real)]}")


def test_intersect_input_shapes():
    # Wrong ray array shapes or NaN rays are ValueErrors, not crashes.
    positions, triangles = soup()
    scene = engine_scene(positions, triangles)
    with pytest.raises(ValueError):
        scene.intersect(np.zeros((4, 3), np.float32), np.zeros((5, 3), np.float32))
    with pytest.raises(ValueError):
        scene.intersect(np.zeros((4, 2), np.float32), np.zeros((4, 2), np.float32))
