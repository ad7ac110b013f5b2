"""If these fail, the Glossy BSDF (GGX, visible-normal sampling, Cycles' multiple-scattering compensation) samples a
different density than it reports, its weight is not f cos / pdf, it creates or loses energy in a white furnace, or
it no longer gives Cycles' albedo c E + c F_ms (1 - E), F_ms = c E_avg / (1 - c (1 - E_avg))."""
import functools
import math

import numpy as np
import pytest

from ppm_testlib import chi_square_counts, ppm

P_FAIL = 1e-6
ROUGHNESS = (0.05, 0.2, 0.5, 1.0)
VIEW_COSINES = (1.0, 0.6, 0.15)


# ---------------------------------------------------------------- independent reference (Walter et al. 2007)

def lam(c, a2):
    c = np.asarray(c, np.float64)
    return 0.5 * (np.sqrt(1 + a2 * (1 - c * c) / (c * c)) - 1)


def ggx_d(cos_h, a2):
    return a2 / (np.pi * (cos_h * cos_h * (a2 - 1) + 1) ** 2)


def reference_single_scatter(wo, wi, alpha):
    """f (Fresnel 1) and the visible-normal pdf D G1(wo) / (4 cos_o), rows of wo and wi about +Z."""
    a2 = alpha * alpha
    h = wo + wi
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    d = ggx_d(h[..., 2], a2)
    co, ci = wo[..., 2], wi[..., 2]
    f = d / ((1 + lam(co, a2) + lam(ci, a2)) * 4 * co * ci)
    pdf = d / ((1 + lam(co, a2)) * 4 * co)
    return f, pdf


def f82_fresnel(f0, tint):
    """Cycles' F82-tint conductor Fresnel as a function of cos(wo, h), per channel; and its cosine-weighted average."""
    f0, tint = np.asarray(f0, np.float64), np.asarray(tint, np.float64)
    mu_bar = 1 / 7
    b = (f0 + (1 - f0) * (1 - mu_bar) ** 5) * (1 - tint) / (mu_bar * (1 - mu_bar) ** 6)

    def fresnel(c):
        c = np.asarray(c, np.float64)[..., None]
        return np.clip(f0 + (1 - f0) * (1 - c) ** 5 - b * c * (1 - c) ** 6, 0, None)
    return fresnel, f0 * 20 / 21 + 1 / 21 - b / 126


def reference_albedo(mu, alpha, n=1500, fresnel=None):
    """E(mu) = integral of f cos over the hemisphere, in the half vector's coordinates (u, phi) where D cos_h is
    uniform (midpoint rule; u = 1 - (1 - t)^3 resolves GGX's long tail near u = 1)."""
    a2 = alpha * alpha
    t = (np.arange(n) + 0.5) / n
    u = 1 - (1 - t) ** 3
    du_dt = 3 * (1 - t) ** 2
    phi = (np.arange(n) + 0.5) / n * 2 * np.pi
    U, P = np.meshgrid(u, phi, indexing="ij")
    # h from u = tan^2 / (a2 + tan^2): uniform in (u, phi) under D(h) cos(theta_h)
    tan2 = a2 * U / (1 - U)
    ch = 1 / np.sqrt(1 + tan2)
    sh = np.sqrt(1 - ch * ch)
    h = np.stack([sh * np.cos(P), sh * np.sin(P), ch], -1)
    wo = np.array([math.sqrt(1 - mu * mu), 0.0, mu])
    woh = h @ wo
    wi = 2 * woh[..., None] * h - wo
    ok = (woh > 0) & (wi[..., 2] > 0)
    # E = integral over h of D cos_h * [G2 (wo.h) / (cos_o cos_h)]: the bracket is f cos_i |dwi/dh| / (D cos_h)
    g2 = 1 / (1 + lam(mu, a2) + lam(np.where(ok, wi[..., 2], 1.0), a2))
    value = np.where(ok, g2 * woh / (mu * ch), 0.0) * du_dt[:, None]
    if fresnel is not None:  # per channel, F at the microfacet: (3,)
        return (value[..., None] * fresnel(np.clip(woh, 0, 1))).mean(axis=(0, 1))
    return float(value.mean())


def compensation(e, e_avg, f):
    """Cycles' Multiscatter GGX scale 1 + F_ms (1 - E) / E, F_ms = F E_avg / (1 - F (1 - E_avg))."""
    f_ms = f * e_avg / (1 - f * (1 - e_avg))
    return 1 + f_ms * (1 - e) / e


TABLE_NODES = 33  # microfacet.h GgxAlbedoTable::kSize: E at mu = max(1e-3, i / 32), linear in between
ENGINE_QUADRATURE = 1e-4  # microfacet.h: the engine's own quadrature of E at each node, error below 1e-4


@functools.lru_cache(maxsize=None)
def tabulated_albedo(alpha):
    """E at the engine's table nodes (from our quadrature) and the table's trapezoid average 2 int E mu dmu."""
    nodes = np.maximum(1e-3, np.arange(TABLE_NODES) / (TABLE_NODES - 1))
    values = np.array([reference_albedo(float(m), alpha, 300) for m in nodes])
    grid = np.arange(TABLE_NODES) / (TABLE_NODES - 1)
    average = float(np.sum((values[:-1] * grid[:-1] + values[1:] * grid[1:]) * np.diff(grid)))
    return values, average


def table_allowance(mu, alpha, e, e_avg, e_fresnel, f_avg):
    """How far the engine's tabulated compensation may move the albedo E_F (1 + F_ms (1 - E) / E) from the exact
    one: the exact E and E_avg against the table's interpolated E and trapezoid average, plus the engine's own
    quadrature error at the nodes (the albedo moves by at most about as much as E and E_avg do)."""
    values, table_average = tabulated_albedo(alpha)
    table_e = float(np.interp(mu, np.arange(TABLE_NODES) / (TABLE_NODES - 1), values))
    moved = np.abs(e_fresnel * (compensation(table_e, table_average, f_avg) - compensation(e, e_avg, f_avg)))
    return moved + 2 * ENGINE_QUADRATURE


def direction(mu, phi=0.0):
    s = math.sqrt(max(0.0, 1 - mu * mu))
    return np.array([s * math.cos(phi), s * math.sin(phi), mu])


# ---------------------------------------------------------------- sampling: chi-square in half-vector coordinates

@pytest.mark.parametrize("roughness", ROUGHNESS)
@pytest.mark.parametrize("mu", VIEW_COSINES)
def test_glossy_sampling_chi_square(roughness, mu):
    # Half vectors h of the sampled wi, in (u = tan^2 / (a2 + tan^2), phi / 2 pi): uniform under D cos_h, so the
    # visible-normal density there is G1(wo) (wo.h)+ / (cos_o cos_h), smooth at any roughness. Binned in
    # t = 1 - (1 - u)^(1/3) (density times du/dt = 3 (1 - t)^2), which spreads GGX's long tail near u = 1 over
    # several bins. Cell masses from a 24 x 24 midpoint sub-grid per cell; samples whose wi falls below the
    # horizon form one more cell.
    alpha = roughness * roughness
    a2 = alpha * alpha
    wo = direction(mu)
    n, bins, sub = 200000, (12, 24), 24
    d, w, _ = ppm.testing.glossy_sample(tuple(wo), roughness, (1, 1, 1), n, seed=11)
    valid = w[:, 0] > 0
    h = d[valid] + wo
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    tan2 = (1 - h[:, 2] ** 2) / h[:, 2] ** 2
    u = tan2 / (a2 + tan2)
    t = 1 - np.cbrt(1 - u)
    phi = (np.arctan2(h[:, 1], h[:, 0]) / (2 * np.pi)) % 1.0
    counts, _, _ = np.histogram2d(t, phi, bins=bins, range=[[0, 1], [0, 1]])

    ft = (np.arange(bins[0] * sub) + 0.5) / (bins[0] * sub)
    fp = (np.arange(bins[1] * sub) + 0.5) / (bins[1] * sub)
    T, P = np.meshgrid(ft, fp, indexing="ij")
    U = 1 - (1 - T) ** 3
    t2 = a2 * U / (1 - U)
    ch = 1 / np.sqrt(1 + t2)
    sh = np.sqrt(1 - ch * ch)
    hh = np.stack([sh * np.cos(2 * np.pi * P), sh * np.sin(2 * np.pi * P), ch], -1)
    woh = hh @ wo
    wi_z = 2 * woh * ch - mu
    density = np.where((woh > 0) & (wi_z > 0), woh / ((1 + lam(mu, a2)) * mu * ch), 0.0) * 3 * (1 - T) ** 2
    mass = density.reshape(bins[0], sub, bins[1], sub).mean(axis=(1, 3)) / (bins[0] * bins[1])
    observed = np.append(counts.ravel(), n - valid.sum())
    expected = np.append(mass.ravel(), max(0.0, 1 - mass.sum())) * n
    # Cells expecting fewer than 20 samples are pooled into one (the usual chi-square practice).
    keep = expected >= 20
    observed = np.append(observed[keep], observed[~keep].sum())
    expected = np.append(expected[keep], expected[~keep].sum())
    if expected[-1] < 20:  # too little pooled mass to test as a cell: it must then hold few samples
        assert observed[-1] <= 20 + 3 * expected[-1], f"{observed[-1]} samples where the density is ~0"
        observed, expected = observed[:-1], expected[:-1]
    stat, p = chi_square_counts(observed, expected * observed.sum() / expected.sum())
    assert p > P_FAIL, f"chi-square {stat:.1f} on {len(observed) - 1} dof, p = {p:.2e}"


# ---------------------------------------------------------------- pdf, evaluation, weight agree

@pytest.mark.parametrize("roughness", ROUGHNESS)
@pytest.mark.parametrize("photon", [False, True])
def test_glossy_sample_weight_is_f_cos_over_pdf(roughness, photon):
    # For each sample: the pdf it reports equals the evaluated pdf and the reference D G1 / (4 cos_o); its weight
    # equals f cos / pdf with f evaluated with (view, light) = (wo, wi), or for photons (which travel the other way)
    # with (wi, wo) and the cosine at wi. float32 arithmetic: 2e-3 relative (the compensation table interpolates).
    color = (0.9, 0.6, 0.3)
    for mu in VIEW_COSINES:
        wo = direction(mu, 0.4)
        d, w, pdf = ppm.testing.glossy_sample(tuple(wo), roughness, color, 2000, seed=3, photon=photon)
        ok = w[:, 0] > 0
        d, w, pdf = d[ok], w[ok], pdf[ok]
        wos = np.broadcast_to(wo, d.shape).astype(np.float32)
        f, epdf = ppm.testing.glossy_evaluate(wos, d.astype(np.float32), roughness, color)
        np.testing.assert_allclose(pdf, epdf, rtol=2e-3)
        _, rpdf = reference_single_scatter(wos.astype(np.float64), d.astype(np.float64), roughness ** 2)
        np.testing.assert_allclose(pdf, rpdf, rtol=2e-3)
        if photon:
            f_adjoint, _ = ppm.testing.glossy_evaluate(d.astype(np.float32), wos, roughness, color)
            np.testing.assert_allclose(w, f_adjoint * d[:, 2:3] / pdf[:, None], rtol=3e-3)
        else:
            np.testing.assert_allclose(w, f * d[:, 2:3] / pdf[:, None], rtol=3e-3)


def test_glossy_below_the_horizon_is_zero():
    wo = np.array([[0.6, 0.0, 0.8]], np.float32)
    f, pdf = ppm.testing.glossy_evaluate(wo, np.array([[0.6, 0.0, -0.8]], np.float32), 0.5, (1, 1, 1))
    assert f.max() == 0 and pdf[0] == 0
    f, pdf = ppm.testing.glossy_evaluate(np.array([[0.6, 0.0, -0.8]], np.float32), wo, 0.5, (1, 1, 1))
    assert f.max() == 0 and pdf[0] == 0


@pytest.mark.parametrize("roughness", ROUGHNESS)
def test_glossy_reciprocity_up_to_the_compensation(roughness):
    # The single-scattering lobe is reciprocal; Cycles' compensation (white: F_ms = 1, 1 + (1 - E) / E = 1 / E) is read at the
    # view direction only, so f(wo, wi) E(mu_o) = f(wi, wo) E(mu_i) = f_ss. E from our own quadrature, not the
    # engine's table: 5e-3 relative (the table's interpolation and quadrature error).
    alpha = roughness ** 2
    rng = np.random.default_rng(2)
    pairs = []
    for _ in range(40):
        mo, mi = rng.uniform(0.2, 1.0, 2)
        pairs.append((direction(mo, rng.uniform(0, 2 * np.pi)), direction(mi, rng.uniform(0, 2 * np.pi))))
    wo = np.array([p[0] for p in pairs], np.float32)
    wi = np.array([p[1] for p in pairs], np.float32)
    if roughness < 0.1:  # a sharp lobe: keep the pairs near the mirror direction, where f is not ~0
        wi = (wo * np.array([-1, -1, 1]) + 0.02 * rng.normal(size=wo.shape)).astype(np.float32)
        wi /= np.linalg.norm(wi, axis=1, keepdims=True)
    f_ab, _ = ppm.testing.glossy_evaluate(wo, wi, roughness, (1, 1, 1))
    f_ba, _ = ppm.testing.glossy_evaluate(wi, wo, roughness, (1, 1, 1))
    e_o = np.array([reference_albedo(float(m), alpha, 600) for m in wo[:, 2]])
    e_i = np.array([reference_albedo(float(m), alpha, 600) for m in wi[:, 2]])
    f_ss, _ = reference_single_scatter(wo.astype(np.float64), wi.astype(np.float64), alpha)
    lit = f_ss > 1e-3 * f_ss.max()
    np.testing.assert_allclose((f_ab[:, 0] * e_o)[lit], f_ss[lit], rtol=5e-3)
    np.testing.assert_allclose((f_ba[:, 0] * e_i)[lit], f_ss[lit], rtol=5e-3)


# ---------------------------------------------------------------- white furnace, Cycles' albedo

@pytest.mark.parametrize("roughness", ROUGHNESS)
@pytest.mark.parametrize("mu", VIEW_COSINES)
def test_glossy_white_furnace(roughness, mu):
    # The mean sample weight is the directional albedo. White: exactly 1 (the compensation restores the lost
    # energy, never more). Grey c: Cycles' c E + c F_ms (1 - E) (measure/cycles_albedo.py measured Cycles 5.0 to
    # follow it within 5e-4), E and E_avg from our quadrature. Tolerance 5 standard errors of the mean plus what
    # the engine's compensation table may move (table_allowance).
    n = 100000
    wo = direction(mu)
    _, w, _ = ppm.testing.glossy_sample(tuple(wo), roughness, (1.0, 0.5, 0.25), n, seed=9)
    alpha = roughness ** 2
    e = reference_albedo(mu, alpha)
    mus = (np.arange(48) + 0.5) / 48
    e_avg = 2 * np.mean([reference_albedo(float(m), alpha, 300) * m for m in mus])
    for k, c in enumerate((1.0, 0.5, 0.25)):
        expected = c * e * compensation(e, e_avg, c)  # = c E + c F_ms (1 - E)
        allowance = table_allowance(mu, alpha, e, e_avg, c * e, c)
        mean, error = w[:, k].mean(), w[:, k].std() / math.sqrt(n)
        assert mean <= c + 5 * error + allowance, f"energy created: {mean} for colour {c}"
        assert abs(mean - expected) <= 5 * error + allowance, (
            f"colour {c}: albedo {mean:.5f}, expected {expected:.5f} +- {5 * error + allowance:.5f}")


def test_glossy_rejects_mirror_roughness():
    # Below Cycles' singular threshold (alpha^2 <= 1e-7) the lobe is a mirror: the sampler refuses it.
    with pytest.raises(ValueError):
        ppm.testing.glossy_sample((0, 0, 1), 0.01, (1, 1, 1), 10)


def test_photon_direction_encoding():
    # 16 bits per octahedral coordinate: better than 1e-3 radians everywhere, including the poles and -Z (the
    # sharpest lobe that gathers photons, alpha 0.0225, is 20 times wider).
    rng = np.random.default_rng(1)
    d = rng.normal(size=(20000, 3))
    d = np.vstack([d, np.eye(3), -np.eye(3)])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    back = ppm.testing.encode_decode_direction(d.astype(np.float32))
    angle = np.arccos(np.clip((back * d).sum(axis=1), -1, 1))
    assert angle.max() < 1e-3, angle.max()


# ---------------------------------------------------------------- the Principled BSDF's metal (F82 tint)

COPPER = (0.95, 0.64, 0.54)


@pytest.mark.parametrize("roughness", ROUGHNESS)
@pytest.mark.parametrize("tint", [(1.0, 1.0, 1.0), (0.5, 0.8, 1.0)])
def test_metal_furnace_matches_f82_albedo(roughness, tint):
    # The metal's albedo: E_F(mu) = integral of F(wo.h) f_ss cos, times Cycles' compensation with the Fresnel's
    # cosine-weighted average F_avg: E_F (1 + F_ms (1 - E) / E), F_ms = F_avg E_avg / (1 - F_avg (1 - E_avg)).
    # All from our own quadrature; measure/cycles_albedo.py found Cycles within 2e-3 of the engine for copper.
    # Energy: never above 1. Tolerance 5 standard errors plus what the compensation table may move.
    alpha = roughness ** 2
    fresnel, f_avg = f82_fresnel(COPPER, tint)
    mus = (np.arange(48) + 0.5) / 48
    e_avg = 2 * np.mean([reference_albedo(float(m), alpha, 300) * m for m in mus])
    n = 100000
    for mu in VIEW_COSINES:
        _, w, _ = ppm.testing.glossy_sample(tuple(direction(mu)), roughness, COPPER, n, seed=4, f82_tint=tint)
        e = reference_albedo(mu, alpha)
        e_fresnel = reference_albedo(mu, alpha, fresnel=fresnel)
        expected = e_fresnel * compensation(e, e_avg, f_avg)
        allowance = table_allowance(mu, alpha, e, e_avg, e_fresnel, f_avg)
        w = w.astype(np.float64)  # a float32 column's mean drifts by up to 1e-3 over 1e5 samples
        mean, error = w.mean(axis=0), w.std(axis=0) / math.sqrt(n)
        assert np.all(mean <= 1 + 5 * error + allowance)
        assert np.all(np.abs(mean - expected) <= 5 * error + allowance), (
            f"mu {mu}: {mean} against {expected} +- {5 * error + allowance}")


def test_white_metal_reflects_everything():
    # F0 = 1 and a white tint: F = 1 at every angle, so the metal is the white Glossy lobe: albedo 1.
    for roughness in ROUGHNESS:
        _, w, _ = ppm.testing.glossy_sample(tuple(direction(0.6)), roughness, (1, 1, 1), 50000, seed=2, f82_tint=(1, 1, 1))
        assert abs(w.mean() - 1) < 3e-3, (roughness, w.mean())


@pytest.mark.parametrize("roughness", ROUGHNESS)
def test_metal_sample_weight_is_f_cos_over_pdf(roughness):
    # With the angle-dependent Fresnel too, each sample's weight is f cos / pdf (camera and photon directions).
    tint = (0.5, 0.8, 1.0)
    for photon in (False, True):
        wo = direction(0.5, 1.1)
        d, w, pdf = ppm.testing.glossy_sample(tuple(wo), roughness, COPPER, 2000, seed=8, photon=photon, f82_tint=tint)
        ok = w[:, 0] > 0
        d, w, pdf = d[ok], w[ok], pdf[ok]
        wos = np.broadcast_to(wo, d.shape).astype(np.float32)
        view, light = (d.astype(np.float32), wos) if photon else (wos, d.astype(np.float32))
        f, _ = ppm.testing.glossy_evaluate(view, light, roughness, COPPER, f82_tint=tint)
        np.testing.assert_allclose(w, f * d[:, 2:3] / pdf[:, None], rtol=3e-3)
