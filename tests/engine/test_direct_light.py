"""If these fail, sampled direct light and the photons count the same light twice (or lose some): the photons must
carry only what arrives after a first diffuse (or specular) interaction."""
import math

import numpy as np

from ppm_testlib import (SceneBuilder, camera, centered_quad, check_against_reference, frame_looking,
                         pinhole_directions, ppm, render_seeds, translation, uv_sphere)

RHO = np.array([0.3, 0.5, 0.7])
LIGHT = np.array([0.3, 0.2, -0.1])
P = 20.0
RES = 32
SUB = 4
CAM = frame_looking((0.0, 0.0, 0.3), (0.1, -0.1, -1.0))


def sphere_room():
    """The inside of a diffuse unit sphere (normals inward), a point light off its centre."""
    b = SceneBuilder()
    wall = b.material("DIFFUSE", color=RHO)
    positions, triangles = uv_sphere((0, 0, 0), 1.0, 96, 48)
    b.mesh(positions, triangles[:, ::-1], wall)
    b.light("POINT", translation(LIGHT), P)
    return b, positions, triangles


def closed_form(positions, triangles, scene):
    """Per pixel (box filter, SUB x SUB rays of our own pinhole model) the radiance of the wall:
    rho/pi (I cos / d^2 + E_indirect). Inside a sphere every patch's reflected light spreads uniformly over
    the sphere, so the inter-reflected irradiance is uniform, rho P / (A (1 - rho)), with A the sphere's area:
    the band spans 4 pi R^2 and the area of the (inscribed) mesh. cos and d use the hit facet of the mesh."""
    dirs = pinhole_directions((RES, RES), CAM, sub=SUB).reshape(-1, 3)
    origin = CAM[:3, 3]
    dist, tri = scene.intersect(np.broadcast_to(origin, dirs.shape).astype(np.float32), dirs.astype(np.float32))
    assert np.all(tri >= 0), "every camera ray must meet the wall"
    hit = origin + dirs * dist[:, None].astype(np.float64)
    t = triangles[:, ::-1][tri]
    a, b, c = positions[t[:, 0]], positions[t[:, 1]], positions[t[:, 2]]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    to_light = LIGHT - hit
    d = np.linalg.norm(to_light, axis=1)
    cos = np.maximum(0, np.sum(n * to_light, 1) / d)
    direct = (P / (4 * math.pi) * cos / d ** 2).reshape(RES, RES, SUB * SUB).mean(-1)
    mesh_area = 0.5 * np.linalg.norm(np.cross(positions[triangles[:, 1]] - positions[triangles[:, 0]],
                                              positions[triangles[:, 2]] - positions[triangles[:, 0]]), axis=1).sum()
    indirect = [RHO * P / (area * (1 - RHO)) for area in (4 * math.pi, mesh_area)]
    lo = RHO / math.pi * (direct[..., None] + np.minimum(*indirect))
    hi = RHO / math.pi * (direct[..., None] + np.maximum(*indirect))
    return lo, hi, RHO / math.pi * direct[..., None]


def test_direct_plus_photons_is_the_closed_form():
    # Sampled direct light plus photons deposited from their second interaction on equals the closed form;
    # counting the direct light twice would add rho/pi I cos/d^2 (20-50% of the pixel), many sigmas.
    # Tolerances: check_against_reference (5.5 sigma per pixel, 4.5 globally, sigma from 4 seeds).
    b, positions, triangles = sphere_room()
    scene = b.build()
    imgs, r = render_seeds(scene, camera(CAM, (RES, RES)), 24, (1, 2, 3, 4), photons_per_pass=40000,
                           max_bounces=40, direct_light="SAMPLED", alpha_mode="FIXED", alpha=2 / 3)
    lo, hi, direct = closed_form(positions, triangles, scene)
    mask = np.ones((RES, RES), bool)
    mean, sigma = check_against_reference(imgs, lo, hi, mask, what="sphere room, sampled direct light")
    # The test can tell: twice the direct term lies far outside the tolerance of the mean.
    twice = hi + direct
    assert np.all((twice - mean)[mask] > 10 * sigma[mask])


def test_no_photon_is_deposited_straight_from_a_light():
    # A plane under a light and nothing else: every photon's first hit is straight from the light, so with
    # sampled direct light none is deposited; with photons only, every one that hits is.
    b = SceneBuilder()
    m = b.material("DIFFUSE")
    b.mesh(*centered_quad((0, 0, 0), (3, 0, 0), (0, 3, 0)), m)
    b.light("POINT", translation((0, 0, 1)), 10.0)
    scene = b.build()
    cam = camera(frame_looking((0, 0, 5), (0, 0, -1)), (8, 8))
    for mode, deposited in (("SAMPLED", lambda k: k == 0), ("PHOTONS", lambda k: k > 1000)):
        r = ppm.Renderer(scene, cam, ppm.Settings(photons_per_pass=5000, direct_light=mode))
        assert r.run_pass()
        k = r.stats()["photons_deposited"]
        assert deposited(k), f"{mode}: {k} photons deposited"
