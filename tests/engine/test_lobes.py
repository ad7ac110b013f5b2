"""If these fail, a material made of several lobes (the Principled BSDF's specular layered over its base, its
metallic between 0 and 1, Mix shaders, rough glass, rough diffuse) samples a different density than it reports, its sample
weight is not f |cos| / pdf, the camera's and the photons' views of the same BSDF disagree, or a white material
creates or loses energy."""
import math

import numpy as np
import pytest

from ppm_testlib import chi_square_counts, ppm

P_FAIL = 1e-6


def direction(mu, phi=0.0):
    s = math.sqrt(max(0.0, 1 - mu * mu))
    return np.array([s * math.cos(phi), s * math.sin(phi), mu])


def lobes(*rows):
    return ppm.records("lobe", rows)


SPECULAR = dict(kind=ppm.LOBE_SPECULAR, color=(0.04,) * 3, ior=1.5)
CASES = {
    # Blender's default material: specular 0.5 over a grey base.
    "default principled": lobes(dict(SPECULAR, roughness=0.5), dict(kind=ppm.LOBE_DIFFUSE, color=(0.8,) * 3, layer=0)),
    "principled 0.3, tinted": lobes(dict(SPECULAR, color=(0.06, 0.03, 0.01), roughness=0.3),
                                    dict(kind=ppm.LOBE_DIFFUSE, color=(0.2, 0.3, 0.8), layer=0)),
    "metallic 0.5": lobes(dict(kind=ppm.LOBE_METAL, weight=(0.5,) * 3, color=(0.95, 0.64, 0.54), tint=(0.5, 0.8, 1.0),
                               roughness=0.35),
                          dict(SPECULAR, weight=(0.5,) * 3, roughness=0.35),
                          dict(kind=ppm.LOBE_DIFFUSE, weight=(0.5,) * 3, color=(0.95, 0.64, 0.54), layer=1)),
    "mix diffuse and glossy": lobes(dict(kind=ppm.LOBE_DIFFUSE, weight=(0.6,) * 3, color=(0.8, 0.1, 0.1)),
                                    dict(kind=ppm.LOBE_GLOSSY, weight=(0.4,) * 3, color=(0.9,) * 3, roughness=0.3)),
    # Diffuse roughness (Oren-Nayar), alone and under the Principled specular (Blender 4.3+'s Diffuse Roughness).
    "oren-nayar 0.8": lobes(dict(kind=ppm.LOBE_DIFFUSE, color=(0.7, 0.4, 0.2), roughness=0.8)),
    "principled, diffuse roughness 0.5": lobes(dict(SPECULAR, roughness=0.4),
                                               dict(kind=ppm.LOBE_DIFFUSE, color=(0.8,) * 3, roughness=0.5, layer=0)),
    "rough glass 0.4": lobes(dict(kind=ppm.LOBE_GLASS, color=(1.0,) * 3, tint=(1.0,) * 3, ior=1.5, roughness=0.4)),
    "tinted rough glass 0.7": lobes(dict(kind=ppm.LOBE_GLASS, color=(0.9, 0.7, 0.5), tint=(1.0,) * 3, ior=1.33,
                                         roughness=0.7)),
}
HAS_TRANSMISSION = ("rough glass 0.4", "tinted rough glass 0.7")


def sphere_cells(zbins, phibins, sub):
    """Sub-cell midpoints (zbins, sub, phibins, sub, 3) of cells equal in solid angle over the sphere."""
    z = -1 + (np.arange(zbins * sub) + 0.5) * 2 / (zbins * sub)
    phi = (np.arange(phibins * sub) + 0.5) * 2 * np.pi / (phibins * sub)
    Z, P = np.meshgrid(z, phi, indexing="ij")
    s = np.sqrt(1 - Z * Z)
    return np.stack([s * np.cos(P), s * np.sin(P), Z], -1)


@pytest.mark.parametrize("case,inside", [(case, False) for case in CASES] + [(case, True) for case in HAS_TRANSMISSION])
@pytest.mark.parametrize("photon", [False, True])
def test_lobe_mixture_sampling_chi_square(case, photon, inside):
    # Directions sampled from `from` (cos 0.6) binned over the whole sphere in 24 x 24 cells of equal solid angle,
    # against the reported pdf integrated over each cell (16 x 16 midpoints). Failed samples form one more cell.
    # Inside (only glass tells inside from outside): leaving the glass, with total internal reflection.
    rows = CASES[case]
    start = direction(0.6)
    n, zbins, phibins, sub = 300000, 24, 24, 16
    d, w, _ = ppm.testing.bsdf_sample(rows, tuple(start), n, seed=7, photon=photon, inside=inside)
    valid = np.any(w > 0, axis=1)
    z = np.clip(d[valid, 2], -1, 1 - 1e-9)
    phi = (np.arctan2(d[valid, 1], d[valid, 0]) / (2 * np.pi)) % 1.0
    counts, _, _ = np.histogram2d(z, phi, bins=(zbins, phibins), range=[[-1, 1], [0, 1]])
    points = sphere_cells(zbins, phibins, sub).reshape(-1, 3).astype(np.float32)
    starts = np.broadcast_to(start.astype(np.float32), points.shape)
    # Radiance: the pdf of wi (the points) sampled from wo = start; photon: of wo (the points) from wi = start.
    _, pdf = (ppm.testing.bsdf_evaluate(rows, points, starts, photon=True, inside=inside) if photon
              else ppm.testing.bsdf_evaluate(rows, starts, points, inside=inside))
    cell_solid_angle = 4 * np.pi / (zbins * phibins)
    mass = pdf.reshape(zbins, sub, phibins, sub).mean(axis=(1, 3)) * cell_solid_angle
    observed = np.append(counts.ravel(), n - valid.sum())
    expected = np.append(mass.ravel(), max(0.0, 1 - mass.sum())) * n
    keep = expected >= 20
    observed = np.append(observed[keep], observed[~keep].sum())
    expected = np.append(expected[keep], expected[~keep].sum())
    if expected[-1] < 20:
        assert observed[-1] <= 20 + 3 * expected[-1], f"{observed[-1]} samples where the density is ~0"
        observed, expected = observed[:-1], expected[:-1]
    stat, p = chi_square_counts(observed, expected * observed.sum() / expected.sum())
    assert p > P_FAIL, f"{case}: chi-square {stat:.1f} on {len(observed) - 1} dof, p = {p:.2e}"


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("photon", [False, True])
def test_lobe_mixture_weight_is_f_cos_over_pdf(case, photon):
    rows = CASES[case]
    start = direction(0.6).astype(np.float32)
    d, w, pdf = ppm.testing.bsdf_sample(rows, tuple(start), 4000, seed=3, photon=photon)
    ok = np.any(w > 0, axis=1)
    starts = np.broadcast_to(start, d[ok].shape)
    f, epdf = (ppm.testing.bsdf_evaluate(rows, d[ok], starts, photon=True) if photon
               else ppm.testing.bsdf_evaluate(rows, starts, d[ok]))
    np.testing.assert_allclose(epdf, pdf[ok], rtol=1e-5)
    np.testing.assert_allclose(f * np.abs(d[ok, 2:3]) / epdf[:, None], w[ok], rtol=1e-4, atol=1e-7)


@pytest.mark.parametrize("case", list(CASES))
def test_camera_and_photons_see_the_same_reflection(case):
    # The BSDF is one function f(view, light): the camera evaluates it from the view, a photon from the light.
    # For reflected directions both must give the same value (refraction differs by eta^2: radiance against flux).
    rows = CASES[case]
    rng = np.random.default_rng(5)
    v = rng.normal(size=(500, 3))
    l = rng.normal(size=(500, 3))
    v[:, 2], l[:, 2] = np.abs(v[:, 2]), np.abs(l[:, 2])
    v = (v / np.linalg.norm(v, axis=1, keepdims=True)).astype(np.float32)
    l = (l / np.linalg.norm(l, axis=1, keepdims=True)).astype(np.float32)
    camera, _ = ppm.testing.bsdf_evaluate(rows, v, l)
    photon, _ = ppm.testing.bsdf_evaluate(rows, v, l, photon=True)
    np.testing.assert_allclose(photon, camera, rtol=2e-5, atol=1e-8)


@pytest.mark.parametrize("roughness", [0.05, 0.2, 0.5, 1.0])
@pytest.mark.parametrize("mu", [1.0, 0.6, 0.15])
def test_white_principled_reflects_everything(roughness, mu):
    # A white base under the specular layer: the layering gives the base what the layer does not reflect
    # (Cycles' albedo scaling, with the layer's own energy compensation), so the albedo is 1 at every angle,
    # never more. The layer's albedo is read from tables over 33 cosines (Cycles: 16), linearly: at grazing
    # angles on the sharp lobes that estimate is off by up to 1.1e-3 (measured at 0.05, mu 0.15), which the
    # base then lacks; 2e-3 allowed below 1. Standard error from the samples' spread; 5 sigma.
    rows = lobes(dict(SPECULAR, roughness=roughness), dict(kind=ppm.LOBE_DIFFUSE, color=(1.0,) * 3, layer=0))
    _, w, _ = ppm.testing.bsdf_sample(rows, tuple(direction(mu)), 200000, seed=2)
    mean, error = w[:, 0].mean(), w[:, 0].std() / math.sqrt(len(w))
    assert 1.0 - 2e-3 - 5 * error <= mean <= 1.0 + 5 * error + 1e-5, f"albedo {mean:.7f} +- {error:.5f}"  # + float32 sums


@pytest.mark.parametrize("roughness", [0.05, 0.2, 0.5, 1.0])
@pytest.mark.parametrize("mu", [1.0, 0.6, 0.15])
@pytest.mark.parametrize("inside", [False, True])
def test_white_rough_glass_keeps_the_flux_it_refracts(roughness, mu, inside):
    # Seen from the camera, white glass reflects R and refracts T, compressed by eta^2 (radiance): in flux,
    # R + T eta^2 = 1 with the energy compensation, entering or leaving (total internal reflection included).
    eta = 1.5 if not inside else 1 / 1.5
    rows = lobes(dict(kind=ppm.LOBE_GLASS, color=(1.0,) * 3, tint=(1.0,) * 3, ior=1.5, roughness=roughness))
    d, w, _ = ppm.testing.bsdf_sample(rows, tuple(direction(mu)), 200000, seed=4, inside=inside)
    flux = np.where(d[:, 2] < 0, w[:, 0] * eta * eta, w[:, 0])
    mean, error = flux.mean(), flux.std() / math.sqrt(len(flux))
    # The compensation table is read by linear interpolation over 33 cosines: 2e-3 at the grazing end.
    assert abs(mean - 1.0) <= 5 * error + 2e-3, f"flux albedo {mean:.5f} +- {error:.5f}"
