"""If these fail, the diffuse BSDF does not sample cos/pi, or glass picks reflection with the wrong Fresnel odds."""
import math

import numpy as np
import pytest

from ppm_testlib import chi2_sf, chi_square_counts, ppm

# A p-value below this fails a goodness-of-fit test: with about 20 such tests in the suite a correct
# sampler fails one by chance with probability 2e-5. Low-discrepancy samplers give p-values near 1,
# which pass (only the upper tail is tested).
P_FAIL = 1e-6


def fresnel_reference(cos_i, ior):
    """Unpolarized Fresnel reflectance of a smooth dielectric, textbook form (Born & Wolf).
    cos_i > 0: from outside (index 1) into ior; cos_i < 0: from inside (ior) out to index 1."""
    n1, n2 = (1.0, ior) if cos_i > 0 else (ior, 1.0)
    ci = abs(cos_i)
    sin_t = n1 / n2 * math.sqrt(max(0.0, 1 - ci * ci))
    if sin_t >= 1:
        return 1.0
    ct = math.sqrt(1 - sin_t * sin_t)
    rs = (n1 * ci - n2 * ct) / (n1 * ci + n2 * ct)
    rp = (n2 * ci - n1 * ct) / (n2 * ci + n1 * ct)
    return 0.5 * (rs * rs + rp * rp)


# ---------------------------------------------------------------- cosine-weighted hemisphere

def test_cosine_hemisphere_directions_are_unit_and_upper():
    d = ppm.testing.sample_cosine_hemisphere(50000, seed=3)
    assert d.shape == (50000, 3)
    # unit vectors; 1e-6 allows float32 arithmetic inside the engine (a few ulp of 6e-8)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-6)
    assert np.all(d[:, 2] >= 0), "a diffuse sample went below the surface"


@pytest.mark.parametrize("seed", [0, 12345])
def test_cosine_hemisphere_chi_square(seed):
    # Under p(w) = cos(theta)/pi, sin^2(theta) and phi/(2 pi) are independent and uniform on [0, 1):
    # a 16 x 32 grid of equiprobable cells, 200,000 samples (390 expected per cell).
    n = 200000
    d = ppm.testing.sample_cosine_hemisphere(n, seed=seed)
    sin2 = np.clip(1 - d[:, 2] ** 2, 0, 1 - 1e-12)
    phi = (np.arctan2(d[:, 1], d[:, 0]) / (2 * math.pi)) % 1.0
    counts, _, _ = np.histogram2d(sin2, phi, bins=[16, 32], range=[[0, 1], [0, 1]])
    stat, p = chi_square_counts(counts, np.full(counts.shape, n / counts.size))
    assert p > P_FAIL, f"chi-square {stat:.1f} on {counts.size - 1} dof, p = {p:.2e}"


def test_cosine_hemisphere_mean_cosine():
    # E[cos theta] = 2/3 under cos/pi; per-sample std of cos is sqrt(1/2 - 4/9) = 0.2357, so the mean of
    # 200,000 has sigma 5.3e-4: allow 5 sigma.
    n = 200000
    d = ppm.testing.sample_cosine_hemisphere(n, seed=7)
    assert abs(d[:, 2].mean() - 2 / 3) < 5 * 0.2357 / math.sqrt(n)


def test_cosine_hemisphere_seed():
    a = ppm.testing.sample_cosine_hemisphere(1000, seed=1)
    b = ppm.testing.sample_cosine_hemisphere(1000, seed=1)
    c = ppm.testing.sample_cosine_hemisphere(1000, seed=2)
    assert np.array_equal(a, b), "same seed, different samples"
    assert not np.array_equal(a, c), "the seed is ignored"


# ---------------------------------------------------------------- Fresnel

@pytest.mark.parametrize("ior", [1.33, 1.45, 1.5, 2.42])
def test_fresnel_normal_incidence(ior):
    # Closed form at normal incidence: ((n - 1)/(n + 1))^2, from either side. Deterministic: 1e-6.
    expected = ((ior - 1) / (ior + 1)) ** 2
    assert ppm.testing.fresnel_dielectric(1.0, ior) == pytest.approx(expected, abs=1e-6)
    assert ppm.testing.fresnel_dielectric(-1.0, ior) == pytest.approx(expected, abs=1e-6)


@pytest.mark.parametrize("ior", [1.33, 1.5, 2.42])
def test_fresnel_total_internal_reflection(ior):
    # From inside beyond the critical angle sin(theta_c) = 1/ior, everything reflects: exactly 1.
    cos_c = math.sqrt(1 - 1 / ior ** 2)
    for c in np.linspace(0.01, cos_c * 0.999, 7):
        assert ppm.testing.fresnel_dielectric(-float(c), ior) == pytest.approx(1.0, abs=1e-6), f"cos {c}"
    # just inside the critical angle it is below 1 and rises to 1 continuously
    assert ppm.testing.fresnel_dielectric(-cos_c * 1.01, ior) < 1.0


@pytest.mark.parametrize("ior", [1.33, 1.5, 2.42])
def test_fresnel_all_angles(ior):
    # Against the textbook unpolarized formula at many angles from both sides. float32 evaluation: 1e-5.
    for c in np.concatenate([np.linspace(0.001, 1, 40), -np.linspace(0.001, 1, 40)]):
        got = ppm.testing.fresnel_dielectric(float(c), ior)
        assert got == pytest.approx(fresnel_reference(float(c), ior), abs=1e-5), f"cos {c}"


def test_fresnel_grazing_and_matched():
    # Grazing incidence reflects everything; an index-matched interface reflects nothing.
    assert ppm.testing.fresnel_dielectric(1e-7, 1.5) == pytest.approx(1.0, abs=1e-4)
    assert ppm.testing.fresnel_dielectric(0.6, 1.0) == pytest.approx(0.0, abs=1e-7)


def test_fresnel_ior_below_one_is_inside_out():
    # ior < 1 (Blender allows it): entering a thinner medium from outside is the same interface seen
    # from inside with 1/ior, so total internal reflection happens from outside.
    for c in (0.9, 0.5, 0.2):
        assert ppm.testing.fresnel_dielectric(c, 1 / 1.5) == pytest.approx(fresnel_reference(-c, 1.5), abs=1e-5)


# ---------------------------------------------------------------- glass sampling

GLASS_CASES = [(1.0, 1.5), (0.7, 1.5), (0.3, 1.5), (0.05, 1.5), (-1.0, 1.5), (-0.8, 1.5), (0.5, 2.42),
               (-0.95, 1.33)]


@pytest.mark.parametrize("cos_theta,ior", GLASS_CASES)
def test_glass_selection_matches_fresnel(cos_theta, ior):
    # The reflection count of n Bernoulli(F) trials has sigma sqrt(n F (1-F)); allow 5 sigma plus one
    # count for discreteness. F from our own formula, not from the engine.
    n = 100000
    F = fresnel_reference(cos_theta, ior)
    refl = ppm.testing.sample_glass(cos_theta, ior, n, seed=11)
    assert refl.shape == (n,) and refl.dtype == np.bool_
    k = int(refl.sum())
    tol = 5 * math.sqrt(n * F * (1 - F)) + 1
    assert abs(k - n * F) <= tol, f"reflected {k} of {n}, expected {n * F:.0f} +- {tol:.0f} (F = {F:.5f})"


def test_glass_total_internal_reflection_always_reflects():
    # From inside beyond the critical angle (cos 0.6 < 0.745 for ior 1.5) reflection is certain.
    assert ppm.testing.sample_glass(-0.6, 1.5, 20000, seed=1).all()
    assert ppm.testing.sample_glass(-0.05, 1.5, 20000, seed=2).all()


def test_glass_selection_chi_square_over_angles():
    # All angles at once: sum of ((k - nF)^2 / (nF(1-F))) over 12 angles is chi-square with 12 dof.
    n = 50000
    stat = 0.0
    cosines = list(np.linspace(0.05, 1, 6)) + list(-np.linspace(0.8, 1, 6))
    for i, c in enumerate(cosines):
        F = fresnel_reference(float(c), 1.5)
        k = ppm.testing.sample_glass(float(c), 1.5, n, seed=100 + i).sum()
        stat += (k - n * F) ** 2 / (n * F * (1 - F))
    p = chi2_sf(stat, len(cosines))
    assert p > P_FAIL, f"chi-square {stat:.1f} on {len(cosines)} dof, p = {p:.2e}"
