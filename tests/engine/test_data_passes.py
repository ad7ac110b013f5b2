"""If these fail, Blender's data passes (Depth, Position, Normal, Object and Material Index, Mist) and the
Emission and Environment passes do not say what Cycles' passes of the same name say of the first surfaces
a camera ray meets: their definitions are exact, so is this scene.

An orthographic camera 5 m above looks straight down at four bands (x from -1.5 to 1.5 m):
  A  the floor (z = 0) alone;
  B  a grey (0.5) cutout of opacity 0.4 (z = 1) over the floor: below the Alpha Threshold 0.5, so it
     writes Depth and the indices only where Cycles' camera ray would scatter off it, picking its
     diffuse closure (sample weight 0.4 x 0.5) against the transparency (0.6): a quarter of the first
     paths; and no Normal then. Mist counts both surfaces by their shares;
  C  a cutout of opacity 0.7 (z = 1) over nothing: it writes them, 0.3 of the world shows through;
  D  an emitting quad (z = 2) for y > 0, the world for y < 0.
"""
import numpy as np
import pytest

from cutout_scenes import PIXEL, RES, far_from, pixel_centres, view_camera
from ppm_testlib import SceneBuilder, quad, ppm, settings

WORLD = np.array([0.2, 0.3, 0.4])
SCATTER_B = 0.4 * 0.5 / (0.4 * 0.5 + 0.6)  # Cycles' chance of scattering off B's cutout
EMISSION = np.array([2.0, 1.0, 0.5])
MIST = dict(mist_start=1.0, mist_depth=8.0, mist_falloff=1.0)  # linear: mist = (distance - 1) / 8
OBJECT_INDEX = {"floor": 3, "B": 5, "C": 6, "D": 8}
# Cryptomatte ids (any finite floats): per object, its material and its asset (floor and B share one).
CRYPTO = {"floor": (1.5, -2.25, 7.0), "B": (3.0e-5, 11.0, 7.0), "C": (-4.0e8, 0.125, 9.5), "D": (2.0, 3.0, -1.0)}
MATERIAL_INDEX = {"floor": 7, "B": 2, "C": 9, "D": 4}


def _scene(world_camera_visible=True, holdout_floor=False):
    b = SceneBuilder()
    parts = {}  # name -> (material, triangle count)

    def add(name, corner, edges, **material):
        m = b.material("DIFFUSE", **material)
        b.mesh(*quad(corner, *edges), m)
        parts[name] = m

    add("floor", (-3.0, -3.0, 0.0), ((3.0, 0, 0), (0, 6.0, 0)))          # x < 0
    add("B", (-0.75, -3.0, 1.0), ((0.75, 0, 0), (0, 6.0, 0)), color=(0.5, 0.5, 0.5))
    add("C", (0.0, -3.0, 1.0), ((0.75, 0, 0), (0, 6.0, 0)))
    add("D", (0.75, 0.0, 2.0), ((2.25, 0, 0), (0, 3.0, 0)), emission=tuple(EMISSION))
    b.world = tuple(WORLD)
    arrays = b.arrays()
    arrays["materials"]["opacity"][parts["B"]] = 0.4
    arrays["materials"]["holdout"][parts["floor"]] = int(holdout_floor)
    arrays["materials"]["opacity"][parts["C"]] = 0.7
    arrays["materials"]["pass_index"] = [MATERIAL_INDEX[name] for name in parts]
    arrays["materials"]["cryptomatte"] = [CRYPTO[name][1] for name in parts]
    arrays["objects"] = ppm.records("object", [
        dict(pass_index=OBJECT_INDEX[name], cryptomatte_object=CRYPTO[name][0], cryptomatte_asset=CRYPTO[name][2])
        for name in parts])
    arrays["triangle_object"] = np.repeat(np.arange(len(parts), dtype=np.uint32), 2)  # each quad is 2 triangles
    arrays["world"] = ppm.records("world", [dict(color=WORLD, camera_visible=int(world_camera_visible))])
    return ppm.Scene(**arrays)


def _passes(scene, samples=16, **request):
    r = ppm.Renderer(scene, view_camera(), settings(seed=3))
    out = {name: np.full((RES, RES) + shape, np.nan, np.float32)
           for name, shape in (("depth", ()), ("position", (3,)), ("normal", (3,)), ("object_index", ()),
                               ("material_index", ()), ("mist", ()), ("emission", (3,)), ("environment", (3,)))}
    r.data_passes(samples=samples, **{**MIST, **request}, **out)
    return out


def _bands():
    x, y = pixel_centres()
    inside = far_from(lines_x=(-0.75, 0.0, 0.75), lines_y=(0.0,))
    return {"A": inside & (x < -0.75), "B": inside & (x > -0.75) & (x < 0), "C": inside & (x > 0) & (x < 0.75),
            "D": inside & (x > 0.75) & (y > 0), "world": inside & (x > 0.75) & (y < 0)}


def test_depth_position_and_the_indices_are_the_first_surface_at_least_as_opaque_as_the_threshold():
    p = _passes(_scene())
    bands = _bands()
    # (depth, object, material) of the surface that writes.
    expected = {"A": (5.0, "floor"), "C": (4.0, "C"), "D": (3.0, "D")}
    for band, (depth, owner) in expected.items():
        mask = bands[band]
        assert mask.sum() > 10, band
        np.testing.assert_allclose(p["depth"][mask], depth, rtol=1e-5, err_msg=band)
        np.testing.assert_array_equal(p["object_index"][mask], OBJECT_INDEX[owner], err_msg=band)
        np.testing.assert_array_equal(p["material_index"][mask], MATERIAL_INDEX[owner], err_msg=band)
        np.testing.assert_allclose(p["position"][mask][:, 2], 5.0 - depth, atol=1e-5, err_msg=band)
    # B: the cutout (depth 4) in a quarter of the pixels, the floor behind in the others. Binomial over
    # the band's pixels: within 5 standard deviations.
    b = bands["B"]
    on_cutout = p["depth"][b] == np.float32(4.0)
    assert (on_cutout | (p["depth"][b] == np.float32(5.0))).all()
    np.testing.assert_array_equal(p["object_index"][b], np.where(on_cutout, OBJECT_INDEX["B"], OBJECT_INDEX["floor"]))
    p_b = SCATTER_B
    assert abs(on_cutout.mean() - p_b) <= 5 * np.sqrt(p_b * (1 - p_b) / b.sum()), on_cutout.mean()
    world = bands["world"]
    assert (p["depth"][world] == 1e10).all() and (p["object_index"][world] == 0).all()
    assert (p["position"][world] == 0).all()
    # Position is the point the pixel's first path meets: within its pixel.
    x, y = pixel_centres()
    hit = bands["A"] | bands["C"]
    assert np.abs(p["position"][..., 0][hit] - x[hit]).max() <= PIXEL / 2 + 1e-5
    assert np.abs(p["position"][..., 1][hit] - y[hit]).max() <= PIXEL / 2 + 1e-5


def test_normal_is_the_mean_facing_normal_and_zero_on_the_world():
    p = _passes(_scene(), samples=16)
    bands = _bands()
    for band in "ACD":
        np.testing.assert_allclose(p["normal"][bands[band]], [[0, 0, 1]] * bands[band].sum(), atol=1e-6)
    assert (p["normal"][bands["world"]] == 0).all()
    # B: the floor's normal from the paths that pass the cutout; none from those that scatter off it.
    # The band's mean of 16-path means: within 5 standard deviations.
    b = p["normal"][bands["B"]]
    passed = 1 - SCATTER_B
    assert (b[:, :2] == 0).all()
    assert abs(b[:, 2].mean() - passed) <= 5 * np.sqrt(passed * SCATTER_B / 16 / len(b)), b[:, 2].mean()


def test_mist_counts_every_surface_by_the_share_of_the_ray_it_takes():
    p = _passes(_scene())
    bands = _bands()
    mist = lambda distance: np.clip((distance - 1.0) / 8.0, 0, 1)  # noqa: E731
    expected = {
        "A": mist(5),
        "B": 1 - (0.4 * (1 - mist(4)) + 0.6 * (1 - mist(5))),
        "C": 1 - 0.7 * (1 - mist(4)),
        "D": mist(3),
        "world": 1.0,
    }
    for band, value in expected.items():
        np.testing.assert_allclose(p["mist"][bands[band]], value, rtol=1e-5, err_msg=band)
    # Quadratic falloff squares it (Blender's default).
    q = _passes(_scene(), mist_falloff=2.0)
    np.testing.assert_allclose(q["mist"][bands["A"]], mist(5) ** 2, rtol=1e-5)


def test_emission_and_environment_are_what_the_camera_sees_straight_through_transparency():
    p = _passes(_scene())
    bands = _bands()
    np.testing.assert_allclose(p["emission"][bands["D"]], [EMISSION] * bands["D"].sum(), rtol=1e-5)
    for band in ("A", "B", "C", "world"):
        assert (p["emission"][bands[band]] == 0).all(), band
    np.testing.assert_allclose(p["environment"][bands["world"]], [WORLD] * bands["world"].sum(), rtol=1e-5)
    np.testing.assert_allclose(p["environment"][bands["C"]], [0.3 * WORLD] * bands["C"].sum(), rtol=1e-5)
    for band in "ABD":
        assert (p["environment"][bands[band]] == 0).all(), band
    # A world hidden from the camera: nothing in Environment (as Cycles).
    hidden = _passes(_scene(world_camera_visible=False))
    assert (hidden["environment"] == 0).all()


def test_cryptomatte_ranks_each_pixels_ids_by_the_share_of_the_ray_they_take():
    r = ppm.Renderer(_scene(), view_camera(), settings(seed=3))
    levels = 3
    layers = [np.full((RES, RES, 2 * levels), np.nan, np.float32) for _ in range(3)]
    r.data_passes(cryptomatte_levels=levels, cryptomatte_object=layers[0], cryptomatte_material=layers[1],
                  cryptomatte_asset=layers[2])
    bands = _bands()
    # Per band: (owner, coverage) most first. B: the floor takes 0.6 of the ray, the cutout 0.4; C: its
    # cutout 0.7, the world (no id) the rest.
    expected = {"A": [("floor", 1.0)], "B": [("floor", 0.6), ("B", 0.4)], "C": [("C", 0.7)], "D": [("D", 1.0)],
                "world": []}
    for layer, ids in enumerate(layers):
        for band, ranks in expected.items():
            if layer == 2 and band == "B":
                ranks = [("floor", 1.0)]  # floor and B share their asset: one id, both shares
            want = np.zeros(2 * levels, np.float32)
            for k, (owner, coverage) in enumerate(ranks):
                want[2 * k:2 * k + 2] = CRYPTO[owner][layer], coverage
            np.testing.assert_allclose(ids[bands[band]], [want] * bands[band].sum(), rtol=1e-5,
                                       err_msg=f"layer {layer}, band {band}")


def test_a_holdout_ends_the_camera_ray_before_any_pass_is_written():
    # As in Cycles: the held-out floor is no surface to the passes (band A sees nothing, as the world
    # with no Environment), and behind B's cutout only the cutout counts.
    p = _passes(_scene(holdout_floor=True))
    a = _bands()["A"]
    assert (p["depth"][a] == 1e10).all() and (p["object_index"][a] == 0).all()
    assert (p["mist"][a] == 1).all() and (p["normal"][a] == 0).all() and (p["environment"][a] == 0).all()


def test_a_pass_asked_for_alone_is_written_and_bad_arrays_are_refused():
    r = ppm.Renderer(_scene(), view_camera(), settings())
    depth = np.full((RES, RES), np.nan, np.float32)
    r.data_passes(depth=depth, samples=16)
    assert np.isfinite(depth).all()
    # Alone, Depth traces the first path only: the same values as beside the passes that average 16.
    with_mist = np.full((RES, RES), np.nan, np.float32)
    r.data_passes(depth=with_mist, mist=np.zeros((RES, RES), np.float32), samples=16)
    np.testing.assert_array_equal(depth, with_mist)
    with pytest.raises(ValueError, match="normal"):
        r.data_passes(normal=np.zeros((RES, RES), np.float32))
    with pytest.raises(ValueError, match="samples"):
        r.data_passes(depth=depth, samples=0)


def test_the_object_table_is_checked():
    b = SceneBuilder()
    b.mesh(*quad((0, 0, 0), (1, 0, 0), (0, 1, 0)), b.material())
    arrays = b.arrays()
    arrays["objects"] = ppm.records("object", [dict(pass_index=1)])
    with pytest.raises(ValueError, match="triangle_object"):
        ppm.Scene(**arrays, triangle_object=np.array([0, 1], np.uint32))
