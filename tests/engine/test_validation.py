"""If these fail, a bad input crashes, renders garbage, or raises an error that does not say which array and element is wrong."""
import math
import re

import numpy as np
import pytest

from ppm_testlib import SceneBuilder, camera, centered_quad, frame_looking, ppm, translation


def valid_arrays():
    """A valid scene: 8 quads (32 vertices, 16 triangles), 3 materials, 3 lights and a world."""
    b = SceneBuilder()
    m0 = b.material("DIFFUSE", color=(0.7, 0.7, 0.7))
    m1 = b.material("MIRROR", color=(0.9, 0.9, 0.9))
    m2 = b.material("GLASS", color=(1, 1, 1), ior=1.5, emission=(0.0, 0.0, 0.0))
    for i in range(5):
        b.mesh(*centered_quad((i * 2.5, 0, 0), (1, 0, 0), (0, 1, 0)), [m0, m1, m2, m0, m0][i])
    for i in range(3):
        b.mesh(*centered_quad((i * 2.5, 3, 1), (1, 0, 0), (0, 0, 1)), m0)
    b.light("AREA", frame_looking((0, 0, 3), (0, 0, -1)), 100.0, area_shape="RECTANGLE", area_size=(1, 0.5))
    b.light("POINT", translation((1, 1, 2)), 50.0)
    b.light("SPOT", frame_looking((2, 0, 3), (0, 0, -1)), 80.0, spot_size=math.radians(40), spot_blend=0.2)
    b.world = (0.1, 0.1, 0.1)
    a = b.arrays()
    m = len(a["triangles"])
    a["corner_normals"] = np.tile(np.array([0, 0, 1], np.float32), (m, 3, 1))
    return a


def test_valid_scene_builds():
    a = valid_arrays()
    assert len(a["positions"]) == 32 and len(a["triangles"]) == 16
    s = ppm.Scene(**a)
    assert s.triangle_count == 16 and s.dropped_triangles == 0
    assert s.light_count == 4  # three lights and the world


def set_item(name, index, value):
    def mutate(a):
        arr = a[name].copy()
        arr[index] = value
        a[name] = arr
    return mutate


def set_field(table, index, field, value, element=None):
    """Sets record `index` of a record table's `field` (or one element of it) to value."""
    def mutate(a):
        records = a[table].copy()
        if element is None:
            records[index][field] = value
        else:
            records[index][field][element] = value
        a[table] = records
    return mutate


def replace(name, value):
    def mutate(a):
        a[name] = value(a[name]) if callable(value) else value
    return mutate


def both(*fns):
    def mutate(a):
        for f in fns:
            f(a)
    return mutate


# case id: (mutation, name the message must contain, first bad index the message must contain)
NAN, INF = float("nan"), float("inf")
SCENE_CASES = {
    "positions NaN": (both(set_item("positions", (13, 1), NAN), set_item("positions", (17, 0), NAN)), "positions", 13),
    "positions inf": (set_item("positions", (6, 2), INF), "positions", 6),
    "positions -inf": (set_item("positions", (29, 0), -INF), "positions", 29),
    "triangle index out of range": (both(set_item("triangles", (11, 2), 32), set_item("triangles", (14, 0), 99)),
                                    "triangles", 11),
    "triangle_material out of range": (set_item("triangle_material", 9, 3), "triangle_material", 9),
    "corner_normals NaN": (set_item("corner_normals", (7, 1, 2), NAN), "corner_normals", 7),
    "material color NaN, then emission": (both(set_field("materials", 1, "color", NAN, 0),
                                               set_field("materials", 2, "color", NAN, 1)), "materials.color", 1),
    "material emission inf": (set_field("materials", 2, "emission", INF, 1), "materials.emission", 2),
    "material ior NaN": (set_field("materials", 1, "ior", NAN), "materials.ior", 1),
    "material ior zero": (set_field("materials", 2, "ior", 0.0), "materials.ior", 2),
    "material kind unknown": (set_field("materials", 2, "kind", 99), "materials.kind", 2),
    "light strength negative": (set_field("lights", 1, "strength", -5.0, 2), "lights.strength", 1),
    "light strength NaN": (set_field("lights", 2, "strength", NAN, 0), "lights.strength", 2),
    "light matrix NaN": (set_field("lights", 1, "matrix", NAN, (0, 3)), "lights.matrix", 1),
    "light kind unknown": (set_field("lights", 2, "kind", 42), "lights.kind", 2),
    "light spot_size NaN": (set_field("lights", 2, "spot_size", NAN), "lights.spot_size", 2),
    "light spot_blend inf": (set_field("lights", 2, "spot_blend", INF), "lights.spot_blend", 2),
    "light area_size inf": (set_field("lights", 0, "area_size", INF, 1), "lights.area_size", 0),
    "light radius negative": (set_field("lights", 1, "radius", -0.5), "lights.radius", 1),
    "light area_shape unknown": (set_field("lights", 0, "area_shape", 17), "lights.area_shape", 0),
    "light normalize not a flag": (set_field("lights", 1, "normalize", 2), "lights.normalize", 1),
    "light sun_angle NaN": (set_field("lights", 1, "sun_angle", NAN), "lights.sun_angle", 1),
    "light sun_angle negative": (set_field("lights", 2, "sun_angle", -0.1), "lights.sun_angle", 2),
    "world color NaN": (set_field("world", 0, "color", NAN, 1), "world.color", 0),
    "world color negative": (set_field("world", 0, "color", -1.0, 2), "world.color", 0),
}

SHAPE_CASES = {
    "positions (n, 2)": (replace("positions", lambda x: x[:, :2].copy()), "positions"),
    "triangles (m, 4)": (replace("triangles", lambda x: np.c_[x, x[:, :1]]), "triangles"),
    "triangle_material too short": (replace("triangle_material", lambda x: x[:-1].copy()), "triangle_material"),
    "corner_normals (m, 3)": (replace("corner_normals", lambda x: x[:, 0].copy()), "corner_normals"),
    "materials as a plain array": (replace("materials", np.zeros((3, 3), np.float32)), "materials"),
    "lights with an unknown field": (replace("lights", [dict(kind=0, strenght=(1, 1, 1))]), "strenght"),
    "lights structured with an unknown field": (
        replace("lights", np.zeros(2, dtype=[("kind", "<i4"), ("power", "<f4")])), "power"),
    "lights of two dimensions": (replace("lights", lambda x: np.stack([x, x])), "lights"),
    "two worlds": (replace("world", lambda x: np.r_[x, x]), "world"),
}


def test_every_record_field_is_checked_by_its_rule():
    # For each field that the native module declares, a value its rule forbids (a float that is not
    # finite, then one below its bound; an int outside its range or table) in the last record of its
    # table is a ValueError naming "<table>.<field>" and that index.
    a = valid_arrays()
    a.update(textures=ppm.records("texture", [{}, {}]), images=ppm.records("image", [dict(width=2, height=1)]),
             image_pixels=np.zeros((2, 3), np.float32),
             lobes=ppm.records("lobe", [dict(material=m, kind=ppm.LOBE_DIFFUSE) for m in range(3)]))
    ppm.Scene(**a)
    tables = {kind: kind + "s" for kind in ("material", "lobe", "light", "texture", "image")}
    tables["world"] = "world"
    checked = 0
    for kind, table in tables.items():
        for name, type_, shape, rule, _ in ppm.record_fields(kind):
            bad = [NAN] if type_ == "float32" else []
            if type_ == "float32" and rule in ("non-negative", "positive"):
                bad.append(-1.0)
            if type_ == "int32" and " to " in rule:
                bad.append(int(rule.split(" to ")[1]) + 1)
            if type_ == "int32" and rule.startswith("row index"):
                bad.append(-2 if rule.endswith("-1") else 10 ** 6)
            for value in bad:
                broken = dict(a)
                index = len(a[table]) - 1
                element = (0,) * len(shape) if shape else None
                set_field(table, index, name, value, element)(broken)
                with pytest.raises(ValueError) as err:
                    ppm.Scene(**broken)
                message_names(err, f"{table}.{name}", index)
                checked += 1
    assert checked >= 40


def test_every_camera_field_is_checked_by_its_rule():
    # The camera record likewise: each field's forbidden value is a ValueError naming "camera.<field>".
    checked = 0
    for name, type_, shape, rule, _ in ppm.record_fields("camera"):
        bad = [NAN] if type_ == "float32" else []
        if type_ == "float32" and rule in ("non-negative", "positive"):
            bad.append(-1.0)
        if type_ == "int32" and " to " in rule:
            bad.append(int(rule.split(" to ")[1]) + 1)
        for value in bad:
            fields = dict(matrix_world=np.eye(4), resolution=(8, 8))
            array = np.array(fields.get(name, ppm.records("camera", count=1)[0][name]), dtype=np.float64)
            array.reshape(-1)[0] = value
            fields[name] = array
            with pytest.raises(ValueError) as err:
                ppm.Camera(**fields)
            message_names(err, f"camera.{name}", 0)
            checked += 1
    assert checked >= 15


def test_records_name_their_fields_and_keep_native_defaults():
    lights = ppm.records("light", [dict(kind=ppm.SPOT, strength=(1, 2, 3))], )
    assert lights.dtype == ppm.record_dtype("light")
    assert lights[0]["kind"] == ppm.SPOT and lights[0]["normalize"] == 1
    np.testing.assert_array_equal(lights[0]["matrix"], np.eye(4))
    with pytest.raises(ValueError, match="lights: row 0 has no field 'colour'"):
        ppm.records("light", [dict(colour=(1, 1, 1))])
    with pytest.raises(ValueError, match="no record kind"):
        ppm.records("lamp")
    # An int field takes whole numbers in the int32 range; a row is a dict of fields.
    with pytest.raises(ValueError, match=r"lights.kind: index 0: expected whole numbers"):
        ppm.records("light", [dict(kind=1.7)])
    with pytest.raises(ValueError, match=r"lights.area_shape: index 0: .* out of the int32 range"):
        ppm.records("light", [dict(area_shape=2 ** 40)])
    with pytest.raises(ValueError, match="lights: row 0 is not a dict"):
        ppm.records("light", [(0, 1)])


def test_a_lobe_must_name_its_material():
    # The lobe record's material defaults to none (-1): a lobe left without one is an error, not
    # silently the first material's.
    a = valid_arrays()
    a["lobes"] = ppm.records("lobe", [dict(kind=ppm.LOBE_DIFFUSE)])
    with pytest.raises(ValueError) as err:
        ppm.Scene(**a)
    message_names(err, "lobes.material", 0)


def message_names(err, name, index=None):
    msg = str(err.value)
    assert name in msg, f"message {msg!r} does not name {name}"
    if index is not None:
        assert re.search(rf"(?<![\d.]){index}(?![\d.])", msg), f"message {msg!r} does not name index {index}"


@pytest.mark.parametrize("case", list(SCENE_CASES))
def test_bad_scene_value(case):
    # Each bad value is a ValueError naming the array and the first bad element (the later bad one,
    # where there are two, must not be the one reported first).
    mutate, name, index = SCENE_CASES[case]
    a = valid_arrays()
    mutate(a)
    with pytest.raises(ValueError) as err:
        ppm.Scene(**a)
    message_names(err, name, index)


@pytest.mark.parametrize("case", list(SHAPE_CASES))
def test_bad_scene_shape(case):
    mutate, name = SHAPE_CASES[case]
    a = valid_arrays()
    mutate(a)
    with pytest.raises(ValueError) as err:
        ppm.Scene(**a)
    message_names(err, name)


def test_zero_area_triangles_are_not_fatal():
    a = valid_arrays()
    a["triangles"] = a["triangles"].copy()
    a["triangles"][3] = [5, 5, 6]
    s = ppm.Scene(**a)
    assert s.dropped_triangles == 1 and s.triangle_count == 15


CAM = frame_looking((0, 0, 5), (0, 0, -1))
CAMERA_CASES = {
    "zero width": (dict(resolution=(0, 16)), "resolution"),
    "zero height": (dict(resolution=(16, 0)), "resolution"),
    "matrix NaN": (dict(matrix=np.where(np.eye(4) == 1, np.nan, CAM)), "matrix_world"),
    "lens zero": (dict(lens=0.0), "lens"),
    "sensor negative": (dict(sensor_width=-36.0), "sensor_width"),
    "projection unknown": (dict(projection="FISHEYE"), "projection"),
    "sensor_fit unknown": (dict(sensor_fit="DIAGONAL"), "sensor_fit"),
    "clip planes reversed": (dict(clip_start=10.0, clip_end=1.0), "clip"),
    "crop empty": (dict(crop=(8, 8, 8, 12)), "crop"),
    "crop outside": (dict(crop=(0, 0, 17, 16)), "crop"),
    "pixel aspect zero": (dict(pixel_aspect=(0.0, 1.0)), "pixel_aspect"),
    "aperture NaN": (dict(aperture_radius=float("nan")), "aperture_radius"),
}


@pytest.mark.parametrize("case", list(CAMERA_CASES))
def test_bad_camera(case):
    kw, name = CAMERA_CASES[case]
    kw = dict(kw)
    matrix = kw.pop("matrix", CAM)
    res = kw.pop("resolution", (16, 16))
    with pytest.raises(ValueError) as err:
        camera(matrix, res, **kw)
    message_names(err, name)


SETTINGS_CASES = {  # keywords, names of which the message must contain one
    "alpha_mode unknown": (dict(alpha_mode="SOMETIMES"), ("alpha_mode",)),
    "kernel unknown": (dict(kernel="BOX"), ("kernel",)),
    "gradient_scale unknown": (dict(gradient_scale="FURLONGS"), ("gradient_scale",)),
    "direct_light unknown": (dict(direct_light="BOTH"), ("direct_light",)),
    "alpha_min zero": (dict(alpha_min=0.0), ("alpha_min",)),
    "alpha_max one": (dict(alpha_max=1.0), ("alpha_max",)),
    "alpha_min above alpha_max": (dict(alpha_min=0.8, alpha_max=0.2), ("alpha_min", "alpha_max")),
    "fixed alpha zero": (dict(alpha_mode="FIXED", alpha=0.0), ("alpha",)),
    "fixed alpha one": (dict(alpha_mode="FIXED", alpha=1.0), ("alpha",)),
    "beta NaN": (dict(beta=float("nan")), ("beta",)),
    "gradient_sigmas negative": (dict(gradient_sigmas=-1.0), ("gradient_sigmas",)),
    "gradient_sigmas infinite": (dict(gradient_sigmas=float("inf")), ("gradient_sigmas",)),
    "photons_per_pass zero": (dict(photons_per_pass=0), ("photons_per_pass",)),
    "initial_radius negative": (dict(initial_radius=-1.0), ("initial_radius",)),
    "initial_radius NaN": (dict(initial_radius=float("nan")), ("initial_radius",)),
    "initial_radius_pixels zero": (dict(initial_radius_pixels=0.0), ("initial_radius_pixels",)),
    "max_bounces negative": (dict(max_bounces=-1), ("max_bounces",)),
    "threads negative": (dict(threads=-2), ("threads",)),
}


@pytest.mark.parametrize("case", list(SETTINGS_CASES))
def test_bad_settings(case):
    # A bad setting is a ValueError naming it, raised when the settings are made or at the latest when
    # the renderer is made: never a render that starts.
    kw, names = SETTINGS_CASES[case]
    scene = ppm.Scene(**valid_arrays())
    cam = camera(CAM, (8, 8))
    with pytest.raises(ValueError) as err:
        ppm.Renderer(scene, cam, ppm.Settings(**kw))
    assert any(n in str(err.value) for n in names), f"message {str(err.value)!r} names none of {names}"


def test_unknown_setting_is_rejected():
    # A misspelt keyword must not be silently ignored.
    with pytest.raises((TypeError, ValueError, AttributeError)):
        ppm.Settings(photons_per_passs=1000)
