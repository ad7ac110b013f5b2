"""If these fail, photons leave a light from the wrong places, in the wrong directions or with the wrong power."""
import math

import numpy as np
import pytest

from ppm_testlib import (SceneBuilder, centered_quad, chi_square_counts, frame_looking, normalize, ppm,
                         translation, weighted_bin_test)

# A p-value below this fails a goodness-of-fit test (about 30 such tests in the suite: a correct
# sampler fails one by chance with probability 3e-5).
P_FAIL = 1e-6
K = 5.0  # z-score allowed for a mean (normal tail 6e-7 per test)
N = 200000


def base_scene():
    b = SceneBuilder()
    m = b.material("DIFFUSE", color=(0.5, 0.5, 0.5))
    b.mesh(*centered_quad((0, 0, 0), (2, 0, 0), (0, 2, 0)), m)
    return b


def sample(builder, n=N, seed=0):
    scene = builder.build()
    ph = ppm.testing.sample_photons(scene, n, seed=seed)
    out = {k: np.asarray(v) for k, v in ph.items()}
    assert out["origin"].shape == (n, 3) and out["direction"].shape == (n, 3)
    assert out["power"].shape == (n, 3) and out["source"].shape == (n,)
    for k in ("origin", "direction", "power"):
        assert np.all(np.isfinite(out[k])), f"non-finite {k}"
    assert np.all(out["power"] >= 0), "negative photon power"
    np.testing.assert_allclose(np.linalg.norm(out["direction"], axis=1), 1.0, atol=1e-5)
    for k in ("origin", "direction", "power"):
        out[k] = out[k].astype(np.float64)
    return out, scene


def assert_mean_power(power, expected, what):
    """Mean photon power (= emitted flux, since each photon carries power before division by n) per
    channel, within K standard errors of the sample; 1e-5 relative for float32 when all are equal."""
    n = len(power)
    m = power.mean(0)
    se = power.std(0, ddof=1) / math.sqrt(n)
    expected = np.broadcast_to(np.asarray(expected, np.float64), (3,))
    tol = K * se + 1e-5 * np.abs(expected)
    assert np.all(np.abs(m - expected) <= tol), f"{what}: emitted power {m} != {expected} +- {tol}"


def local_frame(n):
    n = normalize(n)
    a = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
    t = normalize(np.cross(n, a))
    return t, np.cross(n, t), n


def cosine_lobe_test(directions, normal, what):
    """Directions cosine-distributed about normal: sin^2 and phi uniform (10 x 16 equiprobable cells)."""
    t, bt, n = local_frame(normal)
    c = directions @ n
    assert np.all(c >= -1e-5), f"{what}: {np.sum(c < -1e-5)} photons leave on the back side"
    sin2 = np.clip(1 - c ** 2, 0, 1 - 1e-12)
    phi = (np.arctan2(directions @ bt, directions @ t) / (2 * math.pi)) % 1.0
    counts, _, _ = np.histogram2d(sin2, phi, bins=[10, 16], range=[[0, 1], [0, 1]])
    stat, p = chi_square_counts(counts, np.full(counts.shape, len(directions) / counts.size))
    assert p > P_FAIL, f"{what}: directions not cosine-weighted, chi-square {stat:.1f}, p = {p:.2e}"


def uniform_sphere_test(directions, what):
    """Uniform on the sphere: z = cos theta and phi uniform (16 x 32 cells)."""
    z = (directions[:, 2] + 1) / 2
    phi = (np.arctan2(directions[:, 1], directions[:, 0]) / (2 * math.pi)) % 1.0
    counts, _, _ = np.histogram2d(np.clip(z, 0, 1 - 1e-12), phi, bins=[16, 32], range=[[0, 1], [0, 1]])
    stat, p = chi_square_counts(counts, np.full(counts.shape, len(directions) / counts.size))
    assert p > P_FAIL, f"{what}: not uniform over the sphere, chi-square {stat:.1f}, p = {p:.2e}"


# ---------------------------------------------------------------- point

@pytest.mark.parametrize("normalize_power,factor", [(True, 1.0), (False, 4.0)])
def test_point_light(normalize_power, factor):
    # Intensity P/(4 pi) (normalize) or P/pi (not): flux 4 pi I = P or 4 P. Isotropic, from the position.
    b = base_scene()
    pos = np.array([0.3, -0.2, 1.5])
    P = np.array([10.0, 20.0, 40.0])
    b.light("POINT", translation(pos), P, normalize=normalize_power)
    ph, scene = sample(b)
    np.testing.assert_allclose(ph["origin"], np.broadcast_to(pos, ph["origin"].shape), atol=1e-5)
    assert np.all(ph["source"] == 0)
    uniform_sphere_test(ph["direction"], "point light")
    assert_mean_power(ph["power"], factor * P, "point light")
    assert scene.light_count == 1


def test_point_light_with_radius():
    # A sphere of radius r and radiance P/(4 pi^2 r^2): photons start on its surface, cosine-weighted
    # about the outward normal, uniformly over the sphere; flux L * pi * 4 pi r^2 = P.
    b = base_scene()
    pos = np.array([0.3, -0.2, 1.5])
    r = 0.25
    b.light("POINT", translation(pos), 30.0, radius=r)
    ph, _ = sample(b)
    rel = ph["origin"] - pos
    dist = np.linalg.norm(rel, axis=1)
    np.testing.assert_allclose(dist, r, rtol=1e-4, err_msg="photons do not start on the light's sphere")
    nrm = rel / dist[:, None]
    uniform_sphere_test(nrm, "sphere light positions")
    # cosine about the local normal: sin^2 of the angle is uniform; pool all photons
    c = np.sum(nrm * ph["direction"], axis=1)
    assert np.all(c >= -1e-4), "a photon leaves the sphere light inwards"
    counts, _ = np.histogram(np.clip(1 - c ** 2, 0, 1 - 1e-12), bins=20, range=(0, 1))
    stat, p = chi_square_counts(counts, np.full(20, len(c) / 20))
    assert p > P_FAIL, f"sphere light: not cosine about the normal, chi-square {stat:.1f}, p = {p:.2e}"
    assert_mean_power(ph["power"], 30.0, "sphere light")


# ---------------------------------------------------------------- spot

def smoothstep(x):
    x = np.clip(x, 0, 1)
    return x * x * (3 - 2 * x)


@pytest.mark.parametrize("blend", [0.0, 0.5, 1.0])
def test_spot_light(blend):
    # A point light (I = P/(4 pi)) masked by smoothstep((cos t - cos h)/((1 - cos h) blend)) about
    # local -Z; power not renormalized: flux (P/2)(1 - cos h)(1 - blend/2). Power-weighted histogram
    # over 12 bins of cos t x 8 bins of phi against the integral of the mask (Simpson, our own).
    b = base_scene()
    pos = np.array([0.1, 0.2, 1.8])
    axis = normalize([0.3, -0.2, -1.0])
    size = math.radians(70)
    P = 100.0
    b.light("SPOT", frame_looking(pos, axis), P, spot_size=size, spot_blend=blend)
    ph, _ = sample(b)
    np.testing.assert_allclose(ph["origin"], np.broadcast_to(pos, ph["origin"].shape), atol=1e-5)
    ch = math.cos(size / 2)
    c = ph["direction"] @ axis
    w = ph["power"][:, 1]
    outside = c < ch - 1e-5
    assert w[outside].sum() == 0, f"{outside.sum()} photons with power outside the cone"
    expected_flux = P / 2 * (1 - ch) * (1 - blend / 2)
    assert_mean_power(ph["power"], expected_flux, f"spot blend {blend}")

    nb_c, nb_phi = 12, 8
    edges = np.linspace(ch, 1, nb_c + 1)
    per_bin = []
    for i in range(nb_c):
        xs = np.linspace(edges[i], edges[i + 1], 2001)
        mask = smoothstep((xs - ch) / ((1 - ch) * blend)) if blend > 0 else (xs > ch).astype(float)
        integral = np.trapz(mask, xs)
        per_bin += [P / (4 * math.pi) * integral * 2 * math.pi / nb_phi] * nb_phi
    t, bt, _ = local_frame(axis)
    phi = (np.arctan2(ph["direction"] @ bt, ph["direction"] @ t) / (2 * math.pi)) % 1.0
    ci = np.clip(np.searchsorted(edges, c) - 1, 0, nb_c - 1)
    pi_ = np.minimum((phi * nb_phi).astype(int), nb_phi - 1)
    bins = np.where(outside, -1, ci * nb_phi + pi_)
    stat, p, z = weighted_bin_test(bins, w, np.array(per_bin))
    assert p > P_FAIL, f"spot blend {blend}: power per direction bin wrong, stat {stat:.1f}, worst z {z[np.argmax(abs(z))]:.1f}"


# ---------------------------------------------------------------- area

AREA_CASES = [
    # shape, size, matrix scale (x, y), world area factor of size product
    ("SQUARE", (0.8, 0.8), (1.0, 1.0)),
    ("RECTANGLE", (1.0, 0.4), (1.5, 0.5)),
    ("DISK", (0.9, 0.9), (1.0, 1.0)),
    ("ELLIPSE", (1.2, 0.5), (0.7, 1.3)),
]


def area_of(shape, size, scale):
    a, bsz = (size[0], size[0]) if shape in ("SQUARE", "DISK") else size
    base = a * bsz if shape in ("SQUARE", "RECTANGLE") else math.pi / 4 * a * bsz
    return base * scale[0] * scale[1], a, bsz


@pytest.mark.parametrize("shape,size,scale", AREA_CASES)
@pytest.mark.parametrize("normalize_power", [True, False])
def test_area_light(shape, size, scale, normalize_power):
    # One-sided radiance P/(pi A) towards local -Z (P/pi without normalize), A the world area with the
    # matrix scale: flux P (or P * A). Positions uniform over the shape, directions cosine about -Z.
    b = base_scene()
    pos = np.array([0.2, -0.1, 1.2])
    axis = normalize([0.2, 0.3, -1.0])
    m = frame_looking(pos, axis, scale=(scale[0], scale[1], 1.0))
    P = np.array([20.0, 10.0, 5.0])
    b.light("AREA", m, P, normalize=normalize_power, area_shape=shape, area_size=size)
    ph, _ = sample(b)
    A, a, bsz = area_of(shape, size, scale)
    local = (np.linalg.inv(m) @ np.c_[ph["origin"], np.ones(len(ph["origin"]))].T).T[:, :3]
    assert np.all(np.abs(local[:, 2]) < 1e-4), "photons start off the light's plane"
    x, y = local[:, 0] / a + 0.5, local[:, 1] / bsz + 0.5
    if shape in ("SQUARE", "RECTANGLE"):
        assert np.all((x > -1e-5) & (x < 1 + 1e-5) & (y > -1e-5) & (y < 1 + 1e-5)), "photons start outside"
        counts, _, _ = np.histogram2d(np.clip(x, 0, 1 - 1e-9), np.clip(y, 0, 1 - 1e-9), bins=12,
                                      range=[[0, 1], [0, 1]])
    else:
        rho2 = (2 * x - 1) ** 2 + (2 * y - 1) ** 2
        assert np.all(rho2 < 1 + 1e-4), "photons start outside the ellipse"
        phi = (np.arctan2(2 * y - 1, 2 * x - 1) / (2 * math.pi)) % 1.0
        counts, _, _ = np.histogram2d(np.clip(rho2, 0, 1 - 1e-9), phi, bins=[8, 16], range=[[0, 1], [0, 1]])
    stat, p = chi_square_counts(counts, np.full(counts.shape, N / counts.size))
    assert p > P_FAIL, f"{shape}: positions not uniform, chi-square {stat:.1f}, p = {p:.2e}"
    cosine_lobe_test(ph["direction"], axis, f"{shape} area light")
    assert_mean_power(ph["power"], P * (1.0 if normalize_power else A), f"{shape} area light")


# ---------------------------------------------------------------- sun

def test_sun_light():
    # Irradiance S on a plane facing the sun, direction local -Z. Photons start upstream of all geometry;
    # the power crossing a disk of radius 1 perpendicular to the sun at the scene centre is S * pi,
    # uniformly spread over it (6 x 12 power-weighted cells in (r^2, phi)).
    b = base_scene()
    d = normalize([0.3, -0.4, -1.0])
    S = np.array([2.0, 3.0, 4.0])
    b.light("SUN", frame_looking((5.0, 5.0, 5.0), d), S)
    ph, scene = sample(b, 400000)
    np.testing.assert_allclose(ph["direction"], np.broadcast_to(d, ph["direction"].shape), atol=1e-5)
    verts = b.arrays()["positions"].astype(np.float64)
    assert (ph["origin"] @ d).max() <= (verts @ d).min() + 1e-4, "sun photons start downstream of geometry"
    q = -ph["origin"]
    perp = q - (q @ d)[:, None] * d
    t, bt, _ = local_frame(d)
    r2 = np.sum(perp ** 2, 1)
    inside = r2 < 1.0
    sel = np.where(inside[:, None], ph["power"], 0.0)
    n = len(sel)
    for c in range(3):
        m = sel[:, c].mean()
        se = sel[:, c].std(ddof=1) / math.sqrt(n)
        assert abs(m - S[c] * math.pi) <= K * se + 1e-5 * S[c], (
            f"channel {c}: power through a unit disk {m:.5g}, expected {S[c] * math.pi:.5g} +- {K * se:.2g}")
    phi = (np.arctan2(-(perp @ bt), -(perp @ t)) / (2 * math.pi)) % 1.0
    bins = np.where(inside, np.minimum((r2 * 6).astype(int), 5) * 12 + np.minimum((phi * 12).astype(int), 11), -1)
    stat, p, z = weighted_bin_test(bins, ph["power"][:, 1], np.full(72, S[1] * math.pi / 72))
    assert p > P_FAIL, f"sun: power not uniform across the beam, stat {stat:.1f}, worst z {z[np.argmax(abs(z))]:.1f}"


# ---------------------------------------------------------------- emissive triangles

def test_emissive_triangles():
    # Two-sided Lambertian emitters of radiance Le: flux 2 pi Le A each, origins uniform over the
    # triangle (s = b1 + b2 has s^2 uniform, b2/s uniform), directions cosine about +-normal, half each side.
    b = base_scene()
    tri_a = np.array([[-1.0, -1.0, 1.0], [1.0, -1.0, 1.2], [-1.0, 1.0, 1.5]])
    tri_b = np.array([[0.5, 0.5, 0.5], [0.9, 0.5, 0.5], [0.5, 0.6, 0.9]])
    le_a, le_b = np.array([1.0, 2.0, 3.0]), np.array([5.0, 5.0, 5.0])
    ma = b.material("DIFFUSE", color=(0.2, 0.2, 0.2), emission=le_a)
    mb = b.material("DIFFUSE", color=(0.0, 0.0, 0.0), emission=le_b)
    b.mesh(tri_a, [[0, 1, 2]], ma)
    b.mesh(tri_b, [[0, 1, 2]], mb)
    ph, scene = sample(b, 300000)
    assert scene.light_count == 2
    srcs = sorted(set(ph["source"].tolist()))
    assert srcs == [0, 1], f"sources {srcs}"
    for j, (tri, le) in enumerate([(tri_a, le_a), (tri_b, le_b)]):
        e1, e2 = tri[1] - tri[0], tri[2] - tri[0]
        nrm = np.cross(e1, e2)
        area = np.linalg.norm(nrm) / 2
        nrm = nrm / np.linalg.norm(nrm)
        sel = ph["source"] == j
        o = ph["origin"][sel] - tri[0]
        assert np.all(np.abs(o @ nrm) < 1e-4), f"triangle {j}: photons start off the triangle"
        bary = np.linalg.lstsq(np.c_[e1, e2], o.T, rcond=None)[0].T
        s = bary.sum(1)
        assert np.all((bary > -1e-4).all(1) & (s < 1 + 1e-4)), f"triangle {j}: photons start outside"
        s = np.clip(s, 1e-12, 1 - 1e-12)
        counts, _, _ = np.histogram2d(s ** 2, np.clip(bary[:, 1] / s, 0, 1 - 1e-12), bins=8,
                                      range=[[0, 1], [0, 1]])
        stat, p = chi_square_counts(counts, np.full(counts.shape, sel.sum() / counts.size))
        assert p > P_FAIL, f"triangle {j}: positions not uniform, chi-square {stat:.1f}, p = {p:.2e}"
        dirs = ph["direction"][sel]
        c = dirs @ nrm
        front = c > 0
        nf, ns = front.sum(), len(c)
        assert abs(nf - ns / 2) <= K * math.sqrt(ns / 4) + 1, f"triangle {j}: {nf} of {ns} on the front"
        cosine_lobe_test(np.where(front[:, None], dirs, -dirs), nrm, f"triangle {j}")
        # flux of this source: the mean over all photons of power * [source == j]
        assert_mean_power(np.where(sel[:, None], ph["power"], 0.0), 2 * math.pi * le * area, f"triangle {j}")


# ---------------------------------------------------------------- world

def test_world_background():
    # Constant radiance Lw from all directions: the power crossing a small disk inside the scene from
    # either side is pi * Lw * (disk area), whatever surface the engine emits world photons from.
    b = base_scene()
    m = b.material("DIFFUSE")
    b.mesh(*centered_quad((0, 0, 2), (2, 0, 0), (0, 2, 0)), m)  # scene spans z in [0, 2]
    Lw = np.array([0.5, 0.25, 1.0])
    b.world = Lw
    ph, scene = sample(b, 400000)
    assert np.all(ph["source"] == 0) and scene.light_count == 1
    z0, rho = 1.0, 0.6
    o, d = ph["origin"], ph["direction"]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (z0 - o[:, 2]) / d[:, 2]
    hit = (t > 0) & np.isfinite(t)
    pts = o + np.where(hit, t, 0)[:, None] * d
    hit &= pts[:, 0] ** 2 + pts[:, 1] ** 2 < rho ** 2
    expected = math.pi * Lw * math.pi * rho ** 2
    for side, sel in (("from above", hit & (d[:, 2] < 0)), ("from below", hit & (d[:, 2] > 0))):
        assert_mean_power(np.where(sel[:, None], ph["power"], 0.0), expected, f"world {side}")


# ---------------------------------------------------------------- all together

def test_sources_in_proportion_to_power():
    # Lights first in input order, then emissive triangles, then the world. Each source's mean
    # photon power is its flux; photon counts are in proportion to (luminance) power: binomial, K sigma.
    b = base_scene()
    b.light("POINT", translation((0, 0, 1.5)), 10.0)
    b.light("AREA", frame_looking((0.5, 0, 1.0), (0, 0, -1)), 30.0, area_size=(0.5, 0.5))
    tri = np.array([[-1.0, -1.0, 1.0], [1.0, -1.0, 1.0], [-1.0, 1.0, 1.0]])
    me = b.material("DIFFUSE", color=(0, 0, 0), emission=(1.0, 1.0, 1.0))
    b.mesh(tri, [[0, 1, 2]], me)
    b.world = (0.05, 0.05, 0.05)
    ph, scene = sample(b, 400000)
    assert scene.light_count == 4
    n = len(ph["source"])
    flux = {0: 10.0, 1: 30.0, 2: 2 * math.pi * 1.0 * 2.0}
    for j in range(4):
        sel = ph["source"] == j
        pw = np.where(sel[:, None], ph["power"], 0.0)
        if j in flux:
            assert_mean_power(pw, flux[j], f"source {j}")
    # total_power is the luminance of all emitted power: the mean luminance of a photon's power,
    # within K standard errors of that mean (1e-5 relative when all photons carry the same power).
    lum = ph["power"] @ np.array([0.2126, 0.7152, 0.0722])
    total = scene.total_power
    tol = K * lum.std(ddof=1) / math.sqrt(n) + 1e-5 * total
    assert abs(total - lum.mean()) <= tol, f"total_power {total} vs photons {lum.mean()} +- {tol}"
    for j in flux:  # the world's flux depends on the engine's bounding region: not tested here
        f = flux[j] / total
        k = np.sum(ph["source"] == j)
        assert abs(k - n * f) <= K * math.sqrt(n * f * (1 - f)) + 1, f"source {j}: {k} photons, expected {n * f:.0f}"


# ---------------------------------------------------------------- aimed at the scene

def plane_hits(ph, half=2.0):
    """Which photons meet base_scene()'s plane (z = 0, |x|, |y| <= half) on their first segment."""
    o, d = ph["origin"], ph["direction"]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -o[:, 2] / d[:, 2]
    p = o + t[:, None] * d
    return (t > 0) & (np.abs(p[:, 0]) <= half) & (np.abs(p[:, 1]) <= half)


def flux_onto_plane(irradiance, half=2.0, n=96):
    """The flux a field of irradiance E(points (..., 3)) puts on the plane: Gauss-Legendre n x n."""
    x, w = np.polynomial.legendre.leggauss(n)
    X, Y = np.meshgrid(half * x, half * x, indexing="ij")
    pts = np.stack([X, Y, np.zeros_like(X)], -1)
    return float(np.sum(irradiance(pts) * np.outer(w, w)) * half * half)


def point_irradiance(position, intensity, axis=None, cos_half=None, blend=None):
    def E(p):
        v = position - p
        d = np.linalg.norm(v, axis=-1)
        e = intensity * v[..., 2] / d ** 3
        if axis is not None:
            cos_t = -(v @ axis) / d
            e = e * np.where(cos_t > cos_half, smoothstep((cos_t - cos_half) / ((1 - cos_half) * blend)), 0.0)
        return e
    return E


def aimed_cases():
    from test_analytic_lights import polygon_irradiance
    far = np.array([12.0, -9.0, 14.0])  # 20 from the plane's centre, its bounding sphere (radius 2.8) 8 degrees wide
    spot_axis = normalize(-far + (1.0, 0.5, 0.0))
    rect = frame_looking((6.0, 3.0, 8.0), normalize((-6.0, -3.0, -8.0)), scale=(1.0, 0.5, 1.0))
    corners = np.array([rect[:3, 3] + sx * rect[:3, 0] / 2 + sy * rect[:3, 1] / 2
                        for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
    rect_area = 0.5
    return {
        # a point light (flux P) far outside the scene: I = P / (4 pi)
        "point": (dict(kind="POINT", matrix=translation(far), strength=100.0),
                  point_irradiance(far, 100.0 / (4 * math.pi))),
        # a sphere of radius 1 far outside: wholly above the plane, the point light's irradiance
        "sphere": (dict(kind="POINT", matrix=translation(far), strength=100.0, radius=1.0),
                   point_irradiance(far, 100.0 / (4 * math.pi))),
        # a wide spot whose cone holds the scene, off its axis by a little
        "spot": (dict(kind="SPOT", matrix=frame_looking(far, spot_axis), strength=100.0,
                      spot_size=math.radians(120), spot_blend=0.5),
                 point_irradiance(far, 100.0 / (4 * math.pi), spot_axis, math.cos(math.radians(60)), 0.5)),
        # an area light (0.5 m^2) 10 from the plane's centre facing it: radiance P / (pi A)
        "area": (dict(kind="AREA", matrix=rect, strength=100.0, area_shape="SQUARE", area_size=(1.0, 1.0)),
                 polygon_irradiance(corners, 100.0 / (math.pi * rect_area))),
    }


@pytest.mark.parametrize("case", ["point", "sphere", "spot", "area"])
def test_photons_of_a_light_outside_the_scene_aim_at_it(case):
    # A light far from the scene sends its photons into the cone that can meet the scene (or, for an area light,
    # from each point into the cone of the scene's bounding sphere), and weights them so that the flux they bring
    # onto the plane is the light's: the mean of power x [photon meets the plane] is the flux onto the plane,
    # integrated from the light's closed-form irradiance, within K standard errors. Unaimed, the fraction of
    # photons meeting the plane would be that flux over the light's whole flux (0.3-4% here); aimed, every photon
    # goes towards the bounding sphere, and the plane fills at least a fifth of its disk from these lights.
    light, irradiance = aimed_cases()[case]
    b = base_scene()
    b.light(light.pop("kind"), light.pop("matrix"), light.pop("strength"), **light)
    ph, scene = sample(b)
    hits = plane_hits(ph)
    expected = flux_onto_plane(irradiance)
    assert_mean_power(np.where(hits[:, None], ph["power"], 0.0), expected, f"{case}: flux onto the plane")
    # the light's whole flux: P, or for the spot (P/2)(1 - cos h)(1 - blend/2) as in test_spot_light
    flux = 100.0 * (0.5 * (1 - math.cos(math.radians(60))) * (1 - 0.25) if case == "spot" else 1.0)
    assert hits.mean() > 0.2, f"{case}: only {hits.mean():.3f} of the photons meet the plane"
    assert hits.mean() > 5 * expected / flux, (case, hits.mean(), expected / flux)


def test_photons_of_a_light_inside_a_closed_box_all_stay_in_it():
    # A point light inside a closed box (the whole scene): aiming changes nothing, every photon meets a wall, and
    # the mean photon power is the light's flux.
    from ppm_testlib import box_inward
    b = SceneBuilder()
    b.meshes(box_inward((-1, -1, -1), (1, 1, 1)), b.material("DIFFUSE"))
    b.light("POINT", translation((0.3, 0.2, -0.4)), 40.0)
    ph, scene = sample(b)
    assert_mean_power(ph["power"], 40.0, "light in a box")
    uniform_sphere_test(ph["direction"], "light in a box")
