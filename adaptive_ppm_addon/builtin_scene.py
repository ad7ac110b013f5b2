"""Building a bpy scene from a SceneSpec of adaptive_ppm_native.scenes.

The built-in Cornell box (Figure 1 of the paper) is defined once, as data, in
adaptive_ppm_native.scenes; this module makes the identical Blender scene
(meshes, node materials, lights, camera, world) so that it renders through the
real export path, and so Cycles can render the same scene for comparisons.
"""
import bpy
import numpy as np
from mathutils import Matrix


def _matrix(array):
    return Matrix([list(map(float, row)) for row in np.asarray(array, dtype=np.float64)])


def _node_material(spec):
    """A Blender material whose surface is exactly the spec's engine material."""
    material = bpy.data.materials.new(spec.name)
    if bpy.app.version < (5, 0, 0):
        material.use_nodes = True  # always on (and deprecated) from Blender 5.0
    tree = material.node_tree
    tree.nodes.clear()
    output = tree.nodes.new('ShaderNodeOutputMaterial')
    color = tuple(spec.color) + (1.0,)
    if spec.kind == 'DIFFUSE':
        bsdf = tree.nodes.new('ShaderNodeBsdfDiffuse')
        bsdf.inputs["Roughness"].default_value = 0.0
    elif spec.kind == 'MIRROR':
        bsdf = tree.nodes.new('ShaderNodeBsdfGlossy')
        bsdf.inputs["Roughness"].default_value = 0.0
    else:
        bsdf = tree.nodes.new('ShaderNodeBsdfGlass')
        bsdf.inputs["Roughness"].default_value = 0.0
        bsdf.inputs["IOR"].default_value = spec.ior
    bsdf.inputs["Color"].default_value = color
    surface = bsdf.outputs[0]
    if any(e > 0 for e in spec.emission):
        strength = max(spec.emission)
        emission = tree.nodes.new('ShaderNodeEmission')
        emission.inputs["Color"].default_value = tuple(e / strength for e in spec.emission) + (1.0,)
        emission.inputs["Strength"].default_value = strength
        add = tree.nodes.new('ShaderNodeAddShader')
        tree.links.new(surface, add.inputs[0])
        tree.links.new(emission.outputs[0], add.inputs[1])
        surface = add.outputs[0]
    tree.links.new(surface, output.inputs["Surface"])
    material.diffuse_color = color  # viewport colour
    return material


def _mesh_object(spec, material, collection):
    mesh = bpy.data.meshes.new(spec.name)
    mesh.from_pydata(spec.positions.astype(np.float64).tolist(), [], spec.triangles.tolist())
    mesh.update()
    if spec.normals is not None:
        mesh.polygons.foreach_set("use_smooth", np.ones(len(mesh.polygons), dtype=bool))
        if hasattr(mesh, "use_auto_smooth"):  # Blender < 4.1 needs it for custom normals
            mesh.use_auto_smooth = True
        mesh.normals_split_custom_set_from_vertices(spec.normals.astype(np.float64).tolist())
    mesh.materials.append(material)
    obj = bpy.data.objects.new(spec.name, mesh)
    collection.objects.link(obj)
    return obj


def _light_object(spec, collection):
    light = bpy.data.lights.new(spec.name, spec.kind)
    light.color = tuple(spec.color)
    light.energy = spec.energy
    if hasattr(light, "normalize"):
        light.normalize = spec.normalize
    if spec.kind in ('POINT', 'SPOT'):
        light.shadow_soft_size = spec.radius
    if spec.kind == 'SPOT':
        light.spot_size = spec.spot_size
        light.spot_blend = spec.spot_blend
    if spec.kind == 'AREA':
        light.shape = spec.shape
        light.size = spec.size
        light.size_y = spec.size_y
    obj = bpy.data.objects.new(spec.name, light)
    obj.matrix_world = _matrix(spec.matrix)
    collection.objects.link(obj)
    return obj


def _camera_object(spec, collection):
    camera = bpy.data.cameras.new("camera")
    camera.lens = spec.lens
    camera.sensor_width = spec.sensor_width
    camera.sensor_height = spec.sensor_height
    camera.sensor_fit = spec.sensor_fit
    camera.clip_start = spec.clip_start
    camera.clip_end = spec.clip_end
    obj = bpy.data.objects.new("camera", camera)
    obj.matrix_world = _matrix(spec.matrix_world)
    collection.objects.link(obj)
    return obj


def build_scene(spec, scene=None):
    """Fill `scene` (a new scene named after the spec by default) with the spec's content.
    Returns the scene, its render engine set to Adaptive PPM."""
    if scene is None:
        scene = bpy.data.scenes.new(spec.name)
    collection = scene.collection
    materials = [_node_material(m) for m in spec.materials]
    for object_spec in spec.objects:
        _mesh_object(object_spec, materials[object_spec.material], collection)
    for light_spec in spec.lights:
        _light_object(light_spec, collection)
    scene.camera = _camera_object(spec.camera, collection)

    world = bpy.data.worlds.new(spec.name + "_world")
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    background = next(n for n in world.node_tree.nodes if n.type == 'BACKGROUND')
    background.inputs["Color"].default_value = tuple(spec.world_color) + (1.0,)
    background.inputs["Strength"].default_value = 1.0
    scene.world = world
    scene.render.engine = 'ADAPTIVE_PPM'
    return scene


def cornell_box_scene(scene=None):
    """The built-in scene: the paper's Figure 1 Cornell box with a glass sphere."""
    from .native_module import import_native
    import_native()
    from adaptive_ppm_native import scenes
    return build_scene(scenes.cornell_box(), scene)
