"""If these fail, the kernel density or its gradient is mis-normalized, so s = |grad L|/L and the adaptive alpha are wrong."""
import math

import numpy as np
import pytest

from ppm_testlib import ppm

KERNELS = {
    # K_R(d) and its gradient with respect to the measurement point, for d = photon - point:
    # moving the point towards a photon raises the density, so the gradient is along +d.
    "EPANECHNIKOV": (lambda u, R: 2 / (math.pi * R ** 2) * (1 - u),
                     lambda u, R: 4 / (math.pi * R ** 4)),
    "BIWEIGHT": (lambda u, R: 3 / (math.pi * R ** 2) * (1 - u) ** 2,
                 lambda u, R: 12 / (math.pi * R ** 4) * (1 - u)),
}


def reference(offsets, weights, R, kernel):
    k, g = KERNELS[kernel]
    u = np.sum(offsets ** 2, 1) / R ** 2
    inside = u < 1
    dens = np.where(inside, weights * k(u, R), 0.0)
    grad = np.where(inside[:, None], (weights * g(u, R))[:, None] * offsets, 0.0)
    return dens, grad


@pytest.mark.parametrize("kernel", list(KERNELS))
@pytest.mark.parametrize("R", [1.0, 1e-3, 250.0])
def test_single_photons_exact(kernel, R):
    # Deterministic: each photon alone gives the kernel's closed form (table in ALGORITHM.md, with the
    # sign of a gradient with respect to the point). float32 kernels would be 1e-6; allow 1e-5 relative.
    rng = np.random.default_rng(1)
    for _ in range(20):
        d = rng.uniform(-1.2, 1.2, 2) * R
        w = rng.uniform(0.1, 3.0)
        dens, grad = ppm.testing.estimate_gradient(d[None].astype(np.float64), np.array([w]), R, kernel=kernel)
        rd, rg = reference(d[None], np.array([w]), R, kernel)
        scale = KERNELS[kernel][0](0.0, R) * w
        assert dens == pytest.approx(rd.sum(), rel=1e-5, abs=1e-9 * scale), f"density at d={d / R} R"
        gscale = KERNELS[kernel][1](0.0, R) * w * R
        np.testing.assert_allclose(np.asarray(grad), rg.sum(0), rtol=1e-5, atol=1e-9 * gscale,
                                   err_msg=f"gradient at d={d / R} R")


def test_gradient_points_towards_photons():
    # One photon at +x: the density grows towards it, so the gradient's x component is positive.
    dens, grad = ppm.testing.estimate_gradient(np.array([[0.5, 0.0]]), np.array([1.0]), 1.0)
    assert dens > 0
    assert grad[0] > 0 and abs(grad[1]) < 1e-12, f"gradient {grad} should point along +x"


def test_outside_and_empty():
    # Photons at or beyond R contribute nothing (the kernel falls continuously to 0 at R); no photons -> 0.
    dens, grad = ppm.testing.estimate_gradient(np.array([[1.0, 0.0], [0.0, -1.5], [3.0, 3.0]]), np.ones(3), 1.0)
    assert dens == pytest.approx(0.0, abs=1e-12) and np.allclose(grad, 0, atol=1e-12)
    dens, grad = ppm.testing.estimate_gradient(np.zeros((0, 2)), np.zeros(0), 1.0)
    assert dens == 0 and np.all(np.asarray(grad) == 0)


@pytest.mark.parametrize("kernel", list(KERNELS))
@pytest.mark.parametrize("R", [1.0, 1e-3, 1e3])
def test_linear_density(kernel, R):
    # Photons uniform over the disk of radius R with weights f(x) * (pi R^2 / n) for the linear density
    # f(x) = a + g.x: both kernels are symmetric and normalized, so E[density] = f(0) = a and
    # E[gradient] = g exactly (no bias for a linear f). Tolerance: 5 standard errors of the sum,
    # computed from the per-photon terms of our own formula; at n = 10^6 that is about 1.5% of |g|.
    n = 1_000_000
    rng = np.random.default_rng(42)
    r = R * np.sqrt(rng.random(n))
    phi = rng.random(n) * 2 * math.pi
    d = np.c_[r * np.cos(phi), r * np.sin(phi)]
    a = 1.0
    g = np.array([0.5, -0.3]) / R  # the density changes by the same fraction across the disk at any R
    w = (a + d @ g) * (math.pi * R ** 2 / n)
    dens, grad = ppm.testing.estimate_gradient(d, w, R, kernel=kernel)
    grad = np.asarray(grad)
    td, tg = reference(d, w, R, kernel)
    sd = td.std() * math.sqrt(n)
    sg = tg.std(0) * math.sqrt(n)
    assert abs(dens - a) <= 5 * sd, f"density {dens} vs {a} +- {5 * sd:.3g}"
    assert np.all(np.abs(grad - g) <= 5 * sg), f"gradient {grad * R} / R vs {g * R} / R (5 sigma {5 * sg * R} / R)"
    # the relative gradient s = |grad| / density is what the adaptive alpha uses
    s = np.linalg.norm(grad) / dens
    s_true = np.linalg.norm(g) / a
    tol = 5 * (np.linalg.norm(sg) / np.linalg.norm(g) + sd / a) * s_true  # first-order error propagation
    assert abs(s - s_true) <= tol, f"s = {s * R:.4f} / R, expected {s_true * R:.4f} / R +- {tol * R:.3g} / R"


BAD_ESTIMATOR_INPUTS = {
    "mismatched lengths": (np.zeros((3, 2)), np.ones(2), 1.0, "EPANECHNIKOV"),
    "zero radius": (np.zeros((3, 2)), np.ones(3), 0.0, "EPANECHNIKOV"),
    "NaN offset": (np.array([[0.1, np.nan]]), np.ones(1), 1.0, "EPANECHNIKOV"),
    "infinite weight": (np.array([[0.1, 0.2]]), np.array([np.inf]), 1.0, "EPANECHNIKOV"),
    "unknown kernel": (np.zeros((3, 2)), np.ones(3), 1.0, "BOX"),
}


@pytest.mark.parametrize("case", list(BAD_ESTIMATOR_INPUTS))
def test_estimator_inputs_validated(case):
    # Like every entry point, the estimator rejects bad input with a ValueError instead of returning NaN.
    offsets, weights, R, kernel = BAD_ESTIMATOR_INPUTS[case]
    with pytest.raises(ValueError):
        ppm.testing.estimate_gradient(offsets, weights, R, kernel=kernel)
