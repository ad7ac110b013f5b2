"""If these fail, direct light samples a light's shape with a density other than the one it divides by (chi-square
on the sampled points or directions), or its irradiance estimate misses the analytic irradiance of that light."""
import math

import numpy as np
import pytest

from ppm_testlib import (SceneBuilder, centered_quad, chi_square_counts, frame_looking, normalize, ppm, translation)
from test_analytic_lights import polygon_irradiance, smoothstep, soft_spot_irradiance

P_FAIL = 1e-6   # as in test_sampling_chi_square.py
N = 100000      # samples per routine: 16 x 16 cells get 390 each
RECEIVER = np.array([0.3, -0.2, 0.0])
NORMAL = normalize([0.1, 0.2, 1.0])


def build(add):
    """A scene with one floor quad (far away, so that it is not an emitter issue) and the emitters `add` makes."""
    b = SceneBuilder()
    m = b.material("DIFFUSE")
    b.mesh(*centered_quad((0, 0, -50), (1, 0, 0), (0, 1, 0)), m)
    add(b)
    return b.build()


def frame(axis):
    """Two unit vectors perpendicular to axis and to each other."""
    axis = normalize(axis)
    t = normalize(np.cross(axis, [0.0, 0.0, 1.0] if abs(axis[2]) < 0.9 else [1.0, 0.0, 0.0]))
    return t, np.cross(axis, t)


def chi_square_uniform(a, b):
    """Pearson test that (a, b) are uniform on [0, 1)^2, 16 x 16 cells."""
    counts, _, _ = np.histogram2d(np.clip(a, 0, 1 - 1e-9), np.clip(b, 0, 1 - 1e-9), bins=[16, 16],
                                  range=[[0, 1], [0, 1]])
    stat, p = chi_square_counts(counts, np.full(counts.shape, len(a) / counts.size))
    assert p > P_FAIL, f"chi-square {stat:.1f} on {counts.size - 1} dof, p = {p:.2e}"


def check_mean(irradiance, expected, what):
    # The mean of N samples within 5 standard errors (iid bound; the scrambled Sobol points do better).
    e = irradiance[:, 0].astype(np.float64)
    se = e.std(ddof=1) / math.sqrt(len(e))
    assert abs(e.mean() - expected) <= 5 * se + 1e-6 * expected, (
        f"{what}: mean irradiance {e.mean():.6g}, expected {expected:.6g} +- 5*{se:.3g}")


def sampled_points(s):
    return RECEIVER + s["direction"].astype(np.float64) * s["distance"][:, None]


def cone_coordinates(directions, axis, cos_max):
    """(1 - cos theta) / (1 - cos_max) and phi / 2 pi about axis: uniform for a uniform cone."""
    t, b = frame(axis)
    d = directions.astype(np.float64)
    cos_theta = d @ normalize(axis)
    phi = (np.arctan2(d @ b, d @ t) / (2 * math.pi)) % 1.0
    return (1 - cos_theta) / (1 - cos_max), phi


def test_area_rectangle():
    # Uniform on the rectangle, also when the matrix scales and skews it: the light-local coordinates of the
    # sampled points are uniform on [-1, 1]^2. Irradiance: Lambert's polygon formula.
    m = frame_looking((0.8, 0.5, 1.5), (-0.3, -0.2, -1.0), scale=(1.5, 0.8, 1.0))
    m[:3, 1] += 0.3 * m[:3, 0]  # skew
    P, size = 100.0, (1.0, 0.6)
    scene = build(lambda b: b.light("AREA", m, P, area_shape="RECTANGLE", area_size=size))
    s = ppm.testing.sample_light(scene, 0, tuple(RECEIVER), tuple(NORMAL), N, seed=1)
    ax, ay = m[:3, 0] * size[0] / 2, m[:3, 1] * size[1] / 2
    q = sampled_points(s) - m[:3, 3]
    # solve q = x ax + y ay in the light's plane
    x, y = np.linalg.lstsq(np.c_[ax, ay], q.T, rcond=None)[0]
    assert np.abs(x).max() <= 1 + 1e-4 and np.abs(y).max() <= 1 + 1e-4
    chi_square_uniform((x + 1) / 2, (y + 1) / 2)
    corners = [m[:3, 3] + sx * ax + sy * ay for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    area = np.linalg.norm(np.cross(2 * ax, 2 * ay))
    E = polygon_irradiance(np.array(corners), P / (math.pi * area), NORMAL)(RECEIVER[None])[0]
    check_mean(s["irradiance"], E, "rectangle")


def test_area_ellipse():
    # Uniform on the ellipse: in the light's half-axis coordinates, r^2 and phi / 2 pi are uniform.
    m = frame_looking((-0.6, 0.4, 1.2), (0.2, -0.1, -1.0))
    P, size = 100.0, (1.2, 0.5)
    scene = build(lambda b: b.light("AREA", m, P, area_shape="ELLIPSE", area_size=size))
    s = ppm.testing.sample_light(scene, 0, tuple(RECEIVER), tuple(NORMAL), N, seed=2)
    ax, ay = m[:3, 0] * size[0] / 2, m[:3, 1] * size[1] / 2
    x, y = np.linalg.lstsq(np.c_[ax, ay], (sampled_points(s) - m[:3, 3]).T, rcond=None)[0]
    r2 = x * x + y * y
    assert r2.max() <= 1 + 1e-4
    chi_square_uniform(r2, (np.arctan2(y, x) / (2 * math.pi)) % 1.0)
    k = 256
    t = np.arange(k) * 2 * math.pi / k
    grow = math.sqrt((2 * math.pi / k) / math.sin(2 * math.pi / k))
    verts = m[:3, 3] + grow * (np.cos(t)[:, None] * ax + np.sin(t)[:, None] * ay)
    area = math.pi * np.linalg.norm(ax) * np.linalg.norm(ay)
    E = polygon_irradiance(verts, P / (math.pi * area), NORMAL)(RECEIVER[None])[0]
    check_mean(s["irradiance"], E, "ellipse")


@pytest.mark.parametrize("kind", ["POINT", "SPOT"])
def test_soft_falloff_disk(kind):
    # Soft falloff: a disk of radius r centred on the light and facing the receiver, sampled uniformly for a
    # point light (|y - c|^2 / r^2 and the angle about the axis uniform, y - c perpendicular to the axis):
    # E = I cos / (d^2 + r^2). A spot masks each point of the disk by the direction from it and samples the
    # disk by that mask; its mean must be the disk integral of soft_spot_irradiance.
    pos, r, P = np.array([0.5, 0.1, 1.3]), 0.4, 60.0
    axis = normalize([-0.1, -0.1, -1.0])
    size, blend = math.radians(20), 0.5  # the receiver, 7.7 degrees off the axis, is in the blend zone
    m = frame_looking(pos, axis) if kind == "SPOT" else translation(pos)
    scene = build(lambda b: b.light(kind, m, P, radius=r, soft_falloff=True, spot_size=size, spot_blend=blend))
    s = ppm.testing.sample_light(scene, 0, tuple(RECEIVER), tuple(NORMAL), N, seed=3)
    toward = normalize(RECEIVER - pos)
    q = sampled_points(s) - pos
    assert np.abs(q @ toward).max() < 1e-4, "the disk must face the receiver"
    assert np.linalg.norm(q, axis=1).max() <= r * (1 + 1e-4), "a point off the disk"
    if kind == "POINT":
        t, b = frame(toward)
        chi_square_uniform(np.sum(q * q, 1) / r ** 2, (np.arctan2(q @ b, q @ t) / (2 * math.pi)) % 1.0)
    d = np.linalg.norm(pos - RECEIVER)
    E = P / (4 * math.pi) * (-(toward @ NORMAL)) / (d ** 2 + r ** 2)
    if kind == "SPOT":
        ch = math.cos(size / 2)
        mask = smoothstep(((toward @ axis) - ch) / ((1 - ch) * blend))
        assert 0 < mask < 1, "the receiver should be in the blend zone"
        E = soft_spot_irradiance(pos, axis, r, P / (4 * math.pi), size, blend, NORMAL, radii=32, angles=64)(
            RECEIVER[None])[0]
    check_mean(s["irradiance"], E, f"{kind.lower()} with soft falloff")


def test_sphere_light():
    # A sphere (radius, no soft falloff): directions uniform in the cone it subtends, each ending on the
    # sphere; E = I cos / d^2 while the sphere is above the receiver's horizon.
    pos, r, P = np.array([-0.4, 0.6, 1.1]), 0.35, 60.0
    scene = build(lambda b: b.light("POINT", translation(pos), P, radius=r, soft_falloff=False))
    s = ppm.testing.sample_light(scene, 0, tuple(RECEIVER), tuple(NORMAL), N, seed=4)
    v = pos - RECEIVER
    d = np.linalg.norm(v)
    cos_max = math.sqrt(1 - r * r / (d * d))
    u, phi = cone_coordinates(s["direction"], v, cos_max)
    assert u.max() <= 1 + 1e-4
    chi_square_uniform(u, phi)
    assert np.abs(np.linalg.norm(sampled_points(s) - pos, axis=1) - r).max() < 1e-4, "not on the sphere"
    check_mean(s["irradiance"], P / (4 * math.pi) * (v / d) @ NORMAL / d ** 2, "sphere")


def test_sun_with_angle():
    # A sun of angle a: directions uniform in the cone of half angle a/2 about the direction towards it;
    # E = S cos(theta) on a receiver that sees the whole cone.
    towards = normalize([0.3, 0.2, 1.0])
    S, angle = 4.0, 0.5
    scene = build(lambda b: b.light("SUN", frame_looking((0, 0, 9), -towards), S, sun_angle=angle))
    s = ppm.testing.sample_light(scene, 0, tuple(RECEIVER), tuple(NORMAL), N, seed=5)
    assert np.all(np.isinf(s["distance"]))
    u, phi = cone_coordinates(s["direction"], towards, math.cos(angle / 2))
    assert u.max() <= 1 + 1e-4
    chi_square_uniform(u, phi)
    check_mean(s["irradiance"], S * towards @ NORMAL, "sun with angle")


def test_sun_without_angle_and_point_are_exact():
    # Delta lights need no sampling: every sample is the exact irradiance (float32 rounding only).
    towards = normalize([0.3, 0.2, 1.0])
    pos, P, S = np.array([0.5, 0.1, 1.3]), 60.0, 4.0
    scene = build(lambda b: (b.light("SUN", frame_looking((0, 0, 9), -towards), S),
                             b.light("POINT", translation(pos), P)))
    sun = ppm.testing.sample_light(scene, 0, tuple(RECEIVER), tuple(NORMAL), 100, seed=6)
    np.testing.assert_allclose(sun["irradiance"][:, 0], S * towards @ NORMAL, rtol=1e-5)
    point = ppm.testing.sample_light(scene, 1, tuple(RECEIVER), tuple(NORMAL), 100, seed=6)
    v = pos - RECEIVER
    d = np.linalg.norm(v)
    np.testing.assert_allclose(point["irradiance"][:, 0], P / (4 * math.pi) * (v / d) @ NORMAL / d ** 2, rtol=1e-5)
    np.testing.assert_allclose(point["distance"], d, rtol=1e-5)


def test_emissive_triangle():
    # Uniform on the triangle by area: with barycentrics (b1, b2), (b1 + b2)^2 and b2 / (b1 + b2) are uniform.
    # Both sides emit: a triangle seen from its back lights the receiver as from its front.
    a, b_, c = np.array([-0.5, 0.2, 1.0]), np.array([0.9, 0.0, 1.4]), np.array([0.2, 1.0, 0.8])
    L = 3.0

    def add(b):
        lamp = b.material("DIFFUSE", color=(0, 0, 0), emission=(L, L, L))
        b.mesh(np.array([a, b_, c]), np.array([[0, 2, 1]]), lamp)  # normal away from the receiver
    scene = build(add)
    assert scene.light_count == 1
    s = ppm.testing.sample_light(scene, 0, tuple(RECEIVER), tuple(NORMAL), N, seed=7)
    q = sampled_points(s) - a
    b1, b2 = np.linalg.lstsq(np.c_[b_ - a, c - a], q.T, rcond=None)[0]
    chi_square_uniform((b1 + b2) ** 2, b2 / (b1 + b2))
    E = polygon_irradiance(np.array([a, b_, c]), L, NORMAL)(RECEIVER[None])[0]
    check_mean(s["irradiance"], E, "emissive triangle")


def test_world():
    # A constant world: directions cosine-weighted about the normal (sin^2 theta and phi uniform), so every
    # sample's irradiance is exactly pi Lw.
    scene = build(lambda b: setattr(b, "world", (0.5, 0.5, 0.5)))
    assert scene.light_count == 1
    s = ppm.testing.sample_light(scene, 0, tuple(RECEIVER), tuple(NORMAL), N, seed=8)
    d = s["direction"].astype(np.float64)
    cos_theta = d @ NORMAL
    assert cos_theta.min() >= -1e-6
    t, b = frame(NORMAL)
    chi_square_uniform(1 - cos_theta ** 2, (np.arctan2(d @ b, d @ t) / (2 * math.pi)) % 1.0)
    np.testing.assert_allclose(s["irradiance"][:, 0], math.pi * 0.5, rtol=1e-5)


def test_area_light_behind_receiver_or_facing_away_gives_nothing():
    # One-sided area light facing away, and a light below the receiver's horizon: zero irradiance.
    m_up = frame_looking((0.3, -0.2, 1.0), (0, 0, 1))
    m_below = frame_looking((0.3, -0.2, -1.0), (0, 0, 1))
    scene = build(lambda b: (b.light("AREA", m_up, 100.0), b.light("AREA", m_below, 100.0)))
    for e in (0, 1):
        s = ppm.testing.sample_light(scene, e, tuple(RECEIVER), tuple(NORMAL), 1000, seed=9)
        assert np.all(s["irradiance"] == 0)
