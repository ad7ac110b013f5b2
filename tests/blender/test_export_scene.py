"""If this fails, the exporter hands the engine a different scene from the one Blender
evaluates: hidden objects rendered, instances or modifiers lost, materials or colours misread."""
import bpy
import numpy as np
import pytest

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
    engine.keep_last_export = True
    try:
        bpy.ops.render.render(scene=scene.name)
        exported = engine.last_export
    finally:
        engine.keep_last_export = False
        engine.last_export = None
    assert exported is not None, engine.last_render_stats.get("error")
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


def test_materials_map_to_the_nearest_engine_material(empty_file):
    red = (0.8, 0.1, 0.1, 1.0)
    cases = {
        "lambert principled": (lambda t: _principled(t, **{"Base Color": red, "Specular IOR Level": 0.0}),
                               'DIFFUSE', red[:3], False),
        "default principled": (lambda t: _principled(t, **{"Base Color": red}), 'DIFFUSE', red[:3], True),
        # A smooth metal keeps Cycles' F82-tint Fresnel (brighter towards grazing): not a tinted mirror.
        "metal": (lambda t: _principled(t, **{"Base Color": red, "Metallic": 1.0, "Roughness": 0.0}),
                  'METAL', red[:3], False),
        "principled glass": (lambda t: _principled(t, **{"Transmission Weight": 1.0, "Roughness": 0.0, "IOR": 1.33}),
                             'GLASS', (0.8, 0.8, 0.8), False),
    }
    for name, (build, kind, color, approximated) in cases.items():
        result = export_material(_material(name, build))
        assert result.kind == kind, name
        assert np.allclose(result.color, color, atol=1e-6), name
        assert bool(result.notes) == approximated, (name, result.notes)
    glass = export_material(_material("principled glass 2", cases["principled glass"][0]))
    assert glass.ior == pytest.approx(1.33)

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
    assert np.allclose(warm.emission, blackbody_color(3000.0))


def test_unsupported_nodes_get_one_summary_warning_naming_each_material(camera_scene):
    def textured(tree):
        diffuse = tree.nodes.new('ShaderNodeBsdfDiffuse')
        tree.links.new(tree.nodes.new('ShaderNodeTexNoise').outputs["Color"], diffuse.inputs["Color"])
        return diffuse.outputs[0]

    def mixed(tree):
        mix = tree.nodes.new('ShaderNodeMixShader')
        mix.inputs["Fac"].default_value = 0.3
        tree.links.new(tree.nodes.new('ShaderNodeBsdfDiffuse').outputs[0], mix.inputs[1])
        tree.links.new(tree.nodes.new('ShaderNodeBsdfGlossy').outputs[0], mix.inputs[2])
        return mix.outputs[0]

    def volume(tree):
        return tree.nodes.new('ShaderNodeVolumePrincipled').outputs[0]

    for index, (name, build) in enumerate((("noisy", textured), ("mixed", mixed), ("smoke", volume))):
        cube = _cube(name, (3 * index, 0, 0))
        cube.data.materials.append(_material(name, build))
    messages = _export().report.messages()
    summaries = [m for m in messages if m.startswith("Adaptive PPM approximated materials")]
    assert len(summaries) == 1, messages
    for name in ("noisy", "mixed", "smoke"):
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
    """Measured, not timed against a limit here (the machine is shared): prints the figure."""
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=708, y_subdivisions=708, size=2)
    grid = bpy.context.active_object
    figures = {}
    for shading in ("flat", "smooth"):
        if shading == "smooth":
            bpy.ops.object.shade_smooth()
        _export()  # Blender evaluates (and caches) normals on first use
        exported = _export()
        figures[shading] = exported.seconds
        assert exported.triangle_count >= 1_000_000
    assert ("corner_normals" in exported.scene_arrays)
    print(f"export of {exported.triangle_count:,} triangles: flat {figures['flat']:.3f} s, "
          f"smooth {figures['smooth']:.3f} s")
    assert grid.name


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
    assert (rough.kind, rough.roughness, rough.notes) == ('GLOSSY', pytest.approx(0.3), [])
    assert np.allclose(rough.color, (0.9, 0.5, 0.2))
    mirror = export_material(_material("mirror", glossy(0.0)))
    assert (mirror.kind, mirror.notes) == ('MIRROR', [])
    beckmann = export_material(_material("beckmann", glossy(0.4, 'BECKMANN')))
    assert beckmann.kind == 'GLOSSY' and any("BECKMANN" in n for n in beckmann.notes)
    brushed = export_material(_material("brushed", glossy(0.4, anisotropy=0.5)))
    assert any("anisotropic" in n for n in brushed.notes)


def test_principled_metal_is_exported_with_its_tint(empty_file):
    # Metallic 1 is exact at any roughness (F82 tint, F0 = base colour); metallic between 0.5 and 1 is noted.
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
    assert (copper.kind, copper.roughness, copper.notes) == ('METAL', pytest.approx(0.3), [])
    assert np.allclose(copper.specular_tint, (0.5, 0.8, 1.0)) and np.allclose(copper.color, (0.95, 0.64, 0.54))
    partial = export_material(_material("partial", principled(0.7, 0.3)))
    assert partial.kind == 'METAL' and any("metallic 0.70" in n for n in partial.notes)
