"""If these fail, the light tree that picks each light sample's emitter picks with another probability than the one
the estimate divides by (chi-square of its choices against its own probabilities), gives an emitter probability 0
where that emitter lights the receiver (the image loses that light: bias), or sums to more than one. The scenes mix every kind of emitter the engine has, at 1, 8 and 1000 emitters."""
import math

import numpy as np
import pytest

from ppm_testlib import SceneBuilder, centered_quad, chi_square_counts, frame_looking, normalize, ppm, translation

P_FAIL = 1e-6            # as in test_sampling_chi_square.py
CHOICES = 200000         # per receiver
LIGHT_SAMPLES = 4000     # per emitter and receiver, for the zero-probability check


def floor(b):
    b.mesh(*centered_quad((0, 0, 0), (5, 0, 0), (0, 5, 0)), b.material("DIFFUSE"))


def one_light():
    b = SceneBuilder()
    floor(b)
    b.light("POINT", translation((0.5, 0.2, 3.0)), 800.0, radius=0.1)
    return b.build()


def eight_emitters():
    """One emitter of each kind the engine has: point, sphere, spot, rectangle, disk, sun, an emissive triangle
    pair, the world."""
    b = SceneBuilder()
    floor(b)
    b.light("POINT", translation((-2.0, 1.0, 2.0)), 300.0)
    b.light("POINT", translation((2.5, 2.0, 1.0)), 150.0, radius=0.4)
    b.light("SPOT", frame_looking((0.0, -3.0, 3.0), (0.0, 0.6, -1.0)), 2000.0, spot_size=math.radians(40), radius=0.3,
            soft_falloff=True)
    b.light("AREA", frame_looking((1.5, -1.0, 2.5), (-0.2, 0.1, -1.0)), 200.0, area_shape="RECTANGLE",
            area_size=(1.2, 0.5))
    b.light("AREA", frame_looking((-3.0, -2.0, 1.5), (0.7, 0.3, -0.6)), 120.0, area_shape="DISK", area_size=(0.8, 0.8))
    b.light("SUN", frame_looking((0, 0, 10), (0.3, 0.2, -1.0)), 3.0, sun_angle=math.radians(5))
    glow = b.material("DIFFUSE", color=(0.5, 0.5, 0.5), emission=(4.0, 3.0, 2.0))
    b.mesh(*centered_quad((0.0, 3.0, 1.5), (0.5, 0, 0), (0, 0, 0.5)), glow)  # a vertical emissive square
    b.world = (0.05, 0.05, 0.05)
    return b.build()


def thousand_lights():
    """1000 lights in clusters of different power and kind over the floor, with the world."""
    rng = np.random.default_rng(7)
    b = SceneBuilder()
    floor(b)
    centers = rng.uniform((-4, -4, 0.5), (4, 4, 3.5), size=(10, 3))
    for i in range(1000):
        p = centers[i % 10] + rng.normal(0, 0.4, 3)
        p[2] = max(p[2], 0.2)
        power = float(rng.choice([1.0, 10.0, 100.0])) * (1 + i % 10)
        if i % 4 == 3:
            b.light("SPOT", frame_looking(p, rng.normal(0, 0.5, 3) + (0, 0, -1)), power,
                    spot_size=math.radians(rng.uniform(20, 90)), radius=0.1 * (i % 2), soft_falloff=True)
        elif i % 4 == 2:
            b.light("AREA", frame_looking(p, rng.normal(0, 0.5, 3) + (0, 0, -1)), power, area_size=(0.2, 0.2))
        else:
            b.light("POINT", translation(p), power, radius=0.05 * (i % 2))
    b.world = (0.02, 0.03, 0.04)
    return b.build()


def poisson_upper_tail(k, lam):
    """P(X >= k) for X Poisson with mean lam."""
    term, below = math.exp(-lam), 0.0
    for i in range(k):
        below += term
        term *= lam / (i + 1)
    return max(0.0, 1.0 - below)


SCENES = {"1 light": one_light, "8 emitters": eight_emitters, "1000 lights": thousand_lights}


def receivers(count=6, seed=3):
    """Points on the floor facing up, and points in the air facing anywhere (some away from every light)."""
    rng = np.random.default_rng(seed)
    points = [(rng.uniform(-4, 4), rng.uniform(-4, 4), 0.0) for _ in range(count)]
    normals = [(0.0, 0.0, 1.0)] * count
    for _ in range(count):
        points.append(tuple(rng.uniform((-4, -4, 0.2), (4, 4, 3.5))))
        normals.append(tuple(normalize(rng.normal(size=3))))
    points.append((0.0, 0.0, 0.0))
    normals.append((0.0, 0.0, -1.0))  # the floor's underside: only the world (where there is one) reaches it
    return list(zip(points, normals))


@pytest.fixture(scope="module", params=list(SCENES))
def scene(request):
    return SCENES[request.param]()


def test_choices_follow_the_probabilities_the_estimate_divides_by(scene):
    for point, normal in receivers():
        p = ppm.testing.light_probabilities(scene, point, normal).astype(np.float64)
        chosen, reported = ppm.testing.choose_lights(scene, point, normal, CHOICES, seed=11)
        # The probability a choice reports is the one light_probabilities gives for that emitter (float32 sums).
        some = chosen >= 0
        np.testing.assert_allclose(reported[some], p[chosen[some]], rtol=1e-4)
        none_expected = max(0.0, 1.0 - p.sum())
        counts = np.bincount(chosen[some], minlength=len(p)).astype(np.float64)
        expected = CHOICES * p
        # Emitters the tree gives no probability are never chosen; the others' counts follow N p (chi-square,
        # small expected counts pooled into one bin so that each bin expects at least 5).
        assert counts[p == 0].sum() == 0, (point, normal, np.flatnonzero((p == 0) & (counts > 0)))
        small = (expected < 5) & (p > 0)
        bins_observed = list(counts[expected >= 5]) + [counts[small].sum()]
        bins_expected = list(expected[expected >= 5]) + [expected[small].sum()]
        bins_observed.append(float(np.sum(~some)))
        bins_expected.append(CHOICES * none_expected)
        keep = np.array(bins_expected) >= 5
        # What the pooling left below 5 expected (a tiny pooled bin, "none" where all can light) is a Poisson
        # count of mean lam: its upper tail P(X >= k) must stay above P_FAIL.
        k = int(np.array(bins_observed)[~keep].sum())
        lam = float(np.array(bins_expected)[~keep].sum())
        assert poisson_upper_tail(k, lam) > P_FAIL, (point, normal, k, lam)
        if keep.sum() >= 2:
            stat, pvalue = chi_square_counts(np.array(bins_observed)[keep],
                                             np.array(bins_expected)[keep] * (np.array(bins_observed)[keep].sum()
                                                                              / np.array(bins_expected)[keep].sum()))
            assert pvalue > P_FAIL, (point, normal, f"chi-square {stat:.1f} on {keep.sum() - 1} dof, p={pvalue:.2e}")


def test_probabilities_sum_to_at_most_one_and_nothing_is_chosen_where_nothing_can_light(scene):
    # The sum is below one by the mass of the tree's dead ends: an inner node whose bounds admit the receiver
    # but neither of whose children do (a choice that reaches it gives no light sample, as in pbrt's and Cycles'
    # trees). That costs noise, not bias; the chi-square above checks that those choices come as often as the
    # missing mass says. In the 1000-light scene it is 2-8% at the floor's receivers (measured here).
    for point, normal in receivers():
        p = ppm.testing.light_probabilities(scene, point, normal).astype(np.float64)
        assert p.min() >= 0 and p.sum() <= 1 + 1e-4, (point, normal, p.sum())
        lit = any(np.any(ppm.testing.sample_light(scene, int(i), point, normal, 64, seed=1)["irradiance"] > 0)
                  for i in range(scene.light_count))
        if lit:
            assert p.sum() > 0, (point, normal)
        elif p.sum() == 0:  # nothing can light it: the tree chooses nothing rather than a light that gives black
            chosen, _ = ppm.testing.choose_lights(scene, point, normal, 100, seed=2)
            assert np.all(chosen == -1)


def test_an_emitter_has_probability_zero_only_where_it_cannot_light_the_receiver(scene):
    # The tree's bounds are conservative: an emitter it rules out gives zero irradiance to every sample of its
    # shape (otherwise the image would miss that light, however many passes). Many emitters in the 1000-light
    # scene: its check samples a random fifth of them at each receiver.
    rng = np.random.default_rng(5)
    ruled_out = 0
    for point, normal in receivers(count=3):
        p = ppm.testing.light_probabilities(scene, point, normal)
        zero = np.flatnonzero(p == 0)
        if len(zero) > 200:
            zero = rng.choice(zero, size=len(zero) // 5, replace=False)
        for i in zero:
            e = ppm.testing.sample_light(scene, int(i), point, normal, LIGHT_SAMPLES, seed=int(i))["irradiance"]
            assert not np.any(e > 0), (point, normal, int(i), float(e.max()))
        ruled_out += len(zero)
    if scene.light_count > 1:
        assert ruled_out > 0, "no receiver has an emitter ruled out: the check checked nothing"


def test_a_large_emissive_mesh_builds_a_tree_of_logarithmic_depth():
    # 100k emissive triangles (a finely cut emissive plane): a balanced tree is about log2(100k) = 17 levels;
    # an unbalanced build (one triangle split off per level) would be 100k deep.
    n = 224  # 2 n^2 = 100352 triangles
    xs = np.linspace(-2, 2, n + 1)
    gx, gy = np.meshgrid(xs, xs, indexing="ij")
    positions = np.c_[gx.ravel(), gy.ravel(), np.full(gx.size, 3.0)]
    index = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b_, c, d = index[:-1, :-1].ravel(), index[1:, :-1].ravel(), index[1:, 1:].ravel(), index[:-1, 1:].ravel()
    triangles = np.r_[np.c_[a, c, b_], np.c_[a, d, c]]  # facing down, towards the floor
    b = SceneBuilder()
    floor(b)
    b.mesh(positions, triangles, b.material("DIFFUSE", emission=(1.0, 1.0, 1.0)))
    scene = b.build()
    emitters = scene.light_count
    assert emitters == len(triangles)
    assert ppm.testing.light_tree_depth(scene) <= 2 * math.ceil(math.log2(emitters)) + 2, ppm.testing.light_tree_depth(scene)
    # and the tree still prefers the triangles above the receiver to the farthest ones. Their contributions
    # (cosines over squared distance) differ 19x; the tree's bounds give 6.6x, so it asks for more than 2x.
    p = ppm.testing.light_probabilities(scene, (1.9, 1.9, 0.0), (0.0, 0.0, 1.0))
    assert p.sum() == pytest.approx(1.0, abs=1e-3)
    centers = positions[triangles].mean(axis=1)
    near = np.linalg.norm(centers[:, :2] - (1.9, 1.9), axis=1)
    assert p[np.argsort(near)[:100]].mean() > 2 * p[np.argsort(near)[-100:]].mean()


def test_the_light_samples_triple_is_uniform_and_each_choice_keeps_its_points_stratified():
    # A light sample draws its emitter from w and its point from (u, v) of one stratified triple: uniform on the
    # cube (chi-square over 8 x 8 x 8 cells: the estimate stays unbiased), and the samples whose w falls in a
    # slice of width 2^-k (the passes that pick one emitter) spread their (u, v) as evenly as a 2D net: 4096
    # samples, each quarter of w holds 1024 points, exactly 4 in each of 16 x 16 cells (a random choice would
    # leave Poisson counts, variance 4).
    t = ppm.testing.sample_triples(1 << 15, seed=9)
    counts, _ = np.histogramdd(t, bins=(8, 8, 8), range=[(0, 1)] * 3)
    stat, pvalue = chi_square_counts(counts, np.full(counts.shape, len(t) / counts.size))
    assert pvalue > P_FAIL, f"chi-square {stat:.1f}, p = {pvalue:.2e}"
    first = ppm.testing.sample_triples(4096, seed=4)
    for quarter in range(4):
        inside = (first[:, 2] >= quarter / 4) & (first[:, 2] < (quarter + 1) / 4)
        cells, _, _ = np.histogram2d(first[inside, 0], first[inside, 1], bins=16, range=[(0, 1), (0, 1)])
        assert inside.sum() == 1024 and np.all(cells == 4), (quarter, inside.sum(), cells.min(), cells.max())


def test_the_camera_jitter_and_the_first_light_sample_are_one_stratified_point():
    # A pixel's first point gives its camera ray's jitter (x, y) and the light sample where that ray lands
    # (u, v, w): five Sobol dimensions of one shuffled index, so that over the passes the light points are
    # stratified with where in the pixel the receiver was. Uniform in 5D (chi-square over 4^5 cells), and a
    # quarter of the pixel in x holds a 2D net of light points (4096 samples: 1024, exactly 4 in each of
    # 16 x 16 cells of (u, v)); the same for w against (x, y).
    points = ppm.testing.sample_camera_points(1 << 16, seed=2)
    counts, _ = np.histogramdd(points, bins=(4,) * 5, range=[(0, 1)] * 5)
    stat, pvalue = chi_square_counts(counts, np.full(counts.shape, len(points) / counts.size))
    assert pvalue > P_FAIL, f"chi-square {stat:.1f}, p = {pvalue:.2e}"
    first = ppm.testing.sample_camera_points(4096, seed=6)
    for slice_axis, plane in ((0, (2, 3)), (4, (0, 1))):
        for quarter in range(4):
            inside = (first[:, slice_axis] >= quarter / 4) & (first[:, slice_axis] < (quarter + 1) / 4)
            cells, _, _ = np.histogram2d(first[inside, plane[0]], first[inside, plane[1]], bins=16,
                                         range=[(0, 1), (0, 1)])
            assert inside.sum() == 1024 and np.all(cells == 4), (slice_axis, quarter, cells.min(), cells.max())


def test_across_a_soft_spots_rim_the_choice_follows_what_the_spot_brings():
    # A spot with a radius over a floor, and the world. Across the cone's rim, part of the light's disk is
    # masked away: the spot brings a falling share c_spot / (c_spot + c_world) of the light. The noise the
    # choice itself adds to a light sample, relative to the squared mean, is sum c_i^2 / p_i / (sum c_i)^2 - 1
    # (0 when p follows the shares). Weighing the spot by its unmasked bound alone made it 5.6 where the
    # disk is half out; the mask's estimate over the disk (importance()) keeps it at 2.7: below 4.
    b = SceneBuilder()
    b.mesh(*centered_quad((0, 0, 0), (10, 0, 0), (0, 10, 0)), b.material("DIFFUSE"))
    b.light("SPOT", frame_looking((0.0, 0.0, 5.0), (0.0, 0.0, -1.0)), 1000.0, spot_size=math.radians(40),
            spot_blend=0.15, radius=0.25, soft_falloff=True)
    b.world = (0.05, 0.05, 0.05)
    scene = b.build()
    excess = []
    for x in np.linspace(1.5, 2.3, 33):  # the rim lies at 5 tan(20 deg) = 1.82 to 2.07
        p = ppm.testing.light_probabilities(scene, (x, 0.0, 0.0), (0, 0, 1)).astype(np.float64)
        c = np.array([ppm.testing.sample_light(scene, i, (x, 0.0, 0.0), (0, 0, 1), 20000, seed=1)["irradiance"].mean()
                      for i in range(2)])
        if c[0] > 0:
            excess.append(np.sum(c ** 2 / p) / c.sum() ** 2 - 1)
    assert len(excess) > 20 and min(excess) < 0.1, excess  # inside the cone the choice is nearly exact
    assert max(excess) < 4.0, excess
