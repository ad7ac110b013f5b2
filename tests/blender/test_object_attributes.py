"""If these fail, an Attribute node of the Object, Instancer or View Layer type reads another value than Cycles
does: a row of emitting planes, each with its own custom properties, renders each plane's colour as Cycles
renders it in the same process (emission only: both are exact up to float rounding at the planes' centres)."""
import bpy
import numpy as np
import pytest

from conftest import ENGINE_ID, render_exr, rgba, with_export
from measure.cycles import configure_reference_cycles
from measure.program_scenes import link, node, output_only_material
from test_shader_programs import camera_above

WIDTH, HEIGHT = 14 * 16, 16  # a plane per 16 x 16 pixels
TOLERANCE = 1e-4  # float rounding of an emission read straight through


def attribute_material(name, kind, attribute, output):
    """An Emission whose colour is the Attribute node's `output` (Color; Fac and Alpha as the first two
    components)."""
    material, tree, out = output_only_material(name)
    emission = node(tree, 'ShaderNodeEmission')
    link(tree, emission.outputs[0], out.inputs["Surface"])
    reader = node(tree, 'ShaderNodeAttribute', attribute_type=kind, attribute_name=attribute)
    if output == "Color":
        link(tree, reader.outputs["Color"], emission.inputs["Color"])
    else:
        combine = node(tree, 'ShaderNodeCombineXYZ')
        link(tree, reader.outputs["Fac"], combine.inputs[0])
        link(tree, reader.outputs["Alpha"], combine.inputs[1])
        link(tree, combine.outputs[0], emission.inputs["Color"])
    return material


def plane_row(count):
    """`count` planes side by side along x, 1 m each, seen from above by an orthographic camera; no world."""
    scene = bpy.context.scene
    scene.render.engine = ENGINE_ID
    scene.render.resolution_x, scene.render.resolution_y = WIDTH, HEIGHT
    scene.render.resolution_percentage = 100
    scene.world = None
    planes = []
    for i in range(count):
        bpy.ops.mesh.primitive_plane_add(size=1.0, location=(i - (count - 1) / 2, 0.0, 0.0))
        planes.append(bpy.context.object)
    camera_above(scene, 14.0)
    return scene, planes


def centres(image, count):
    """RGB at the centre of each plane (the row is 14 planes wide, the planes centred in it)."""
    first = (14 - count) // 2
    return np.array([image[HEIGHT // 2, (first + i) * 16 + 8, :3] for i in range(count)], dtype=np.float64)


def render_both(scene, tmp_path, count):
    settings = scene.adaptive_ppm
    settings.passes, settings.photons_per_pass, settings.threads, settings.max_bounces = 2, 1000, 0, 0
    ours, exported = with_export(lambda: rgba(render_exr(scene, tmp_path / "ppm.exr")))
    engine_id = scene.render.engine
    try:
        configure_reference_cycles(scene, 4, seed=0, bounces=0)
        cycles = rgba(render_exr(scene, tmp_path / "cycles.exr"))
    finally:
        scene.render.engine = engine_id
    return centres(ours, count), centres(cycles, count), exported


# Per plane, the custom properties it is given: (on the object, on its mesh).
OBJECT_CASES = [
    ({"tint": 0.3}, {}),                      # a float
    ({"tint": 2}, {}),                        # an integer
    ({"tint": True}, {}),                     # a boolean
    ({"tint": (0.2, 0.5, 0.9)}, {}),          # three floats
    ({"tint": (0.1, 0.7)}, {}),               # two
    ({"tint": (0.9, 0.4, 0.1, 0.5)}, {}),     # four
    ({}, {"tint": (0.3, 0.6, 0.2)}),          # on the mesh only
    ({"tint": 0.25}, {"tint": 0.75}),         # the object's first
    ({}, {}),                                 # none: 0, alpha too
    ({"tint": "red"}, {}),                    # a string is no attribute: 0
    ({"tint": "12"}, {}),                     # not even one of digits
    ({"tint": [0.6]}, {}),                    # one number in an array: red
    ({"tint": "none"}, {"tint": 0.4}),        # the object's property is no value: the mesh's
]


@pytest.mark.parametrize("output", ["Color", "Fac and Alpha"])
def test_object_attributes_read_as_in_cycles(empty_file, tmp_path, output):
    scene, planes = plane_row(len(OBJECT_CASES))
    material = attribute_material("tint", 'OBJECT', "tint", output)
    for plane, (own, mesh) in zip(planes, OBJECT_CASES):
        plane.data = plane.data.copy()  # a mesh of its own, for its own properties
        plane.data.materials.append(material)
        for key, value in own.items():
            plane[key] = value
        for key, value in mesh.items():
            plane.data[key] = value
    ours, cycles, exported = render_both(scene, tmp_path, len(planes))
    assert not any("Attribute" in m for m in exported.report.messages()), exported.report.messages()
    assert np.ptp(cycles) > 0.5, "the planes' values differ"
    np.testing.assert_allclose(ours, cycles, atol=TOLERANCE, rtol=TOLERANCE)


def test_a_built_in_path_and_a_custom_property_over_it(empty_file, tmp_path):
    """'color' is the object's viewport colour (an RNA path) unless a custom property of that name is there;
    'location' is a path too, and 'data.vertices' a path to no number (0); a custom 'location' that is no
    number hides the path."""
    scene, planes = plane_row(5)
    for plane, name in zip(planes, ("color", "color", "data.vertices", "location", "location")):  # x = -2 ... 2
        plane.data.materials.append(attribute_material(f"{name} reader", 'OBJECT', name, "Color"))
        plane.color = (0.8, 0.2, 0.4, 1.0)
    planes[1]["color"] = (0.1, 0.9, 0.3)
    planes[4]["location"] = "over there"
    ours, cycles, _ = render_both(scene, tmp_path, 5)
    assert np.ptp(cycles) > 0.5
    np.testing.assert_allclose(ours, cycles, atol=TOLERANCE, rtol=TOLERANCE)


def test_view_layer_attributes_come_from_the_view_layer_the_scene_then_the_world(empty_file, tmp_path):
    scene, planes = plane_row(4)
    scene.world = bpy.data.worlds.new("black")
    scene.world.color = (0.0, 0.0, 0.0)
    scene.view_layers[0]["shine"] = (0.7, 0.1, 0.1)
    scene["shine"] = 0.3  # the view layer's first
    scene["glow"] = (0.2, 0.4, 0.6)
    scene.world["glow"] = 0.9  # the scene's first
    scene.world["haze"] = 0.5
    for plane, name in zip(planes, ("shine", "glow", "haze", "nothing")):
        plane.data.materials.append(attribute_material(f"{name} reader", 'VIEW_LAYER', name, "Color"))
    ours, cycles, _ = render_both(scene, tmp_path, 4)
    assert np.ptp(cycles) > 0.3
    np.testing.assert_allclose(ours, cycles, atol=TOLERANCE, rtol=TOLERANCE)


def test_instancer_attributes_come_from_the_instancing_object(empty_file, tmp_path):
    """A collection instanced by two empties: an Instancer attribute reads each empty's value (and the
    object's own where the empty has none); an Object attribute reads the instanced object's."""
    scene, _ = plane_row(0)
    source = bpy.data.collections.new("source")
    bpy.ops.mesh.primitive_plane_add(size=1.0)
    plane = bpy.context.object
    for collection in plane.users_collection:
        collection.objects.unlink(plane)
    source.objects.link(plane)
    plane["tint"] = (0.1, 0.2, 0.3)
    material, tree, out = output_only_material("instancer reader")
    emission = node(tree, 'ShaderNodeEmission')
    link(tree, emission.outputs[0], out.inputs["Surface"])
    instancer = node(tree, 'ShaderNodeAttribute', attribute_type='INSTANCER', attribute_name="tint")
    own = node(tree, 'ShaderNodeAttribute', attribute_type='OBJECT', attribute_name="tint")
    add = node(tree, 'ShaderNodeVectorMath', operation='MULTIPLY_ADD')
    add.inputs[1].default_value = (0.5, 0.5, 0.5)
    link(tree, own.outputs["Vector"], add.inputs[0])
    link(tree, instancer.outputs["Vector"], add.inputs[2])
    link(tree, add.outputs[0], emission.inputs["Color"])
    plane.data.materials.append(material)
    values = [(0.9, 0.5, 0.1), None, 0.6]
    for i, value in enumerate(values):
        empty = bpy.data.objects.new(f"instancer {i}", None)
        empty.instance_type = 'COLLECTION'
        empty.instance_collection = source
        empty.location = (i - 1.0, 0.0, 0.0)
        if value is not None:
            empty["tint"] = value
        scene.collection.objects.link(empty)
    ours, cycles, _ = render_both(scene, tmp_path, 3)
    assert np.ptp(cycles) > 0.3
    np.testing.assert_allclose(ours, cycles, atol=TOLERANCE, rtol=TOLERANCE)


def test_past_the_engines_slots_an_attribute_reads_0_and_is_named(empty_file, tmp_path):
    """Nine names where the engine keeps OBJECT_ATTRIBUTES (8) slots: the last in order reads 0, and the export
    says which; the others still read as in Cycles."""
    from adaptive_ppm_addon.native_module import import_native
    slots = import_native().OBJECT_ATTRIBUTES
    scene, planes = plane_row(slots + 1)
    names = [f"tint{i}" for i in range(slots + 1)]  # sorted as listed: the last is past the slots
    for plane, name in zip(planes, names):
        plane.data.materials.append(attribute_material(f"{name} reader", 'OBJECT', name, "Color"))
        plane[name] = (0.2, 0.6, 0.9)
    ours, cycles, exported = render_both(scene, tmp_path, len(planes))
    said = [m for m in exported.report.messages() if "object attributes read" in m]
    assert len(said) == 1 and f"'{names[-1]}' (Object)" in said[0], exported.report.messages()
    np.testing.assert_allclose(ours[:-1], cycles[:-1], atol=TOLERANCE, rtol=TOLERANCE)
    assert np.all(ours[-1] == 0) and np.all(cycles[-1] > 0.1)
