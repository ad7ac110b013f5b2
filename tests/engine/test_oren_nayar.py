"""If these fail, a Diffuse BSDF with Roughness (or the Principled BSDF's Diffuse Roughness) no longer reflects as
Cycles' Oren-Nayar lobe does: Fujii's improved model with the energy-preserving multiple-scattering term, which
keeps a white surface at albedo 1 and which Cycles weights by the colour's square beside the closure's colour
(measure.cycles_albedo --models oren_nayar measured Cycles 5.0 to follow this reference within 2e-4)."""
import math

import numpy as np
import pytest

from ppm_testlib import ppm

ROUGHNESS = (0.05, 0.2, 0.5, 1.0)
VIEW_COSINES = (1.0, 0.6, 0.15)


# ---------------------------------------------------------------- independent reference (numpy, float64)

def constants(sigma):
    a = 1 / (math.pi + sigma * (math.pi / 2 - 2 / 3))
    b = sigma * a
    return a, b, a * math.pi + b * (2 * math.pi - 5.6) / 3


def fujii_g(mu):
    mu = np.asarray(mu, np.float64)
    s = np.sqrt(np.clip(1 - mu * mu, 0, 1))
    theta = np.arccos(np.clip(mu, -1, 1))
    safe = np.maximum(mu, 1e-12)
    return np.where(mu < 1e-6, (math.pi / 2 - 2 / 3) - mu,
                    s * (theta - 2 / 3 - s * mu) + 2 / 3 * (s / safe) * (1 - s ** 3))


def reference_f(wo, wi, sigma, color):
    """f (n, 3) between rows of wo and wi about +Z, for a Diffuse BSDF of roughness sigma and colour."""
    a, b, e_avg = constants(sigma)
    co, ci = np.clip(wo[:, 2], 0, None), np.clip(wi[:, 2], 0, None)
    s = (wo * wi).sum(axis=1) - ci * co
    t = np.where(s > 0, s / np.maximum(np.maximum(ci, co), 1e-30), s)
    lost = (1 - (a * math.pi + b * fujii_g(ci))) * (1 - (a * math.pi + b * fujii_g(co)))
    c = np.asarray(color, np.float64)
    multiple = c * c * e_avg / (math.pi * (1 - e_avg) * (1 - c * (1 - e_avg)))
    return c * ((a + b * t)[:, None] + multiple * lost[:, None])


def reference_albedo(mu, sigma, color, n=600):
    """The directional albedo integral of f cos_i over the hemisphere (midpoint rule in cos_i and phi)."""
    ct = (np.arange(n) + 0.5) / n
    phi = (np.arange(2 * n) + 0.5) / (2 * n) * 2 * math.pi
    C, P = np.meshgrid(ct, phi, indexing="ij")
    S = np.sqrt(1 - C * C)
    wi = np.stack([S * np.cos(P), S * np.sin(P), C], -1).reshape(-1, 3)
    wo = np.broadcast_to(direction(mu), wi.shape)
    f = reference_f(wo, wi, sigma, color)
    return (f * wi[:, 2:3]).mean(axis=0) * 2 * math.pi


def direction(mu, phi=0.0):
    s = math.sqrt(max(0.0, 1 - mu * mu))
    return np.array([s * math.cos(phi), s * math.sin(phi), mu])


def rough_diffuse(sigma, color):
    return ppm.records("lobe", [dict(kind=ppm.LOBE_DIFFUSE, color=color, roughness=sigma)])


def random_hemisphere(rng, n):
    v = rng.normal(size=(n, 3))
    v[:, 2] = np.abs(v[:, 2])
    return v / np.linalg.norm(v, axis=1, keepdims=True)


# ---------------------------------------------------------------- tests

@pytest.mark.parametrize("sigma", ROUGHNESS)
def test_rough_diffuse_evaluates_as_the_reference(sigma):
    # float32 evaluation of a smooth function: 1e-5 relative.
    rng = np.random.default_rng(3)
    wo, wi = random_hemisphere(rng, 2000), random_hemisphere(rng, 2000)
    color = (0.9, 0.5, 0.1)
    f, pdf = ppm.testing.bsdf_evaluate(rough_diffuse(sigma, color), wo.astype(np.float32), wi.astype(np.float32))
    np.testing.assert_allclose(f, reference_f(wo, wi, sigma, color), rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(pdf, wi[:, 2] / math.pi, rtol=1e-5)  # sampled as Lambert


@pytest.mark.parametrize("sigma", ROUGHNESS)
def test_rough_diffuse_is_reciprocal(sigma):
    # Single and multiple scattering are both symmetric in the two directions: photons and the camera agree.
    rng = np.random.default_rng(4)
    wo, wi = random_hemisphere(rng, 1000).astype(np.float32), random_hemisphere(rng, 1000).astype(np.float32)
    rows = rough_diffuse(sigma, (0.6, 0.6, 0.3))
    forward, _ = ppm.testing.bsdf_evaluate(rows, wo, wi)
    backward, _ = ppm.testing.bsdf_evaluate(rows, wi, wo)
    np.testing.assert_allclose(forward, backward, rtol=1e-5, atol=1e-8)


@pytest.mark.parametrize("sigma", ROUGHNESS)
@pytest.mark.parametrize("mu", VIEW_COSINES)
def test_rough_diffuse_furnace(sigma, mu):
    # The mean sample weight is the directional albedo: white exactly 1 (the multiple-scattering term restores
    # what single scattering loses, never more), grey the reference's integral. 5 standard errors of the mean
    # plus the reference quadrature's own error (1e-5 at n = 600).
    n = 200000
    colors = (1.0, 0.5, 0.2)
    _, w, _ = ppm.testing.bsdf_sample(rough_diffuse(sigma, colors), tuple(direction(mu)), n, seed=6)
    w = w.astype(np.float64)
    mean, error = w.mean(axis=0), w.std(axis=0) / math.sqrt(n)
    expected = reference_albedo(mu, sigma, colors)
    assert abs(expected[0] - 1) < 1e-4, f"reference white albedo {expected[0]}"
    assert np.all(mean <= np.asarray(colors) + 5 * error + 1e-5), f"energy created: {mean}"
    assert np.all(np.abs(mean - expected) <= 5 * error + 1e-5), f"albedo {mean} against {expected} +- {5 * error}"


def test_roughness_zero_is_lambert():
    # Roughness 0 (below Cycles' 1e-5) is the Lambert lobe, exactly color / pi.
    rng = np.random.default_rng(5)
    wo, wi = random_hemisphere(rng, 100).astype(np.float32), random_hemisphere(rng, 100).astype(np.float32)
    for sigma in (0.0, 5e-6):
        f, _ = ppm.testing.bsdf_evaluate(rough_diffuse(sigma, (0.5, 0.5, 0.5)), wo, wi)
        np.testing.assert_allclose(f, 0.5 / math.pi, rtol=1e-6)
