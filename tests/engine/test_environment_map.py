"""If these fail, an Environment Texture world is read in the wrong place of its image (not as
Cycles projects a direction), its sampler does not follow the density it reports, its light
samples and BSDF samples disagree, or its photons do not carry the map's power into the scene."""
import math

import numpy as np
import pytest

from ppm_testlib import SceneBuilder, camera, chi_square_counts, frame_looking, ppm, quad, run

P_FAIL = 1e-6  # as test_sampling_chi_square: a correct sampler fails by chance far less often


def world_scene(image, interpolation="CLOSEST", projection=0, vector_transform=None, strength=1.0,
                color=(0.8, 0.8, 0.8)):
    """A 2 x 2 diffuse square at z = 0 facing +Z (the bounding sphere: centre 0, radius sqrt 2)
    under a world of `image` ((h, w, 3), row 0 at the bottom)."""
    h, w = image.shape[:2]
    b = SceneBuilder()
    m = b.material("DIFFUSE", color=color)
    b.mesh(*quad((-1, -1, 0), (2, 0, 0), (0, 2, 0)), m)
    world = dict(texture=0, projection=projection)
    if vector_transform is not None:
        world["vector_transform"] = vector_transform
    return b.build(
        image_pixels=np.ascontiguousarray(image, np.float32).reshape(-1, 3),
        images=[dict(width=w, height=h, srgb=0)],
        textures=[dict(image=0, interpolation=getattr(ppm, interpolation), extension=ppm.REPEAT,
                       scale=(strength,) * 3)],
        world=ppm.records("world", [world]))


def texel_directions(h, w):
    """The direction of each texel centre of an equirectangular image as Cycles reads it:
    u = 0.5 - atan2(y, x) / 2 pi, v = 1 - theta / pi (theta from +Z)."""
    v, u = (np.arange(h) + 0.5) / h, (np.arange(w) + 0.5) / w
    theta = (1 - v)[:, None] * math.pi
    phi = (0.5 - u)[None, :] * 2 * math.pi
    d = np.stack(np.broadcast_arrays(np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)), -1)
    return d.reshape(-1, 3).astype(np.float32)


def texel_solid_angles(h, w):
    """(h, w) solid angle of each texel of an equirectangular image (row 0 at the bottom)."""
    theta_edges = (1 - np.arange(h + 1) / h) * math.pi  # row i spans theta_edges[i + 1] .. theta_edges[i]
    band = np.cos(theta_edges[1:]) - np.cos(theta_edges[:-1])
    return np.repeat((2 * math.pi / w * band)[:, None], w, axis=1)


SKY = np.random.default_rng(7).uniform(0.05, 0.4, (8, 16, 3)).astype(np.float32)
SKY[6, 3] = (400.0, 380.0, 300.0)  # a sun: a third of the map's power in 1/128 of its texels
SKY[:2] *= 0.1                      # a dark ground


def test_each_texel_is_read_where_cycles_projects_its_direction():
    scene = world_scene(SKY)
    got = ppm.testing.world_radiance(scene, texel_directions(*SKY.shape[:2]))
    np.testing.assert_allclose(got, SKY.reshape(-1, 3), rtol=1e-6)
    # The landmarks: +Z is the top row, +X the middle column, +Y a quarter from the left.
    # (Exactly at the pole v = 1, which Repeat wraps to the bottom row, in Cycles as here.)
    top = ppm.testing.world_radiance(scene, np.array([[1e-3, 0, 1]], np.float32))[0]
    np.testing.assert_allclose(top, SKY[-1, 8], rtol=1e-6)
    x, y = ppm.testing.world_radiance(scene, np.array([[1, 0, 0.1], [0, 1, 0.1]], np.float32))
    np.testing.assert_allclose(x, SKY[4, 8], rtol=1e-6)
    np.testing.assert_allclose(y, SKY[4, 4], rtol=1e-6)


def test_the_vector_transform_turns_the_world():
    # Mapping rotating the Vector by +90 degrees about Z: the direction +X reads what +Y read before.
    rotation = [[0, -1, 0, 0], [1, 0, 0, 0], [0, 0, 1, 0]]
    turned = world_scene(SKY, vector_transform=rotation)
    plain = world_scene(SKY)
    d = np.array([[1, 0, 0.3]], np.float32)
    np.testing.assert_allclose(ppm.testing.world_radiance(turned, d),
                               ppm.testing.world_radiance(plain, np.array([[0, 1, 0.3]], np.float32)), rtol=1e-6)


def test_mirror_ball_reads_the_ball_as_cycles_does():
    # Cycles' mirror ball is seen from -Y: the direction back towards the viewer (-Y) is the ball's
    # centre, straight up its top edge's middle, +Y (behind the ball) its rim.
    ball = np.zeros((4, 4, 3), np.float32)
    ball[1:3, 1:3] = (1, 0, 0)   # the centre
    ball[3, 1:3] = (0, 1, 0)     # the top middle
    scene = world_scene(ball, projection=1)
    centre, up = ppm.testing.world_radiance(scene, np.array([[0, -1, 0], [0, 0.2, 1]], np.float32))
    np.testing.assert_allclose(centre, (1, 0, 0))
    np.testing.assert_allclose(up, (0, 1, 0))


def test_strength_scales_the_world():
    d = texel_directions(*SKY.shape[:2])
    np.testing.assert_allclose(ppm.testing.world_radiance(world_scene(SKY, strength=2.5), d),
                               2.5 * SKY.reshape(-1, 3), rtol=1e-6)


# ---------------------------------------------------------------- the sampler

def cell_grid(rows, columns):
    """Centre directions (rows * columns, 3) and solid angles of the sampler's cells: rows over the
    polar angle from +Z, columns over the azimuth from +X."""
    cos_edges = np.cos(np.arange(rows + 1) / rows * math.pi)
    cos_mid = 0.5 * (cos_edges[:-1] + cos_edges[1:])
    phi = (np.arange(columns) + 0.5) / columns * 2 * math.pi
    sin_mid = np.sqrt(1 - cos_mid ** 2)
    d = np.stack(np.broadcast_arrays(sin_mid[:, None] * np.cos(phi), sin_mid[:, None] * np.sin(phi),
                                     cos_mid[:, None]), -1).reshape(-1, 3)
    omega = np.repeat(((cos_edges[:-1] - cos_edges[1:]) * 2 * math.pi / columns)[:, None], columns, 1)
    return d.astype(np.float32), omega.ravel()


@pytest.mark.parametrize("interpolation", ["CLOSEST", "LINEAR"])
def test_the_sampler_follows_the_density_it_reports(interpolation):
    scene = world_scene(SKY, interpolation=interpolation)
    rows, columns = ppm.testing.world_map_cells(scene)
    centres, omega = cell_grid(rows, columns)
    pdf = ppm.testing.world_map_pdf(scene, centres).astype(np.float64)
    assert (pdf > 0).all(), "a direction the world lights from has no density"
    np.testing.assert_allclose((pdf * omega).sum(), 1.0, rtol=1e-4)

    n = 400_000
    drawn = ppm.testing.world_map_sample(scene, n, seed=11)
    d = drawn["direction"].astype(np.float64)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-5)
    reported = ppm.testing.world_map_pdf(scene, drawn["direction"])
    # sample() reports the density of its own cell; a direction rounded onto a border may read the next.
    assert np.mean(np.isclose(drawn["pdf"], reported, rtol=1e-5)) > 0.999
    # Counts in 2 x 2 blocks of cells (rows, columns even) against n times the blocks' probability.
    i = np.clip((np.arccos(np.clip(d[:, 2], -1, 1)) / math.pi * rows).astype(int), 0, rows - 1)
    j = np.clip((np.mod(np.arctan2(d[:, 1], d[:, 0]), 2 * math.pi) / (2 * math.pi) * columns).astype(int),
                0, columns - 1)
    counts = np.zeros((rows // 2, columns // 2))
    np.add.at(counts, (i // 2, j // 2), 1)
    p = (pdf * omega).reshape(rows // 2, 2, columns // 2, 2).sum(axis=(1, 3))
    expected = n * p
    # Blocks expected to hold fewer than 5 (the floor's, under the dark ground) are pooled into one bin.
    small = expected < 5
    counts_pooled = np.append(counts[~small], counts[small].sum())
    expected_pooled = np.append(expected[~small], expected[small].sum())
    if expected_pooled[-1] < 5:
        counts_pooled, expected_pooled = counts_pooled[:-1], expected_pooled[:-1]
        counts_pooled[-1] += counts[small].sum()
        expected_pooled[-1] += expected[small].sum()
    _, p_value = chi_square_counts(counts_pooled, expected_pooled)
    assert p_value > P_FAIL


UNIFORM_SHARE = 0.001  # environment_map.cpp: the share of directions drawn uniformly over the sphere


def test_every_direction_keeps_a_density_beside_a_blinding_sun():
    # A sun 10^5 times brighter than the map's texels elsewhere, and black texels: the float tables leave
    # the faintest cells no interval, but the uniform share keeps every direction's density, so photons
    # (sampled by the map alone) still come from everywhere the world shines.
    blinding = SKY.copy()
    blinding[6, 3] *= 1e5
    blinding[0, :8] = 0.0
    scene = world_scene(blinding)
    rows, columns = ppm.testing.world_map_cells(scene)
    centres, omega = cell_grid(rows, columns)
    pdf = ppm.testing.world_map_pdf(scene, centres).astype(np.float64)
    assert pdf.min() >= UNIFORM_SHARE / (4 * math.pi) * (1 - 1e-5)
    np.testing.assert_allclose((pdf * omega).sum(), 1.0, rtol=1e-4)


def sun_map(width):
    """(width / 2, width, 3): a sky of 0.3 with a sun 1.5 degrees in radius at 35 degrees of elevation,
    radiance 4600 (an irradiance of about 10 facing it)."""
    height = width // 2
    elevation = ((np.arange(height) + 0.5) / height - 0.5) * math.pi
    azimuth = (0.5 - (np.arange(width) + 0.5) / width) * 2 * math.pi
    e, a = np.meshgrid(elevation, azimuth, indexing="ij")
    cos_angle = np.sin(e) * math.sin(math.radians(35)) + np.cos(e) * math.cos(math.radians(35)) * np.cos(a - 1.0)
    image = np.full((height, width, 3), 0.3, np.float32)
    image[cos_angle > math.cos(math.radians(1.5))] = 4600.0
    return image


@pytest.mark.parametrize("width", [512, 2048])
def test_light_samples_of_a_sun_have_no_fireflies_at_any_map_width(width):
    # From 2048 texels across a cell is a texel or more, and a Linear read reaches half a texel beyond
    # it: a cell beside the sun weighted by its own centre alone sent samples thousands of times their
    # mean. Every sample of an unoccluded receiver facing up must stay within a few times the mean.
    scene = world_scene(sun_map(width), interpolation="LINEAR")
    irradiance = ppm.testing.sample_light(scene, 0, (0, 0, 0), (0, 0, 1), 50_000, seed=2)["irradiance"] @ [
        0.2126, 0.7152, 0.0722]
    assert irradiance.max() < 20 * irradiance.mean(), irradiance.max() / irradiance.mean()


# ---------------------------------------------------------------- light, BSDF and photon sampling

ONE_TEXEL = np.zeros((8, 16, 3), np.float32)
ONE_TEXEL[5, 6] = (50.0, 40.0, 30.0)


def one_texel_irradiance():
    """Irradiance at a receiver facing +Z from ONE_TEXEL (Closest): L times the texel's projected
    solid angle, the integral of cos theta over the texel."""
    h, w = ONE_TEXEL.shape[:2]
    theta_top, theta_bottom = (1 - 6 / h) * math.pi, (1 - 5 / h) * math.pi
    projected = (2 * math.pi / w) * 0.5 * (math.sin(theta_bottom) ** 2 - math.sin(theta_top) ** 2)
    return ONE_TEXEL[5, 6].astype(np.float64) * projected


def test_light_samples_and_bsdf_samples_see_the_same_bright_texel():
    scene = world_scene(ONE_TEXEL)
    expected = one_texel_irradiance()
    n = 200_000
    # Light samples of the world emitter (the only one: index 0).
    ls = ppm.testing.sample_light(scene, 0, (0, 0, 0), (0, 0, 1), n, seed=5)
    light = ls["irradiance"].astype(np.float64)
    # BSDF samples: cosine-weighted directions, each bringing pi L.
    d = ppm.testing.sample_cosine_hemisphere(n, seed=6)
    bsdf = math.pi * ppm.testing.world_radiance(scene, d.astype(np.float32)).astype(np.float64)
    for name, values in (("light", light), ("bsdf", bsdf)):
        mean, error = values.mean(axis=0), values.std(axis=0) / math.sqrt(n)
        assert np.all(np.abs(mean - expected) < 5 * error + 1e-9), (name, mean, expected, error)
    # The light samples find the texel every time it is above the horizon: far less noise.
    assert light.std(axis=0)[0] < 0.2 * bsdf.std(axis=0)[0]


@pytest.mark.parametrize("direct_light", ["SAMPLED", "PHOTONS"])
def test_a_diffuse_square_under_one_bright_texel(direct_light):
    # The render: the square's radiance is albedo / pi times the texel's irradiance, by sampled direct
    # light (light and BSDF samples combined) and by photons alike. (The square is alone: nothing
    # shadows it and no light comes back to it.)
    # The seen square's middle (within 0.75 of its centre, where 0.25 disks stay on it) is a uniform
    # field: photons' kernel adds no bias there. Four seeds: their spread is the tolerance.
    albedo = 0.5
    scene = world_scene(ONE_TEXEL, color=(albedo,) * 3)
    cam = camera(frame_looking((0, 0, 3), (0, 0, -1), up_hint=(0, 1, 0)), (16, 16),
                 projection="ORTHOGRAPHIC", ortho_scale=1.0)
    means = np.array([run(scene, cam, passes=24, photons_per_pass=100_000, direct_light=direct_light,
                          initial_radius=0.25, seed=seed)[0][..., :3].reshape(-1, 3).mean(axis=0) for seed in range(4)])
    expected = albedo / math.pi * one_texel_irradiance()
    error = means.std(axis=0, ddof=1) / math.sqrt(len(means))
    assert np.all(np.abs(means.mean(axis=0) - expected) <= 5 * error + 1e-5 * expected), (means, expected, error)
    assert np.all(5 * error < 0.05 * expected), "the seeds' spread is too large to test anything"


def test_world_photons_carry_the_maps_power_through_the_scenes_disk():
    # Flux into the bounding sphere of radius R: pi R^2 times the integral of L over directions.
    scene = world_scene(SKY)
    radius = math.sqrt(2.0)
    expected = math.pi * radius ** 2 * (SKY.astype(np.float64) * texel_solid_angles(*SKY.shape[:2])[..., None]).sum(
        axis=(0, 1))
    n = 400_000
    photons = ppm.testing.sample_photons(scene, n, seed=3)
    power = photons["power"].astype(np.float64)
    mean, error = power.mean(axis=0), power.std(axis=0) / math.sqrt(n)
    assert np.all(np.abs(mean - expected) < 5 * error), (mean, expected, error)
    # Each photon's power is its direction's radiance over the density: about the mean (no fireflies
    # from the sun), within the floor's and the cells' spread.
    assert power[:, 1].max() < 50 * mean[1]
    # They leave from outside the scene's sphere, heading into it.
    o, d = photons["origin"].astype(np.float64), photons["direction"].astype(np.float64)
    assert (np.linalg.norm(o, axis=1) > radius).all()
    assert (np.einsum("ij,ij->i", o, d) < 0).all()
