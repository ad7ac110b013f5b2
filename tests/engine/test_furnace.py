"""If these fail, light is created or lost somewhere: a normalisation error in emission, BSDFs, photon power or the
density estimate, or (direct_light 'SAMPLED') light counted twice or lost between the sampled direct term and the
photons, e.g. caustics through the sphere dropped with the first diffuse hits."""
import math

import numpy as np
import pytest

from ppm_testlib import (SceneBuilder, ppm, box_inward, camera, check_against_reference, frame_looking, normalize,
                         pinhole_directions, render_seeds, uv_sphere)

RHO = np.array([0.3, 0.5, 0.7])     # wall albedo per channel (catches channel mix-ups)
LE = np.array([1.0, 1.0, 1.0])      # wall emission, radiance, two-sided
L_EXPECTED = LE / (1 - RHO)         # L = Le + rho L everywhere inside a closed box
RES = 32
SEEDS = (1, 2, 3, 4)
PASSES = 32
PHOTONS = 40000
BOUNCES = 64                         # rho^64 < 1e-9: truncation of the Neumann series is negligible
FIXED = dict(alpha_mode="FIXED", alpha=2 / 3)
SPHERE_C, SPHERE_R = np.array([0.0, 0.0, -0.1]), 0.3
CAM_SPHERE = frame_looking((0, 0, 0.9), (0, 0, -1))


@pytest.fixture(params=["PHOTONS", "SAMPLED"])
def direct_light(request):
    """The box furnaces in both direct-light modes. Not final gathering: its points land on every wall,
    edges and corners too, where its kernel reads low (measure.furnace_corners: -0.4% on the mean); the
    spherical furnaces of test_final_gather.py, which have no edge, hold it to the same closed forms."""
    return request.param


def furnace(inner=None, roughness=0.0, lobes=None):
    b = SceneBuilder()
    wall = b.material("DIFFUSE", color=RHO, emission=LE)
    b.meshes(box_inward((-1, -1, -1), (1, 1, 1)), wall)
    if inner is not None:
        kind, ior = inner
        m = b.material(kind, color=(1.0, 1.0, 1.0), ior=ior, roughness=roughness, lobes=lobes)
        b.mesh(*uv_sphere(SPHERE_C, SPHERE_R, 192, 96), m)
    return b.build()


def sphere_pixels():
    """Pixels whose 3x3 sub-pixel camera rays all hit the sphere."""
    dirs = pinhole_directions((RES, RES), CAM_SPHERE, sub=3)
    o = CAM_SPHERE[:3, 3]
    return np.array([[all(math.isfinite(sphere_hit(o, d, False)) for d in dirs[i, j]) for j in range(RES)]
                     for i in range(RES)])


def test_furnace_box(direct_light):
    # Camera inside looking at the back wall: every pixel sees it >= 0.46 from an edge, so the kernel
    # (automatic radius, about 0.07) never reaches a corner; no kernel bias in a uniform field.
    # Tolerances: check_against_reference (5.5 sigma per pixel, 4.5 sigma globally, sigma from 4 seeds).
    scene = furnace()
    cam = camera(frame_looking((0, 0, 0.5), (0, 0, -1)), (RES, RES))
    imgs, _ = render_seeds(scene, cam, PASSES, SEEDS, photons_per_pass=PHOTONS, max_bounces=BOUNCES,
                           threads=0, direct_light=direct_light, **FIXED)
    ref = np.broadcast_to(L_EXPECTED, imgs.shape[1:])
    check_against_reference(imgs, ref, ref, np.ones((RES, RES), bool), what=f"furnace ({direct_light})")


def test_furnace_box_adaptive_alpha(direct_light):
    # Same with the default adaptive alpha: the mean must stay Le / (1 - rho) (global test only).
    scene = furnace()
    cam = camera(frame_looking((0, 0, 0.5), (0, 0, -1)), (RES, RES))
    imgs, _ = render_seeds(scene, cam, PASSES, SEEDS, photons_per_pass=PHOTONS, max_bounces=BOUNCES, threads=0,
                           direct_light=direct_light)
    ref = np.broadcast_to(L_EXPECTED, imgs.shape[1:])
    check_against_reference(imgs, ref, ref, np.ones((RES, RES), bool), what=f"furnace adaptive ({direct_light})",
                            per_pixel=False)


# ---------------------------------------------------------------- which pixels see walls far from edges

def sphere_hit(o, d, inside):
    oc = o - SPHERE_C
    b = oc @ d
    c = oc @ oc - SPHERE_R ** 2
    disc = b * b - c
    if disc < 0:
        return math.inf
    s = math.sqrt(disc)
    t = -b + s if inside else -b - s
    return t if t > 1e-9 else math.inf


def box_exit(o, d):
    with np.errstate(divide="ignore"):
        t = np.where(d > 0, (1 - o) / d, np.where(d < 0, (-1 - o) / d, np.inf))
    return float(t.min())


def edge_distance(p):
    """Distance of a wall point to the nearest edge of the box [-1, 1]^3."""
    a = int(np.argmax(np.abs(p)))
    return float(min(1 - abs(p[k]) for k in range(3) if k != a))


def endpoints(o, d, kind, ior, weight=1.0, inside=False, depth=0):
    """Wall points (with weights) reached by a camera ray through the ideal sphere (mirror or glass)."""
    if weight < 1e-4 or depth > 16:
        return []
    ts, tb = sphere_hit(o, d, inside), box_exit(o, d)
    if tb <= ts:
        return [(o + tb * d, weight)]
    p = o + ts * d
    n = (p - SPHERE_C) / SPHERE_R
    refl = d - 2 * (d @ n) * n
    if kind == "MIRROR":
        return endpoints(p, refl, kind, ior, weight, inside, depth + 1)
    cos_i = -(d @ n) if not inside else d @ n
    eta = 1 / ior if not inside else ior
    nn = n if not inside else -n
    sin2_t = eta ** 2 * (1 - cos_i ** 2)
    if sin2_t >= 1:
        return endpoints(p, refl, kind, ior, weight, inside, depth + 1)
    cos_t = math.sqrt(1 - sin2_t)
    n1, n2 = (1, ior) if not inside else (ior, 1)
    rs = (n1 * cos_i - n2 * cos_t) / (n1 * cos_i + n2 * cos_t)
    rp = (n2 * cos_i - n1 * cos_t) / (n2 * cos_i + n1 * cos_t)
    F = 0.5 * (rs * rs + rp * rp)
    refr = eta * d + (eta * cos_i - cos_t) * nn
    return (endpoints(p, refl, kind, ior, weight * F, inside, depth + 1)
            + endpoints(p, normalize(refr), kind, ior, weight * (1 - F), not inside, depth + 1))


def far_from_edges(kind, ior, margin):
    """Pixels where, for each of 3x3 sub-pixel camera rays, at most 0.5% of the path weight ends on walls
    closer than margin to an edge (so that edge bias, at most halving those, moves the pixel < 0.25%);
    our own pinhole model and an ideal sphere (the 192 x 96 facets move endpoints by < 0.07)."""
    dirs = pinhole_directions((RES, RES), CAM_SPHERE, sub=3)
    o = CAM_SPHERE[:3, 3]
    mask = np.zeros((RES, RES), bool)
    for i in range(RES):
        for j in range(RES):
            mask[i, j] = all(sum(w for p, w in endpoints(o, d, kind, ior) if edge_distance(p) < margin) <= 0.005
                             for d in dirs[i, j])
    return mask


@pytest.mark.parametrize("kind,ior", [("MIRROR", 1.0), ("GLASS", 1.5)])
def test_furnace_with_lossless_sphere(kind, ior, direct_light):
    # A white mirror or clear glass sphere loses nothing, so the field stays Le / (1 - rho) everywhere,
    # on the sphere too. Fixed initial radius 0.04; pixels whose paths end >= 0.2 from an edge (>= 2R0
    # plus the facet error) see no kernel bias. Tolerances as in test_furnace_box.
    scene = furnace((kind, ior))
    cam = camera(CAM_SPHERE, (RES, RES))
    imgs, _ = render_seeds(scene, cam, PASSES, SEEDS, photons_per_pass=PHOTONS, max_bounces=BOUNCES,
                           initial_radius=0.04, threads=0, direct_light=direct_light, **FIXED)
    mask = far_from_edges(kind, ior, 0.2)
    centre_dirs = pinhole_directions((RES, RES), CAM_SPHERE, sub=1)[:, :, 0]
    on_sphere = np.array([[math.isfinite(sphere_hit(CAM_SPHERE[:3, 3], centre_dirs[i, j], False))
                           for j in range(RES)] for i in range(RES)])
    assert (mask & on_sphere).sum() >= 40, f"only {(mask & on_sphere).sum()} usable pixels on the sphere"
    ref = np.broadcast_to(L_EXPECTED, imgs.shape[1:])
    check_against_reference(imgs, ref, ref, mask, what=f"furnace with {kind.lower()} sphere")
    check_against_reference(imgs, ref, ref, mask & on_sphere, what=f"{kind.lower()} sphere pixels")


@pytest.mark.parametrize("roughness", [0.05, 0.2, 0.5, 1.0])
def test_furnace_with_white_glossy_sphere(roughness, direct_light):
    # A white Glossy BSDF with Cycles' multiple-scattering compensation reflects everything, so the sphere shows
    # the field Le / (1 - rho) at every roughness: the camera path continues through the sharper lobes (0.05,
    # 0.2: below glossy_gather_roughness 0.5) and makes its visible point on the rougher ones (0.5, 1.0), where the
    # photons are gathered with the BSDF and the sampled direct light is weighted by it. Energy lost or created by the compensation, the gather's BSDF or the
    # photons' scattering weight moves the sphere's pixels. Pixels whose 3x3 sub-pixel rays all hit the sphere;
    # for 0.05 also the mirror's edge mask (its lobe is 0.003 rad wide). Tolerances as in test_furnace_box.
    scene = furnace(("GLOSSY", 1.45), roughness=roughness)
    cam = camera(CAM_SPHERE, (RES, RES))
    imgs, _ = render_seeds(scene, cam, PASSES, SEEDS, photons_per_pass=PHOTONS, max_bounces=BOUNCES,
                           initial_radius=0.04, threads=0, direct_light=direct_light, **FIXED)
    dirs = pinhole_directions((RES, RES), CAM_SPHERE, sub=3)
    o = CAM_SPHERE[:3, 3]
    on_sphere = np.array([[all(math.isfinite(sphere_hit(o, d, False)) for d in dirs[i, j]) for j in range(RES)]
                          for i in range(RES)])
    margin = {0.05: 0.2, 0.2: 0.4}.get(roughness)  # roughness below glossy_gather_roughness: paths continue
    mask = on_sphere & far_from_edges("MIRROR", 1.0, margin) if margin else on_sphere
    assert mask.sum() >= 40, f"only {mask.sum()} usable pixels on the sphere"
    ref = np.broadcast_to(L_EXPECTED, imgs.shape[1:])
    check_against_reference(imgs, ref, ref, mask, what=f"glossy sphere, roughness {roughness}")


@pytest.mark.parametrize("roughness", [0.2, 0.5, 1.0])
def test_furnace_with_white_rough_glass_sphere(roughness, direct_light):
    # Rough glass (GGX reflection and refraction, compensated) loses nothing: the sphere shows the field
    # Le / (1 - rho). Camera paths continue through it (glass never gathers); photons refract through it by the
    # same BSDF in flux, whose eta^2 differs from the camera's radiance: an error in either, in the refraction
    # Jacobian or in the energy compensation seen from inside moves the sphere's pixels or the walls behind it.
    scene = furnace(("GLASS", 1.5), roughness=roughness)
    cam = camera(CAM_SPHERE, (RES, RES))
    imgs, _ = render_seeds(scene, cam, PASSES, SEEDS, photons_per_pass=PHOTONS, max_bounces=BOUNCES,
                           initial_radius=0.04, threads=0, direct_light=direct_light, **FIXED)
    # At 0.2 the paths still end close to the smooth glass's: keep its edge mask, widened as the glossy
    # sphere's for that roughness (walls near an edge get the kernel's edge bias, all the more with PHOTONS).
    mask = sphere_pixels() & far_from_edges("GLASS", 1.5, 0.4) if roughness < 0.5 else sphere_pixels()
    assert mask.sum() >= 40, f"only {mask.sum()} usable pixels on the sphere"
    ref = np.broadcast_to(L_EXPECTED, imgs.shape[1:])
    # At roughness 1 the estimate is heavy-tailed: the energy compensation seen from the photons' side (the
    # adjoint of the camera's BSDF, exact but not reciprocal) passes up to twice a photon's power at one glass
    # interaction (white glass, normal incidence: tests/engine/test_lobes.py measures the camera side), so a
    # few photons that bounce inside the sphere carry a lot: measured, 11 of 600 sphere pixels above 1.2 times
    # the field over 4 seeds, different pixels for other seeds, while the mean over the sphere is within 0.7%.
    # There only the mean over the sphere is tested.
    check_against_reference(imgs, ref, ref, mask, what=f"rough glass sphere, roughness {roughness}",
                            per_pixel=roughness < 1.0)


@pytest.mark.parametrize("roughness", [0.05, 0.2, 0.5, 1.0])
def test_furnace_with_white_principled_sphere(roughness, direct_light):
    # The Principled BSDF with a white base: its dielectric specular layered over the base (Cycles' albedo
    # scaling) reflects everything at every angle, so the sphere shows the field. At 0.05 and 0.2 the camera
    # path chooses between continuing through the specular and gathering on the base; at 0.5 and 1.0 it gathers
    # with both lobes. Light created or lost by the layering, the lobe choice or the split moves the pixels.
    lobes = [dict(kind=ppm.LOBE_SPECULAR, color=(0.04,) * 3, roughness=roughness, ior=1.5),
             dict(kind=ppm.LOBE_DIFFUSE, color=(1.0, 1.0, 1.0), layer=0)]
    scene = furnace(("DIFFUSE", 1.5), lobes=lobes)
    cam = camera(CAM_SPHERE, (RES, RES))
    imgs, _ = render_seeds(scene, cam, PASSES, SEEDS, photons_per_pass=PHOTONS, max_bounces=BOUNCES,
                           initial_radius=0.04, threads=0, direct_light=direct_light, **FIXED)
    dirs_ok = sphere_pixels()
    # Sharp specular paths (0.05) end on walls as a mirror's do: keep the mirror's edge mask for them.
    mask = dirs_ok & far_from_edges("MIRROR", 1.0, 0.2) if roughness < 0.1 else dirs_ok
    assert mask.sum() >= 40, f"only {mask.sum()} usable pixels on the sphere"
    ref = np.broadcast_to(L_EXPECTED, imgs.shape[1:])
    check_against_reference(imgs, ref, ref, mask, what=f"principled sphere, roughness {roughness}")


def _furnace_corner_blocks(direct_light, seeds=(1, 2, 3, 4), size=64, passes=20, block=8):
    """Issue 18's furnace: walls emitting 1 and reflecting 0.5 (L = 2.0), seen towards a corner, the
    engine's defaults otherwise. Per seed, the 8x8 block means (blocks, blocks, 3) and the stats."""
    from adaptive_ppm_native import scenes
    spec = scenes.furnace(emission=1.0, albedo=0.5)
    means, stats = [], None
    for seed in seeds:
        settings = ppm.Settings(seed=seed, direct_light=direct_light, max_bounces=BOUNCES, photons_per_pass=100_000)
        renderer = ppm.Renderer(spec.native_scene(), spec.native_camera(size, size), settings)
        for _ in range(passes):
            renderer.run_pass()
        image = np.zeros((size, size, 4), np.float32)
        renderer.image(image)
        means.append(image[..., :3].reshape(size // block, block, size // block, block, 3).mean(axis=(1, 3)))
        stats = renderer.stats()
    return np.array(means, np.float64), stats


def test_furnace_edges_and_corners_are_not_darkened():
    # With sampled direct light, the photon estimate near an edge or a corner is divided by the share of
    # the gather disk that photons can reach, and the emitting walls' light near a corner is taken by light
    # and BSDF samples combined: every block of the view, corner included, reads 2.0 within its noise.
    # (Before: blocks 4.5% low along the edges, and a corner block 7% high from light-sample fireflies.)
    # Noise: the seeds' variance of each block mean, at least the variance pooled over all blocks
    # (64 x 3 degrees of freedom); Z = 4.5 over 192 values keeps a false alarm near 1e-3.
    blocks, stats = _furnace_corner_blocks("SAMPLED")
    assert stats["coverage_rays"] > 0
    seeds = blocks.shape[0]
    variance = blocks.var(axis=0, ddof=1)
    sigma = np.sqrt(np.maximum(variance, variance.mean()) / seeds)
    z = (blocks.mean(axis=0) - 2.0) / sigma
    worst = np.unravel_index(np.abs(z).argmax(), z.shape)
    assert np.abs(z).max() < 4.5, (f"block {worst[:2]} reads {blocks.mean(axis=0)[worst]:.4f}, "
                                    f"{z[worst]:.1f} sigma from 2.0")


def test_furnace_photons_mode_keeps_the_papers_estimator():
    # 'PHOTONS' is the paper's pure photon mapping: no coverage probes (its edge bias stays, measured
    # by measure.furnace_corners).
    _, stats = _furnace_corner_blocks("PHOTONS", seeds=(1,), passes=2)
    assert stats["coverage_rays"] == 0
