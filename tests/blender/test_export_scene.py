"""If this fails, the exporter hands the engine a different scene from the one Blender
evaluates: hidden objects rendered, instances or modifiers lost, materials or colours misread."""
import bpy
import numpy as np
import pytest

from conftest import with_export
from adaptive_ppm_addon import engine
from adaptive_ppm_addon.export.color import blackbody_color
from adaptive_ppm_addon.export.material import export_material

CUBE_TRIANGLES = 12


def _export():
    """The ExportedScene of a real (tiny) render of the current scene: the render
    depsgraph, as the engine gets it from Blender."""
    scene = bpy.context.scene
    scene.render.engine = engine.ENGINE_ID
    scene.render.resolution_x = scene.render.resolution_y = 8
    scene.adaptive_ppm.passes, scene.adaptive_ppm.photons_per_pass = 1, 100
    _, exported = with_export(lambda: bpy.ops.render.render(scene=scene.name))
    return exported


@pytest.fixture
def camera_scene(empty_file):
    camera = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    empty_file.collection.objects.link(camera)
    empty_file.camera = camera
    return empty_file


def _cube(name, location=(0, 0, 0), collection=None):
    bpy.ops.mesh.primitive_cube_add(location=location)
    cube = bpy.context.active_object
    cube.name = name
    if collection is not None:
        for owner in list(cube.users_collection):
            owner.objects.unlink(cube)
        collection.objects.link(cube)
    return cube


def test_hidden_objects_are_absent(camera_scene):
    _cube("visible")
    _cube("hidden", (3, 0, 0)).hide_render = True
    exported = _export()
    assert exported.triangle_count == CUBE_TRIANGLES and exported.object_count == 1


def test_collection_instances_each_placed_and_mesh_read_once(camera_scene):
    source = bpy.data.collections.new("source")
    cube = _cube("instanced", collection=source)
    for x in (0.0, 4.0, 8.0):
        empty = bpy.data.objects.new(f"instance {x}", None)
        empty.instance_type = 'COLLECTION'
        empty.instance_collection = source
        empty.location = (x, 2.0, 0.0)
        camera_scene.collection.objects.link(empty)
    exported = _export()
    assert exported.object_count == 3 and exported.triangle_count == 3 * CUBE_TRIANGLES
    centres = exported.scene_arrays["positions"].reshape(3, -1, 3).mean(axis=1)
    assert np.allclose(sorted(centres[:, 0]), [0, 4, 8], atol=1e-5) and np.allclose(centres[:, 1], 2.0)
    assert cube.name not in [o.name for o in camera_scene.collection.objects]


def test_geometry_nodes_instances_are_exported(camera_scene):
    grid = _cube("points")
    modifier = grid.modifiers.new("instances", 'NODES')
    tree = bpy.data.node_groups.new("instance on points", 'GeometryNodeTree')
    tree.interface.new_socket("Geometry", in_out='INPUT', socket_type='NodeSocketGeometry')
    tree.interface.new_socket("Geometry", in_out='OUTPUT', socket_type='NodeSocketGeometry')
    group_in, group_out = tree.nodes.new('NodeGroupInput'), tree.nodes.new('NodeGroupOutput')
    points = tree.nodes.new('GeometryNodeMeshToPoints')
    instance = tree.nodes.new('GeometryNodeInstanceOnPoints')
    small_cube = tree.nodes.new('GeometryNodeMeshCube')
    small_cube.inputs["Size"].default_value = (0.1, 0.1, 0.1)
    tree.links.new(group_in.outputs[0], points.inputs["Mesh"])
    tree.links.new(points.outputs[0], instance.inputs["Points"])
    tree.links.new(small_cube.outputs[0], instance.inputs["Instance"])
    tree.links.new(instance.outputs[0], group_out.inputs[0])
    modifier.node_group = tree
    exported = _export()
    assert exported.object_count == 8, "one small cube on each of the cube's 8 vertices"
    assert exported.triangle_count == 8 * CUBE_TRIANGLES
    extent = np.ptp(exported.scene_arrays["positions"], axis=0)
    assert np.allclose(extent, 2.1, atol=1e-4)


def test_modifiers_are_applied_and_curves_surfaces_metaballs_text_become_meshes(camera_scene):
    cube = _cube("arrayed")
    array = cube.modifiers.new("array", 'ARRAY')
    array.count = 3
    exported = _export()
    assert exported.triangle_count == 3 * CUBE_TRIANGLES
    cube.hide_render = True

    # Each converted once, with its own mesh (Blender lists them also as a mesh instance).
    bpy.ops.curve.primitive_bezier_circle_add(location=(0, 0, 0))
    bpy.context.active_object.data.extrude = 0.1
    bpy.ops.surface.primitive_nurbs_surface_sphere_add(location=(3, 0, 0))
    bpy.ops.object.metaball_add(location=(6, 0, 0))
    bpy.ops.object.text_add(location=(9, 0, 0))
    exported = _export()
    assert exported.object_count == 4
    positions = exported.scene_arrays["positions"]
    assert np.ptp(positions[:, 0]) > 9, "all four objects, from the circle at x = -1 to the text at x > 9"


def _material(name, build):
    material = bpy.data.materials.new(name)
    tree = material.node_tree
    tree.nodes.clear()
    output = tree.nodes.new('ShaderNodeOutputMaterial')
    tree.links.new(build(tree), output.inputs["Surface"])
    return material


def _principled(tree, **inputs):
    node = tree.nodes.new('ShaderNodeBsdfPrincipled')
    for name, value in inputs.items():
        node.inputs[name].default_value = value
    return node.outputs[0]


def _kinds(material):
    return [lobe.kind for lobe in material.lobes]


def test_principled_bsdf_becomes_its_cycles_components(empty_file):
    red = (0.8, 0.1, 0.1, 1.0)
    # Specular IOR Level 0: no specular layer, exactly Lambert.
    lambert = export_material(_material("lambert", lambda t: _principled(t, **{"Base Color": red,
                                                                              "Specular IOR Level": 0.0})))
    assert _kinds(lambert) == ['DIFFUSE'] and np.allclose(lambert.lobes[0].color, red[:3]) and not lambert.notes
    # The default: the dielectric specular (F0 of IOR 1.5 = 0.04) layered over the base.
    default = export_material(_material("default", lambda t: _principled(t, **{"Base Color": red, "IOR": 1.5})))
    assert _kinds(default) == ['SPECULAR', 'DIFFUSE'] and not default.notes
    specular, base = default.lobes
    assert base.layer == 0 and np.allclose(base.color, red[:3])
    assert np.allclose(specular.color, 0.04) and specular.ior == pytest.approx(1.5)
    assert specular.roughness == pytest.approx(0.5)
    # Specular IOR Level scales F0 by 2 level, as an IOR: level 1 doubles F0.
    bright = export_material(_material("bright", lambda t: _principled(t, **{"IOR": 1.5, "Specular IOR Level": 1.0})))
    eta = bright.lobes[0].ior
    assert ((eta - 1) / (eta + 1)) ** 2 == pytest.approx(0.08, rel=1e-5)
    # Metallic weighs the metal and scales everything else by 1 - metallic.
    half = export_material(_material("half metal", lambda t: _principled(t, **{"Base Color": red, "Metallic": 0.25})))
    assert _kinds(half) == ['METAL', 'SPECULAR', 'DIFFUSE'] and not half.notes
    assert [lobe.weight[0] for lobe in half.lobes] == pytest.approx([0.25, 0.75, 0.75])
    # A smooth metal keeps Cycles' F82-tint Fresnel (brighter towards grazing): not a tinted mirror.
    metal = export_material(_material("metal", lambda t: _principled(t, **{"Base Color": red, "Metallic": 1.0,
                                                                          "Roughness": 0.0})))
    assert _kinds(metal) == ['METAL'] and np.allclose(metal.lobes[0].color, red[:3]) and not metal.notes
    glass = export_material(_material("glass", lambda t: _principled(t, **{"Transmission Weight": 1.0,
                                                                          "Roughness": 0.0, "IOR": 1.33})))
    assert _kinds(glass) == ['GLASS'] and glass.lobes[0].ior == pytest.approx(1.33) and not glass.notes
    # Transmission tints by the square root of the base colour (light crosses two surfaces).
    assert np.allclose(glass.lobes[0].color, np.sqrt(0.8))


def test_mix_and_add_shaders_weigh_and_sum_their_lobes(empty_file):
    def mixed(factor):
        def build(tree):
            mix = tree.nodes.new('ShaderNodeMixShader')
            mix.inputs["Fac"].default_value = factor
            diffuse = tree.nodes.new('ShaderNodeBsdfDiffuse')
            tree.links.new(diffuse.outputs[0], mix.inputs[1])
            tree.links.new(_principled(tree, **{"IOR": 1.5}), mix.inputs[2])
            return mix.outputs[0]
        return build
    material = export_material(_material("mixed", mixed(0.3)))
    assert _kinds(material) == ['DIFFUSE', 'SPECULAR', 'DIFFUSE'] and not material.notes
    assert [lobe.weight[0] for lobe in material.lobes] == pytest.approx([0.7, 0.3, 0.3])
    assert material.lobes[2].layer == 1, "the Principled base keeps its own layer after the Mix"
    assert _kinds(export_material(_material("all first", mixed(0.0)))) == ['DIFFUSE']

    def added(tree):
        add = tree.nodes.new('ShaderNodeAddShader')
        tree.links.new(tree.nodes.new('ShaderNodeBsdfDiffuse').outputs[0], add.inputs[0])
        emission = tree.nodes.new('ShaderNodeEmission')
        emission.inputs["Strength"].default_value = 2.0
        tree.links.new(emission.outputs[0], add.inputs[1])
        return add.outputs[0]
    glowing = export_material(_material("glowing", added))
    assert _kinds(glowing) == ['DIFFUSE'] and np.allclose(glowing.emission, 2.0) and not glowing.notes


    def emission(tree):
        node = tree.nodes.new('ShaderNodeEmission')
        node.inputs["Color"].default_value = (1.0, 0.5, 0.25, 1.0)
        node.inputs["Strength"].default_value = 4.0
        return node.outputs[0]
    lamp = export_material(_material("lamp", emission))
    assert np.allclose(lamp.emission, (4.0, 2.0, 1.0)) and not lamp.notes

    def blackbody(tree):
        node = tree.nodes.new('ShaderNodeEmission')
        temperature = tree.nodes.new('ShaderNodeBlackbody')
        temperature.inputs["Temperature"].default_value = 3000.0
        tree.links.new(temperature.outputs[0], node.inputs["Color"])
        return node.outputs[0]
    warm = export_material(_material("warm lamp", blackbody))
    # The node's temperature is what is read (the default is 1500 K); that colour is checked against what
    # Cycles renders in tests/blender/test_color_spaces.py.
    assert np.allclose(warm.emission, blackbody_color(3000.0))


def test_unsupported_nodes_get_one_summary_warning_naming_each_material(camera_scene):
    def textured(tree):
        diffuse = tree.nodes.new('ShaderNodeBsdfDiffuse')
        tree.links.new(tree.nodes.new('ShaderNodeTexSky').outputs["Color"], diffuse.inputs["Color"])
        return diffuse.outputs[0]

    def velvet(tree):
        return tree.nodes.new('ShaderNodeBsdfSheen' if bpy.app.version >= (4, 0, 0)
                              else 'ShaderNodeBsdfVelvet').outputs[0]

    def volume(tree):
        return tree.nodes.new('ShaderNodeVolumePrincipled').outputs[0]

    for index, (name, build) in enumerate((("noisy", textured), ("velvet", velvet), ("smoke", volume))):
        cube = _cube(name, (3 * index, 0, 0))
        cube.data.materials.append(_material(name, build))
    messages = _export().report.messages()
    summaries = [m for m in messages if m.startswith("Adaptive PPM approximated materials")]
    assert len(summaries) == 1, messages
    for name in ("noisy", "velvet", "smoke"):
        assert f"'{name}'" in summaries[0]


def test_blackbody_approximation_matches_blender_light_colour(empty_file):
    light = bpy.data.lights.new("warm", 'POINT')
    light.use_temperature = True
    # Documented bound (export/color.py): 3% per channel from 2000 K up, 6% at 1500 K,
    # where the channel is not near zero.
    for kelvin in (1500, 2000, 3000, 4000, 5500, 6500, 8000, 10000, 12000, 20000):
        light.temperature = kelvin
        exact = np.array(light.temperature_color)
        ours = blackbody_color(kelvin)
        significant = exact > 0.05
        tolerance = 0.06 if kelvin < 2000 else 0.03
        assert np.allclose(ours[significant], exact[significant], rtol=tolerance), (kelvin, ours, exact)


def test_export_of_a_million_triangles(camera_scene):
    # A 708 x 708 grid (2 x 2 m, at z = 0): 709^2 vertices and 2 x 708^2 triangles, every one read and
    # placed, facing +Z; flat shaded it sends no corner normals, smooth shaded every corner's normal is +Z
    # (the grid is flat: exact). How long it takes is not asserted (the machine is shared).
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=708, y_subdivisions=708, size=2)
    for shading in ("flat", "smooth"):
        if shading == "smooth":
            bpy.ops.object.shade_smooth()
        arrays = _export().scene_arrays
        positions, triangles = arrays["positions"], arrays["triangles"]
        assert (len(positions), len(triangles)) == (709 ** 2, 2 * 708 ** 2), shading
        assert np.array_equal(np.unique(triangles), np.arange(709 ** 2)), "every vertex is used"
        assert np.all(positions[:, 2] == 0) and np.all(np.abs(positions[:, :2]) <= 1.0)
        corners = positions[triangles].astype(np.float64)
        area_z = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])[:, 2] / 2
        # float32 corners within 1 m are off by 6e-8 m, 2e-5 of a cell's 2.8 mm side: the area by 1e-4 at most.
        assert np.allclose(area_z, (2 / 708) ** 2 / 2, rtol=1e-3), "each triangle is half a cell, facing +Z"
        if shading == "flat":
            assert arrays.get("corner_normals") is None
        else:
            assert np.array_equal(arrays["corner_normals"], np.broadcast_to(np.float32([0, 0, 1]), (len(triangles), 3, 3)))


@pytest.mark.parametrize("scale", [(1, 1, 1), (-1, 1, 1), (-1, -1, -1)])
def test_mirrored_objects_keep_their_outside(camera_scene, scale):
    # The engine takes a mesh's outside (glass: entering or leaving) from the winding; a
    # negative scale mirrors the winding, so the exporter must flip it back. Every face
    # normal by winding must point away from the cube's centre (exact geometry, no noise).
    cube = _cube("mirrored", location=(1, 2, 3))
    cube.scale = scale
    arrays = _export().scene_arrays
    corners = arrays["positions"][arrays["triangles"]].astype(np.float64)
    winding_normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    outward = corners.mean(axis=1) - np.array([1.0, 2.0, 3.0])
    assert np.all(np.einsum("ij,ij->i", winding_normals, outward) > 0)


def test_glossy_bsdf_is_exported_at_its_roughness(empty_file):
    # Glossy (Multiscatter GGX, Blender's default): exact at any roughness; 0 is the mirror. Other distributions
    # and anisotropy are named in the notes.
    def glossy(roughness, distribution='MULTI_GGX', anisotropy=0.0):
        def build(tree):
            node = tree.nodes.new('ShaderNodeBsdfGlossy')
            node.distribution = distribution
            node.inputs["Roughness"].default_value = roughness
            node.inputs["Color"].default_value = (0.9, 0.5, 0.2, 1.0)
            node.inputs["Anisotropy"].default_value = anisotropy
            return node.outputs[0]
        return build
    rough = export_material(_material("rough", glossy(0.3)))
    assert (_kinds(rough), rough.lobes[0].roughness, rough.notes) == (['GLOSSY'], pytest.approx(0.3), [])
    assert np.allclose(rough.lobes[0].color, (0.9, 0.5, 0.2))
    mirror = export_material(_material("mirror", glossy(0.0)))
    assert (_kinds(mirror), mirror.lobes[0].roughness, mirror.notes) == (['GLOSSY'], 0.0, [])
    beckmann = export_material(_material("beckmann", glossy(0.4, 'BECKMANN')))
    assert _kinds(beckmann) == ['GLOSSY'] and any("BECKMANN" in n for n in beckmann.notes)
    brushed = export_material(_material("brushed", glossy(0.4, anisotropy=0.5)))
    assert any("anisotropic" in n for n in brushed.notes)


def test_principled_metal_is_exported_with_its_tint(empty_file):
    # Metallic 1 is exact at any roughness (F82 tint, F0 = base colour); so is any metallic, mixed as Cycles mixes it.
    def principled(metallic, roughness):
        def build(tree):
            node = tree.nodes.new('ShaderNodeBsdfPrincipled')
            node.inputs["Base Color"].default_value = (0.95, 0.64, 0.54, 1.0)
            node.inputs["Metallic"].default_value = metallic
            node.inputs["Roughness"].default_value = roughness
            node.inputs["Specular Tint"].default_value = (0.5, 0.8, 1.0, 1.0)
            return node.outputs[0]
        return build
    copper = export_material(_material("copper", principled(1.0, 0.3)))
    assert (_kinds(copper), copper.lobes[0].roughness, copper.notes) == (['METAL'], pytest.approx(0.3), [])
    assert np.allclose(copper.lobes[0].tint, (0.5, 0.8, 1.0)) and np.allclose(copper.lobes[0].color, (0.95, 0.64, 0.54))
    partial = export_material(_material("partial", principled(0.7, 0.3)))
    assert _kinds(partial) == ['METAL', 'SPECULAR', 'DIFFUSE'] and not partial.notes


def test_a_normal_map_and_a_bump_are_read_and_a_bevel_is_named_as_ignored(empty_file):
    def with_normal(kind):
        def build(tree):
            principled = tree.nodes.new('ShaderNodeBsdfPrincipled')
            normal = tree.nodes.new(kind)
            tree.links.new(normal.outputs[0], principled.inputs["Normal"])
            return principled.outputs[0]
        return build
    mapped = export_material(_material("mapped", with_normal('ShaderNodeNormalMap')))
    assert mapped.notes == [] and mapped.normal_texture is not None
    assert [n.op for n in mapped.normal_texture.nodes] == ['NORMAL_MAP']
    bumpy = export_material(_material("bumpy", with_normal('ShaderNodeBump')))
    assert bumpy.notes == [] and [n.op for n in bumpy.normal_texture.nodes][-1] == 'BUMP'
    bevelled = export_material(_material("bevelled", with_normal('ShaderNodeBevel')))
    assert bevelled.normal_texture is None
    assert any(note.startswith("Bevel") for note in bevelled.notes), bevelled.notes
    assert bevelled.notes[-1] == "Bevel on Principled BSDF's Normal ignored", bevelled.notes


def test_a_material_without_an_output_renders_black_as_in_cycles(empty_file):
    # A node tree with no Material Output (or no nodes at all) has no surface in Cycles: black, not the
    # viewport colour, and the user is told why.
    material = bpy.data.materials.new("no output")
    if material.node_tree is None:
        material.use_nodes = True
    for node in list(material.node_tree.nodes):
        if node.type == 'OUTPUT_MATERIAL':
            material.node_tree.nodes.remove(node)
    exported = export_material(material)
    assert exported.lobes == [] and exported.emission == (0.0, 0.0, 0.0)
    assert exported.notes == ["no Material Output node: black, as Cycles renders it"], exported.notes
    material.node_tree.nodes.clear()
    assert export_material(material).lobes == []


def test_a_rough_diffuse_is_exported_at_its_roughness(empty_file):
    def rough(tree):
        diffuse = tree.nodes.new('ShaderNodeBsdfDiffuse')
        diffuse.inputs["Roughness"].default_value = 0.7
        return diffuse.outputs[0]

    def principled(tree):
        node = tree.nodes.new('ShaderNodeBsdfPrincipled')
        node.inputs["Diffuse Roughness"].default_value = 0.4
        return node.outputs[0]
    exported = export_material(_material("rough", rough))
    assert [(l.kind, l.roughness) for l in exported.lobes] == [('DIFFUSE', pytest.approx(0.7))]
    assert exported.notes == []
    exported = export_material(_material("principled", principled))
    assert exported.lobes[-1].kind == 'DIFFUSE' and exported.lobes[-1].roughness == pytest.approx(0.4)
    assert exported.notes == []


def _shader_group(name, build, inputs):
    """A shader node group: interface inputs [(name, socket type)], `build(tree, group_input)` returns the
    shader output linked to its Group Output."""
    group = bpy.data.node_groups.new(name, 'ShaderNodeTree')
    for socket_name, socket_type in inputs:
        group.interface.new_socket(name=socket_name, in_out='INPUT', socket_type=socket_type)
    group.interface.new_socket(name="Shader", in_out='OUTPUT', socket_type='NodeSocketShader')
    group_input = group.nodes.new('NodeGroupInput')
    group_output = group.nodes.new('NodeGroupOutput')
    group.links.new(build(group, group_input), group_output.inputs["Shader"])
    return group


def test_node_groups_are_read_through(empty_file):
    # A copper Principled BSDF inside a group whose Base Color and Roughness come from the group node's
    # inputs (one set on the node, one fed by an RGB node outside), itself inside another group: the same
    # lobes as the Principled BSDF on its own, with nothing approximated.
    copper = (0.95, 0.64, 0.54, 1.0)

    def metal(tree, group_input):
        node = tree.nodes.new('ShaderNodeBsdfPrincipled')
        node.inputs["Metallic"].default_value = 1.0
        tree.links.new(group_input.outputs["Color"], node.inputs["Base Color"])
        tree.links.new(group_input.outputs["Roughness"], node.inputs["Roughness"])
        return node.outputs[0]
    inner = _shader_group("metal", metal, [("Color", 'NodeSocketColor'), ("Roughness", 'NodeSocketFloat')])

    def wrapper(tree, group_input):
        node = tree.nodes.new('ShaderNodeGroup')
        node.node_tree = inner
        tree.links.new(group_input.outputs["Color"], node.inputs["Color"])
        node.inputs["Roughness"].default_value = 0.3
        return node.outputs[0]
    outer = _shader_group("wrapper", wrapper, [("Color", 'NodeSocketColor')])

    def grouped(tree):
        node = tree.nodes.new('ShaderNodeGroup')
        node.node_tree = outer
        rgb = tree.nodes.new('ShaderNodeRGB')
        rgb.outputs[0].default_value = copper
        tree.links.new(rgb.outputs[0], node.inputs["Color"])
        return node.outputs[0]
    exported = export_material(_material("grouped", grouped))
    direct = export_material(_material("direct", lambda tree: _principled(tree, **{
        "Base Color": copper, "Metallic": 1.0, "Roughness": 0.3})))
    assert exported.notes == [], exported.notes
    assert exported.lobes == direct.lobes


def test_a_group_converts_its_sockets_types_as_blender_does(empty_file):
    # A float group input feeding a Diffuse's Color is grey; a colour input feeding a Roughness is its
    # luminance (Blender converts on the link, as on any other); a group without a Group Output gives nothing.
    def inside(tree, group_input):
        diffuse = tree.nodes.new('ShaderNodeBsdfDiffuse')
        tree.links.new(group_input.outputs["Grey"], diffuse.inputs["Color"])
        glossy = tree.nodes.new('ShaderNodeBsdfGlossy')
        tree.links.new(group_input.outputs["Tint"], glossy.inputs["Roughness"])
        mix = tree.nodes.new('ShaderNodeMixShader')
        tree.links.new(diffuse.outputs[0], mix.inputs[1])
        tree.links.new(glossy.outputs[0], mix.inputs[2])
        return mix.outputs[0]
    group = _shader_group("converting", inside, [("Grey", 'NodeSocketFloat'), ("Tint", 'NodeSocketColor')])

    def outside(tree):
        node = tree.nodes.new('ShaderNodeGroup')
        node.node_tree = group
        node.inputs["Grey"].default_value = 0.3
        node.inputs["Tint"].default_value = (1.0, 0.0, 0.0, 1.0)
        return node.outputs[0]
    exported = export_material(_material("converting", outside))
    assert exported.notes == [], exported.notes
    diffuse, glossy = exported.lobes
    assert diffuse.color == pytest.approx((0.3, 0.3, 0.3))
    assert glossy.roughness == pytest.approx(0.2126)  # the luminance of red

    empty = bpy.data.node_groups.new("no output", 'ShaderNodeTree')
    empty.interface.new_socket(name="Value", in_out='OUTPUT', socket_type='NodeSocketFloat')

    def strength_from_nothing(tree):
        emission = tree.nodes.new('ShaderNodeEmission')
        node = tree.nodes.new('ShaderNodeGroup')
        node.node_tree = empty
        tree.links.new(node.outputs[0], emission.inputs["Strength"])
        return emission.outputs[0]
    assert export_material(_material("dark", strength_from_nothing)).emission == (0.0, 0.0, 0.0)


def test_every_light_field_the_engine_declares_is_exported_from_blender(camera_scene):
    # The light record's layout is declared once, natively (scene_records.h); the exporter fills it by
    # name. A field added to the engine and not read from Blender, or renamed on one side alone, fails
    # here: each light type fills every field, with the value read from its datablock.
    from adaptive_ppm_addon.export.light import export_light
    from adaptive_ppm_addon.export.report import ExportReport
    import adaptive_ppm_native as native

    fields = set(native.record_dtype("light").names)
    for kind in ('POINT', 'SPOT', 'AREA', 'SUN'):
        light = bpy.data.lights.new(kind.lower(), kind)
        light.energy = 123.0
        exported = export_light(light, np.eye(4), ExportReport())
        assert set(exported.record) == fields, (kind, fields ^ set(exported.record))
        records = native.records("light", [dict(exported.record, kind=getattr(native, kind),
                                                area_shape=getattr(native, exported.record["area_shape"]))])
        assert records[0]["kind"] == getattr(native, kind)
        np.testing.assert_allclose(records[0]["strength"], 123.0 * np.asarray(light.color), rtol=1e-6)
    # A scene's export hands the engine records of the engine's own layout.
    bpy.ops.object.light_add(type='SPOT')
    _cube("lit")
    arrays = _export().scene_arrays
    for table, kind in (("lights", "light"), ("materials", "material"), ("lobes", "lobe"), ("world", "world")):
        assert arrays[table].dtype == native.record_dtype(kind), table
    assert len(arrays["lights"]) == 1 and arrays["lights"][0]["kind"] == native.SPOT


def test_particle_hair_and_motion_blur_are_named(camera_scene):
    # Issue 22: not built yet, so said in the one scene warning rather than dropped without a word.
    cube = _cube("furry")
    cube.modifiers.new("hair", 'PARTICLE_SYSTEM')
    cube.particle_systems[0].settings.type = 'HAIR'
    camera_scene.render.use_motion_blur = True
    exported = _export()
    said = f"particle hair '{cube.particle_systems[0].name}' not rendered"
    assert exported.report.approximated('Object')["furry"] == [said]
    warnings = engine.last_render_stats["export_warnings"]
    assert any(w.startswith("Motion blur is not rendered") for w in warnings), warnings
    assert any(said in w for w in warnings), warnings


def test_a_curves_object_is_named(camera_scene):
    # Blender's hair curves (a Curves object): not built, said in the one scene warning.
    _cube("beside it")
    hair = bpy.data.objects.new("Hair", bpy.data.hair_curves.new("Hair"))
    camera_scene.collection.objects.link(hair)
    exported = _export()
    assert exported.report.approximated('Object')["Hair"] == ["hair curves not rendered"]
