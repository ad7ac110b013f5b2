"""If these fail, direct light from a point, spot, sun, area light, emissive mesh or the world lands on a diffuse plane
with the wrong irradiance, by photons or by light sampling (every test runs in both direct_light modes)."""
import math

import numpy as np
import pytest

from ppm_testlib import (SceneBuilder, camera, centered_quad, check_against_reference, frame_looking,
                         normalize, ppm, quad, render_seeds, translation)

RES = 32
VIEW = 3.0          # orthographic view of [-1.5, 1.5]^2 of a 6 x 6 plane: every pixel is >= 1.5 from an edge
R0 = 0.1            # initial radius, world units (about one pixel, 0.094)
ALBEDO = np.array([0.8, 0.5, 0.2])
SEEDS = (1, 2, 3, 4)
PASSES = 32
PHOTONS = 40000
# The physics is tested with standard PPM at a fixed alpha, whose per-pixel noise is homogeneous (see
# check_against_reference); the adaptive alpha is tested globally in test_adaptive_default_settings.
FIXED = dict(alpha_mode="FIXED", alpha=2 / 3)


def plane_scene():
    b = SceneBuilder()
    m = b.material("DIFFUSE", color=ALBEDO)
    b.mesh(*centered_quad((0, 0, 0), (3, 0, 0), (0, 3, 0)), m)
    return b


def view_camera():
    return camera(frame_looking((0, 0, 5), (0, 0, -1)), (RES, RES), projection="ORTHOGRAPHIC", ortho_scale=VIEW)


def film_points(sub):
    """Plane points (H, W, sub*sub, 3) of a sub x sub grid inside each pixel of our own orthographic model:
    local x = world x, local y = world y, row 0 at +y."""
    off = (np.arange(sub) + 0.5) / sub
    j = (np.arange(RES)[:, None] + off[None]).reshape(-1)
    x = -VIEW / 2 + j * VIEW / RES
    y = VIEW / 2 - j * VIEW / RES
    X = np.broadcast_to(x.reshape(RES, sub)[None, :, None, :], (RES, RES, sub, sub))
    Y = np.broadcast_to(y.reshape(RES, sub)[:, None, :, None], (RES, RES, sub, sub))
    return np.stack([X, Y, np.zeros_like(X)], -1).reshape(RES, RES, sub * sub, 3)


def kernel_nodes(n_r=6, n_phi=12):
    """Quadrature of the Epanechnikov kernel on the unit disk: offsets (k, 2) and weights (k,), sum 1."""
    xg, wg = np.polynomial.legendre.leggauss(n_r)
    r = (xg + 1) / 2
    wr = wg / 2 * (2 / math.pi) * (1 - r ** 2) * r
    phi = np.arange(n_phi) * 2 * math.pi / n_phi
    off = np.stack([np.outer(r, np.cos(phi)), np.outer(r, np.sin(phi))], -1).reshape(-1, 2)
    w = np.repeat(wr, n_phi) * (2 * math.pi / n_phi)
    return off, w / w.sum()


def reference_band(irradiance, sub=4, nodes=(6, 12)):
    """Exact radiance rho/pi * E averaged over each pixel (box filter), and the band of what a kernel
    estimate at any radius in [0, R0] can give: min/max over R in {0, R0/2, R0} of the pixel-averaged
    kernel-smoothed radiance (for fields this smooth the smoothed value moves monotonically with R)."""
    pts = film_points(sub)
    off, w = kernel_nodes(*nodes)
    vals = [irradiance(pts).mean(-1)]
    for R in (R0 / 2, R0):
        p = pts[..., None, :] + R * np.concatenate([off, np.zeros((len(off), 1))], 1)
        e = np.zeros(pts.shape[:3])
        for i in range(RES):  # row by row to bound memory
            e[i] = irradiance(p[i]) @ w
        vals.append(e.mean(-1))
    vals = np.array(vals)
    lo = vals.min(0)[..., None] * ALBEDO / math.pi
    hi = vals.max(0)[..., None] * ALBEDO / math.pi
    exact = vals[0][..., None] * ALBEDO / math.pi
    return exact, lo, hi


def polygon_irradiance(vertices, radiance, normal=(0, 0, 1)):
    """Irradiance at points from a Lambertian polygon of uniform radiance entirely in front of them
    (Lambert's contour formula: E = L/2 * sum_i angle_i * (n . unit(r_i x r_i+1)))."""
    V = np.asarray(vertices, np.float64)
    n = np.asarray(normal, np.float64)

    def E(p):
        r = normalize(V - p[..., None, :])
        r1 = np.roll(r, -1, axis=-2)
        cr = np.cross(r, r1)
        ang = np.arccos(np.clip(np.sum(r * r1, -1), -1, 1))
        g = cr / np.maximum(np.linalg.norm(cr, axis=-1, keepdims=True), 1e-300)
        return np.abs(radiance / 2 * np.sum(ang * (g @ n), -1))
    return E


def smoothstep(x):
    x = np.clip(x, 0, 1)
    return x * x * (3 - 2 * x)


def run_and_check(builder, irradiance, what, direct_light, sub=4, nodes=(6, 12), settings=FIXED, per_pixel=True):
    # Tolerances (see check_against_reference): per pixel 5.5 sigma of the mean of 4 seeds, sigma from
    # the seeds' spread; plus the kernel-bias band computed from the exact field. Globally 4.5 sigma.
    scene = builder.build()
    imgs, r = render_seeds(scene, view_camera(), PASSES, SEEDS, photons_per_pass=PHOTONS,
                           initial_radius=R0, threads=0, direct_light=direct_light, **settings)
    exact, lo, hi = reference_band(irradiance, sub, nodes)
    mask = np.ones((RES, RES), bool)
    check_against_reference(imgs, lo, hi, mask, what=f"{what} ({direct_light})", per_pixel=per_pixel)
    return imgs, exact


POINT_POSITION = np.array([0.4, -0.3, 1.2])
POINT_POWER = 50.0


def point_light_case(radius=0.0, soft_falloff=False):
    """The plane under a point light of power P at POINT_POSITION, and its irradiance, I = P / (4 pi):
    E = I cos / d^2 for a point (radius 0) and for a sphere of that radius wholly above the plane's
    horizon; with soft_falloff, Blender's disk of that radius facing each receiver, E = I cos / (d^2 + r^2)."""
    b = plane_scene()
    b.light("POINT", translation(POINT_POSITION), POINT_POWER, radius=radius, soft_falloff=soft_falloff)

    def E(p):
        v = POINT_POSITION - p
        d = np.linalg.norm(v, axis=-1)
        falloff = d ** 2 + radius ** 2 if soft_falloff else d ** 2
        return POINT_POWER / (4 * math.pi) * (v[..., 2] / d) / falloff
    return b, E


def test_point_light(direct_light):
    # E = I cos / d^2 with I = P / (4 pi): at height h, E = P h / (4 pi d^3).
    run_and_check(*point_light_case(), "point light", direct_light)


def test_point_light_with_soft_falloff(direct_light):
    # Blender's default for a point light with a radius r (use_soft_falloff): a disk of radius r facing
    # each receiver, E = I cos / (d^2 + r^2) (BLENDER-CONVENTIONS). r = 0.5 at height 1.2 moves E by up to
    # 15% from the point light's I cos / d^2, many noise sigmas: a sphere model would fail here.
    run_and_check(*point_light_case(radius=0.5, soft_falloff=True), "point light, soft falloff", direct_light)


def test_adaptive_default_settings(direct_light):
    # The same point light with the default adaptive alpha: the image mean stays on the analytic value
    # (global test; the kernel-bias band still bounds the bias since every radius stays <= R0).
    run_and_check(*point_light_case(), "point light, adaptive alpha", direct_light, settings={}, per_pixel=False)


def test_spot_light(direct_light):
    # The point-light irradiance times smoothstep((cos t - cos(size/2)) / ((1 - cos(size/2)) blend)),
    # t the angle from the spot's axis (local -Z, here tilted 11 degrees): the rim falls inside the view.
    b = plane_scene()
    pos = np.array([0.0, 0.0, 2.0])
    axis = normalize([0.0, 0.2, -1.0])
    P, size, blend = 100.0, math.radians(70), 0.4
    b.light("SPOT", frame_looking(pos, axis), P, spot_size=size, spot_blend=blend)
    ch = math.cos(size / 2)

    def E(p):
        v = pos - p
        d = np.linalg.norm(v, axis=-1)
        cos_t = -(v @ axis) / d
        return P / (4 * math.pi) * v[..., 2] / d ** 3 * smoothstep((cos_t - ch) / ((1 - ch) * blend))
    imgs, exact = run_and_check(b, E, "spot light", direct_light)
    dark = exact[..., 1] == 0
    assert dark.sum() > 20, "the view should include a region outside the cone"


def soft_spot_irradiance(pos, axis, radius, intensity, size, blend, normal=(0.0, 0.0, 1.0), radii=8, angles=16):
    """Irradiance at points (..., 3) with unit `normal` from a spot with a radius and Blender's soft falloff:
    a disk of radiance I / (pi r^2) facing each receiver, each of its points masked by the direction from it
    (as in Cycles). The disk integral of L mask cos_receiver cos_disk / d^2 by Gauss quadrature in the radius
    and the midpoint rule in the angle (the integrand is smooth over the disk)."""
    normal = np.asarray(normal, np.float64)
    ch = math.cos(size / 2)
    xg, wg = np.polynomial.legendre.leggauss(radii)
    rho = (xg + 1) / 2                                                # node radii, in units of r
    area_weights = wg / 2 * rho * radius ** 2 * (2 * math.pi / angles)  # they sum to pi r^2
    phi = np.arange(angles) * 2 * math.pi / angles

    def E(p):
        to_point = p - pos
        facing = to_point / np.linalg.norm(to_point, axis=-1, keepdims=True)  # the disk's normal
        t = normalize(np.cross(facing, [1.0, 0.0, 0.0]))
        u = np.cross(facing, t)
        total = np.zeros(p.shape[:-1])
        for node_radius, weight in zip(rho * radius, area_weights):
            for angle in phi:
                v = p - (pos + node_radius * (np.cos(angle) * t + np.sin(angle) * u))
                dist = np.linalg.norm(v, axis=-1)
                cos_disk = np.sum(v * facing, -1) / dist
                cos_receiver = np.clip(-(v @ normal) / dist, 0, None)
                mask = smoothstep((v @ axis / dist - ch) / ((1 - ch) * blend))
                total += intensity / (math.pi * radius ** 2) * mask * cos_receiver * cos_disk / dist ** 2 * weight
        return total
    return E


def test_spot_light_with_a_radius():
    # With a radius (and Blender's soft falloff) the rim of the cone softens by the light's size, as in Cycles
    # (soft_spot_irradiance). Photons leave the centre (the rim stays hard with 'PHOTONS', as test_spot_light
    # checks), so only sampled direct light is held to it.
    b = plane_scene()
    pos, axis = np.array([0.0, 0.0, 2.0]), normalize([0.0, 0.25, -1.0])
    P, size, blend, r = 100.0, math.radians(60), 0.3, 0.3
    b.light("SPOT", frame_looking(pos, axis), P, spot_size=size, spot_blend=blend, radius=r, soft_falloff=True)
    E = soft_spot_irradiance(pos, axis, r, P / (4 * math.pi), size, blend)
    run_and_check(b, E, "spot light with a radius", "SAMPLED", sub=2, nodes=(4, 8))


def test_sun_light(direct_light):
    # E = S cos(theta) everywhere, theta between the plane normal and the direction towards the sun.
    b = plane_scene()
    d = normalize([0.3, -0.2, -1.0])
    S = 3.0
    b.light("SUN", frame_looking((0, 0, 10), d), S)
    run_and_check(b, lambda p: np.full(p.shape[:-1], S * -d[2]), "sun", direct_light)


AREA_CASES = {
    # id: (shape, size, world matrix); all outside the orthographic view column, facing the plane
    "square": ("SQUARE", (1.0, 1.0), frame_looking((2.2, 0.3, 1.0), (0, 0, -1))),
    "rectangle tilted and scaled": ("RECTANGLE", (1.0, 0.5),
                                    frame_looking((2.4, -0.4, 1.1), (-0.5, 0.0, -0.866), scale=(1.5, 1.0, 1.0))),
    "disk": ("DISK", (1.2, 1.2), frame_looking((-2.3, -0.5, 0.9), (0.3, 0.2, -1.0))),
    "ellipse": ("ELLIPSE", (1.4, 0.7), frame_looking((2.3, 0.4, 1.0), (-0.2, 0.1, -1.0))),
}


@pytest.mark.parametrize("case", list(AREA_CASES))
def test_area_light(case, direct_light):
    # One-sided radiance L = P / (pi A), A the world area (matrix scale included), towards local -Z;
    # irradiance from Lambert's polygon formula (disk: a 64-gon of the same area; its irradiance differs by < 1e-4, far below the noise).
    shape, size, m = AREA_CASES[case]
    b = plane_scene()
    P = 200.0
    b.light("AREA", m, P, area_shape=shape, area_size=size)
    sx, sy = np.linalg.norm(m[:3, 0]), np.linalg.norm(m[:3, 1])
    if shape in ("SQUARE", "RECTANGLE"):
        a, c = (size[0], size[0]) if shape == "SQUARE" else size
        local = np.array([[-a / 2, -c / 2], [a / 2, -c / 2], [a / 2, c / 2], [-a / 2, c / 2]])
        area = a * c * sx * sy
        sub, nodes = 4, (6, 12)
    else:
        k = 64
        t = np.arange(k) * 2 * math.pi / k
        grow = math.sqrt((2 * math.pi / k) / math.sin(2 * math.pi / k))  # the 64-gon gets the disk's area
        local = np.c_[size[0] / 2 * np.cos(t), size[1] / 2 * np.sin(t)] * grow
        area = math.pi / 4 * size[0] * size[1] * sx * sy
        sub, nodes = 2, (4, 8)
    verts = (m @ np.c_[local, np.zeros(len(local)), np.ones(len(local))].T).T[:, :3]
    assert verts[:, 2].min() > 0.3, "the light must stay above the plane"
    run_and_check(b, polygon_irradiance(verts, P / (math.pi * area)), f"area light {case}", direct_light, sub, nodes)


def test_area_light_faces_away(direct_light):
    # An area light facing up (local -Z = world +Z) sends nothing to a plane below it: exactly black.
    b = plane_scene()
    b.light("AREA", frame_looking((0, 0, 1), (0, 0, 1)), 200.0)
    scene = b.build()
    imgs, _ = render_seeds(scene, view_camera(), 4, (0,), photons_per_pass=20000, initial_radius=R0,
                           direct_light=direct_light)
    assert np.all(imgs == 0), f"max {imgs.max()}"


def test_sphere_light(direct_light):
    # A point light with a radius and no soft falloff is a sphere of radiance P / (4 pi^2 r^2); wholly above
    # the plane's horizon (centre at 1.2, r = 0.5) it gives exactly the point light's E = I cos / d^2.
    run_and_check(*point_light_case(radius=0.5), "sphere light", direct_light)


def test_sun_light_with_angle(direct_light):
    # A sun of angular diameter a: a cone of directions of radiance S / (pi sin^2(a/2)); its irradiance on a
    # plane that sees the whole cone is still S cos(theta) (the cone's irradiance vector lies on its axis).
    b = plane_scene()
    d = normalize([0.3, -0.2, -1.0])
    S = 3.0
    b.light("SUN", frame_looking((0, 0, 10), d), S, sun_angle=0.4)
    run_and_check(b, lambda p: np.full(p.shape[:-1], S * -d[2]), "sun with angle", direct_light)


def test_emissive_quad(direct_light):
    # An emissive quad (radiance 5, both sides) above the plane, outside the view column: Lambert's
    # polygon formula, as for an area light.
    b = plane_scene()
    lamp = b.material("DIFFUSE", color=(0.0, 0.0, 0.0), emission=(5.0, 5.0, 5.0))
    corner = np.array([2.0, -0.5, 1.0])
    b.mesh(*quad(corner, (1.0, 0.2, 0.0), (0.0, 1.0, 0.3)), lamp)
    verts = np.array([corner, corner + (1.0, 0.2, 0.0), corner + (1.0, 1.2, 0.3), corner + (0.0, 1.0, 0.3)])
    run_and_check(b, polygon_irradiance(verts, 5.0), "emissive quad", direct_light)


def test_world_light(direct_light):
    # A constant world of radiance Lw over a plane that sees nothing else: E = pi Lw everywhere.
    b = plane_scene()
    b.world = (0.5, 0.5, 0.5)
    run_and_check(b, lambda p: np.full(p.shape[:-1], math.pi * 0.5), "world", direct_light)


def test_a_thousand_point_lights(direct_light):
    # 1000 point lights of random power at heights 0.8-2 over the plane (the light tree's many-light case):
    # the sum of their I cos / d^2, summed light by light to bound the reference's memory.
    rng = np.random.default_rng(17)
    positions = np.c_[rng.uniform(-3, 3, (1000, 2)), rng.uniform(0.8, 2.0, 1000)]
    powers = rng.uniform(0.05, 0.5, 1000)
    b = plane_scene()
    for position, power in zip(positions, powers):
        b.light("POINT", translation(position), float(power))

    def E(p):
        total = np.zeros(p.shape[:-1])
        for position, power in zip(positions, powers):
            v = position - p
            d2 = np.sum(v * v, -1)
            total += power / (4 * math.pi) * v[..., 2] / d2 ** 1.5
        return total
    run_and_check(b, E, "1000 point lights", direct_light, sub=2, nodes=(4, 8))


def test_lights_of_every_kind_and_the_world_together(direct_light):
    # A point light, a spot, a sun, an area light and the world at once: the light tree chooses among
    # kinds whose irradiance it bounds differently; the image is the sum of each one's closed form.
    b, point = point_light_case()
    spot_pos, spot_axis, spot_power, spot_size = np.array([-0.5, 0.6, 1.5]), normalize([0.2, -0.1, -1.0]), 80.0, 1.2
    b.light("SPOT", frame_looking(spot_pos, spot_axis), spot_power, spot_size=spot_size, spot_blend=0.3)
    sun_d, S = normalize([0.3, -0.2, -1.0]), 1.5
    b.light("SUN", frame_looking((0, 0, 10), sun_d), S)
    m = frame_looking((2.2, 0.3, 1.0), (0, 0, -1))
    b.light("AREA", m, 200.0, area_shape="SQUARE", area_size=(1.0, 1.0))
    verts = np.array([[1.7, -0.2, 1.0], [2.7, -0.2, 1.0], [2.7, 0.8, 1.0], [1.7, 0.8, 1.0]])
    area = polygon_irradiance(verts, 200.0 / math.pi)
    Lw = 0.2
    b.world = (Lw, Lw, Lw)
    ch = math.cos(spot_size / 2)

    def E(p):
        v = spot_pos - p
        d = np.linalg.norm(v, axis=-1)
        spot = spot_power / (4 * math.pi) * v[..., 2] / d ** 3 * smoothstep((-(v @ spot_axis) / d - ch) / ((1 - ch) * 0.3))
        return point(p) + spot + S * -sun_d[2] + area(p) + math.pi * Lw
    run_and_check(b, E, "every kind and the world", direct_light, sub=2, nodes=(4, 8))


def test_glossy_plane_under_a_uniform_world(direct_light):
    # A rough glossy plane that sees only a world of radiance Lw reflects Lw times its directional albedo,
    # integral f cos dw, towards the camera. Sampled direct light takes the world by BSDF samples at a point
    # that samples its BSDF (the light tree leaves the world out there, and its MIS weight is 1): counted
    # twice or not at all, the image is 2x or 0x. The albedo here: numpy's cosine-distributed directions
    # through bsdf_evaluate (not the engine's BSDF sampling), 10^6 of them, with their standard error.
    colour, roughness, Lw = np.array([0.9, 0.7, 0.5]), 0.3, 0.5
    b = SceneBuilder()
    b.mesh(*centered_quad((0, 0, 0), (3, 0, 0), (0, 3, 0)), b.material("GLOSSY", color=colour, roughness=roughness))
    b.world = (Lw, Lw, Lw)
    view = normalize([0.0, 1.0, -1.0])
    cam = camera(frame_looking((0, -3, 3), view), (RES, RES), projection="ORTHOGRAPHIC", ortho_scale=2.0)
    imgs, _ = render_seeds(b.build(), cam, 16, SEEDS, photons_per_pass=PHOTONS, initial_radius=R0,
                           direct_light=direct_light, **FIXED)
    rng = np.random.default_rng(3)
    u1, u2 = rng.random(10 ** 6), rng.random(10 ** 6)
    wi = np.c_[np.sqrt(u1) * np.cos(2 * math.pi * u2), np.sqrt(u1) * np.sin(2 * math.pi * u2), np.sqrt(1 - u1)]
    wo = np.broadcast_to(-view, wi.shape)
    rows = ppm.records("lobe", [dict(kind=ppm.LOBE_GLOSSY, color=tuple(colour), tint=tuple(colour), roughness=roughness)])
    f, _ = ppm.testing.bsdf_evaluate(rows, wo.astype(np.float32), wi.astype(np.float32))
    terms = math.pi * f.astype(np.float64)  # f cos / (cos / pi)
    expected = Lw * terms.mean(0)
    se_reference = Lw * terms.std(0) / 1000.0
    means = imgs.reshape(len(SEEDS), -1, 3).mean(1)
    se_render = means.std(0, ddof=1) / math.sqrt(len(SEEDS))
    tolerance = 5 * np.sqrt(se_render ** 2 + se_reference ** 2) + 1e-4 * expected
    assert np.all(np.abs(means.mean(0) - expected) <= tolerance), (direct_light, means.mean(0), expected, tolerance)


def test_reference_formulas_self_check():
    # Our own references: Lambert's formula for a disk on its axis (E = L pi rho^2 / (h^2 + rho^2))
    # and for a square against brute-force quadrature of L cos cos' / d^2 (2000^2 points).
    k = 2048
    t = np.arange(k) * 2 * math.pi / k
    disk = np.c_[0.5 * np.cos(t), 0.5 * np.sin(t), np.ones(k)]
    e = polygon_irradiance(disk, 1.0)(np.zeros((1, 3)))[0]
    assert e == pytest.approx(math.pi * 0.25 / 1.25, rel=1e-5)
    sq = np.array([[0.5, 0, 1], [1.5, 0, 1], [1.5, 1, 1], [0.5, 1, 1]])
    e = polygon_irradiance(sq, 1.0)(np.zeros((1, 3)))[0]
    g = (np.arange(2000) + 0.5) / 2000
    X, Y = np.meshgrid(0.5 + g, g)
    d2 = X ** 2 + Y ** 2 + 1
    brute = np.sum(1.0 / d2 ** 2) / 2000 ** 2
    assert e == pytest.approx(brute, rel=1e-5)
