"""Scenes for shader-node programs (issue 21) that the tests and `measure.shader_programs` share: the
node helpers, a sunlit cube and sphere over a floor (also issue 22's visibility scene), and the
materials whose colour, roughness or Mix factor is a program."""
import math

import bpy

from adaptive_ppm_addon.engine_id import ENGINE_ID
from .user_scenes import diffuse_material


def sun_and_camera(scene, sun_degrees, camera_location, camera_pitch_degrees, sun_energy=3.0):
    """A sun of angle 0 turned by sun_degrees (x, y, z Euler), and a perspective camera at
    camera_location pitched down from the horizon by its x rotation."""
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", 'SUN'))
    sun.data.energy, sun.data.angle = sun_energy, 0.0
    sun.rotation_euler = tuple(math.radians(d) for d in sun_degrees)
    scene.collection.objects.link(sun)
    camera = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    camera.location = camera_location
    camera.rotation_euler = (math.radians(camera_pitch_degrees), 0.0, 0.0)
    scene.collection.objects.link(camera)
    scene.camera = camera


def cube_and_sphere_scene(size=96):
    """A red cube and a glossy sphere floating over a grey floor (no contact, where photons' kernels
    leak light), a sun from the side and a dim world; the floor's edges are out of view. The sphere is
    rough (0.3): a mirror's caustic of the sun lights the floor by 2-8% in the engine, which Cycles'
    paths cannot find (a delta light seen in a delta mirror)."""
    scene = bpy.context.scene
    scene.render.engine = ENGINE_ID
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    world = bpy.data.worlds.new("dim")
    world.color = (0.05, 0.05, 0.05)
    scene.world = world
    bpy.ops.mesh.primitive_plane_add(size=7.0)
    diffuse_material(bpy.context.object)
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(-0.7, 0.0, 1.0))
    bpy.context.object.name = "Cube"
    diffuse_material(bpy.context.object, (0.8, 0.1, 0.1, 1.0))
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.5, location=(0.8, 0.3, 0.9), segments=48, ring_count=24)
    bpy.ops.object.shade_smooth()
    sphere = bpy.context.object
    diffuse_material(sphere)
    tree = sphere.data.materials[0].node_tree
    glossy = tree.nodes.new("ShaderNodeBsdfGlossy")
    glossy.inputs["Roughness"].default_value = 0.3
    tree.links.new(glossy.outputs[0], tree.nodes["Material Output"].inputs["Surface"])
    sun_and_camera(scene, (0.0, -45.0, 20.0), (0.0, -2.6, 4.6), 30.0)
    return scene


# -- node helpers -------------------------------------------------------------------------------------

def output_only_material(name):
    """A new material whose node tree holds its Material Output alone: (material, tree, output)."""
    material = bpy.data.materials.new(name)
    if material.node_tree is None:
        material.use_nodes = True
    tree = material.node_tree
    for n in list(tree.nodes):
        if n.type != 'OUTPUT_MATERIAL':
            tree.nodes.remove(n)
    return material, tree, next(n for n in tree.nodes if n.type == 'OUTPUT_MATERIAL')


def node(tree, kind, **settings):
    n = tree.nodes.new(kind)
    for name, value in settings.items():
        setattr(n, name, value)
    return n


def socket(n, identifier):
    """An input by identifier, enabled or not (bpy's inputs[name] finds only the available ones)."""
    return next(s for s in n.inputs if s.identifier == identifier)


def generated(tree):
    return node(tree, 'ShaderNodeTexCoord').outputs["Generated"]


def link(tree, out, socket):
    tree.links.new(out, socket)


# -- materials whose lobes read a program -------------------------------------------------------------

def checker_fac(tree, scale=4.0):
    checker = node(tree, 'ShaderNodeTexChecker')
    checker.inputs["Scale"].default_value = scale
    return checker.outputs["Fac"]


def ramped_base_colour(tree, surface):
    """Principled Base Color from a Color Ramp of a Checker's factor."""
    principled = node(tree, 'ShaderNodeBsdfPrincipled')
    ramp = node(tree, 'ShaderNodeValToRGB')
    ramp.color_ramp.elements[0].color = (0.7, 0.15, 0.1, 1.0)
    ramp.color_ramp.elements[1].color = (0.1, 0.5, 0.7, 1.0)
    link(tree, checker_fac(tree), ramp.inputs["Fac"])
    link(tree, ramp.outputs["Color"], principled.inputs["Base Color"])
    link(tree, principled.outputs[0], surface)


def noise_fac(tree, scale=3.0):
    noise = node(tree, 'ShaderNodeTexNoise')
    noise.inputs["Scale"].default_value = scale
    noise.inputs["Detail"].default_value = 3.0
    return noise.outputs["Fac"]


def ramped_noise_base_colour(tree, surface):
    """Principled Base Color from a Color Ramp (constant steps) of a Noise Texture's factor."""
    principled = node(tree, 'ShaderNodeBsdfPrincipled')
    ramp = node(tree, 'ShaderNodeValToRGB')
    ramp.color_ramp.interpolation = 'CONSTANT'
    ramp.color_ramp.elements[0].color = (0.6, 0.4, 0.1, 1.0)
    ramp.color_ramp.elements[1].position = 0.5
    ramp.color_ramp.elements[1].color = (0.1, 0.3, 0.1, 1.0)
    link(tree, noise_fac(tree), ramp.inputs["Fac"])
    link(tree, ramp.outputs["Color"], principled.inputs["Base Color"])
    link(tree, principled.outputs[0], surface)


def roughness_from_noise(tree, surface):
    """A Principled BSDF, metallic, whose roughness is a Noise Texture's factor."""
    principled = node(tree, 'ShaderNodeBsdfPrincipled')
    principled.inputs["Metallic"].default_value = 1.0
    principled.inputs["Base Color"].default_value = (0.9, 0.6, 0.4, 1.0)
    link(tree, noise_fac(tree, 2.0), principled.inputs["Roughness"])
    link(tree, principled.outputs[0], surface)


def roughness_from_checker(tree, surface):
    """A Glossy BSDF whose roughness is a Map Range of a Checker's factor (0.15 and 0.6)."""
    glossy = node(tree, 'ShaderNodeBsdfGlossy')
    glossy.inputs["Color"].default_value = (0.8, 0.7, 0.5, 1.0)
    map_range = node(tree, 'ShaderNodeMapRange')
    link(tree, checker_fac(tree), socket(map_range, "Value"))
    socket(map_range, "To Min").default_value, socket(map_range, "To Max").default_value = 0.15, 0.6
    link(tree, map_range.outputs[0], glossy.inputs["Roughness"])
    link(tree, glossy.outputs[0], surface)


def voronoi_distance(tree, scale=3.0):
    voronoi = node(tree, 'ShaderNodeTexVoronoi')
    voronoi.inputs["Scale"].default_value = scale
    return voronoi.outputs["Distance"]


def ramped_voronoi_base_colour(tree, surface):
    """Principled Base Color from a Color Ramp of a Voronoi Texture's F1 distance (cells lit from their
    centre out)."""
    principled = node(tree, 'ShaderNodeBsdfPrincipled')
    ramp = node(tree, 'ShaderNodeValToRGB')
    ramp.color_ramp.elements[0].color = (0.8, 0.7, 0.2, 1.0)
    ramp.color_ramp.elements[1].position = 0.7
    ramp.color_ramp.elements[1].color = (0.15, 0.1, 0.4, 1.0)
    link(tree, voronoi_distance(tree), ramp.inputs["Fac"])
    link(tree, ramp.outputs["Color"], principled.inputs["Base Color"])
    link(tree, principled.outputs[0], surface)


def roughness_from_voronoi(tree, surface):
    """A Glossy BSDF whose roughness is a Voronoi Texture's F1 distance through a Color Ramp (0.1 to 0.7)."""
    glossy = node(tree, 'ShaderNodeBsdfGlossy')
    glossy.inputs["Color"].default_value = (0.7, 0.8, 0.9, 1.0)
    ramp = node(tree, 'ShaderNodeValToRGB')
    ramp.color_ramp.elements[0].color = (0.1, 0.1, 0.1, 1.0)
    ramp.color_ramp.elements[1].color = (0.7, 0.7, 0.7, 1.0)
    link(tree, voronoi_distance(tree, 2.0), ramp.inputs["Fac"])
    link(tree, ramp.outputs["Color"], glossy.inputs["Roughness"])
    link(tree, glossy.outputs[0], surface)


def noise_bumped_diffuse(tree, surface):
    """A Diffuse BSDF whose Normal is a Bump (Distance 0.1) of a Noise Texture's factor."""
    diffuse = node(tree, 'ShaderNodeBsdfDiffuse')
    diffuse.inputs["Color"].default_value = (0.75, 0.7, 0.6, 1.0)
    bump = node(tree, 'ShaderNodeBump')
    bump.inputs["Distance"].default_value = 0.1
    link(tree, noise_fac(tree, 4.0), bump.inputs["Height"])
    link(tree, bump.outputs["Normal"], diffuse.inputs["Normal"])
    link(tree, diffuse.outputs[0], surface)


def noise_displaced_diffuse(tree, surface):
    """A Diffuse BSDF on a Material Output whose Displacement is a Displacement node (Scale 0.1, midlevel
    0.5) of a Noise Texture's factor: by the default method, Bump Only, the same bump as the Bump above."""
    diffuse = node(tree, 'ShaderNodeBsdfDiffuse')
    diffuse.inputs["Color"].default_value = (0.75, 0.7, 0.6, 1.0)
    displacement = node(tree, 'ShaderNodeDisplacement')
    displacement.inputs["Scale"].default_value = 0.1
    link(tree, noise_fac(tree, 4.0), displacement.inputs["Height"])
    link(tree, displacement.outputs[0], surface.node.inputs["Displacement"])
    link(tree, diffuse.outputs[0], surface)


def mixed_by(factor_node, output):
    def build(tree, surface):
        diffuse = node(tree, 'ShaderNodeBsdfDiffuse')
        diffuse.inputs["Color"].default_value = (0.7, 0.2, 0.1, 1.0)
        glossy = node(tree, 'ShaderNodeBsdfGlossy')
        glossy.inputs["Roughness"].default_value = 0.25
        factor = node(tree, factor_node)
        if factor_node == 'ShaderNodeLayerWeight':
            factor.inputs["Blend"].default_value = 0.4
        mix = node(tree, 'ShaderNodeMixShader')
        link(tree, factor.outputs[output], mix.inputs[0])
        link(tree, diffuse.outputs[0], mix.inputs[1])
        link(tree, glossy.outputs[0], mix.inputs[2])
        link(tree, mix.outputs[0], surface)
    return build


def wave_normal_image(directory, size=64, waves=4, slope=0.6):
    """A tangent-space normal map of ridges along v (the normal leaning +-slope in u), saved as a
    Non-Color 8-bit PNG in `directory` and loaded, as users' maps are stored."""
    import numpy as np
    u = (np.arange(size) + 0.5) / size
    lean = slope * np.sin(2 * np.pi * waves * u)
    normal = np.stack([lean, np.zeros_like(lean), np.ones_like(lean)], axis=-1)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    rgb = np.broadcast_to((normal * 0.5 + 0.5)[None, :, :], (size, size, 3))
    image = bpy.data.images.new("waves", size, size, alpha=False)
    image.pixels.foreach_set(np.concatenate([rgb, np.ones((size, size, 1))], axis=2).astype(np.float32).ravel())
    path = f"{directory}/waves.png"
    image.filepath_raw, image.file_format = path, 'PNG'
    image.save()
    bpy.data.images.remove(image)
    image = bpy.data.images.load(path)
    image.colorspace_settings.name = 'Non-Color'
    return image


def normal_mapped(image, strength=1.0, space='TANGENT', shader='ShaderNodeBsdfDiffuse'):
    """A material builder: `shader` whose Normal is a Normal Map of `image`."""
    def build(tree, surface):
        bsdf = node(tree, shader)
        if shader == 'ShaderNodeBsdfGlossy':
            bsdf.inputs["Roughness"].default_value = 0.3
        texture = node(tree, 'ShaderNodeTexImage', interpolation='Linear')
        texture.image = image
        normal_map = node(tree, 'ShaderNodeNormalMap', space=space)
        normal_map.inputs["Strength"].default_value = strength
        link(tree, texture.outputs["Color"], normal_map.inputs["Color"])
        link(tree, normal_map.outputs[0], bsdf.inputs["Normal"])
        link(tree, bsdf.outputs[0], surface)
    return build


def _normal_mapped_diffuse(tree, surface):
    import tempfile
    normal_mapped(wave_normal_image(tempfile.gettempdir()))(tree, surface)


LIT_MATERIALS = {
    "ramped checker on base colour": ramped_base_colour,
    "checker on roughness": roughness_from_checker,
    "ramped noise on base colour": ramped_noise_base_colour,
    "noise on a metal's roughness": roughness_from_noise,
    "ramped voronoi on base colour": ramped_voronoi_base_colour,
    "ramped voronoi on roughness": roughness_from_voronoi,
    "mix shader by fresnel": mixed_by('ShaderNodeFresnel', "Fac"),
    "mix shader by layer weight facing": mixed_by('ShaderNodeLayerWeight', "Facing"),
    "normal map (tangent space) on a diffuse": _normal_mapped_diffuse,
    "procedural bump (noise) on a diffuse": noise_bumped_diffuse,
    "procedural displacement (noise) on a diffuse": noise_displaced_diffuse,
}


def with_program_materials(scene, material, constant=False):
    """The scene's floor and sphere (every mesh but the Cube) given the LIT_MATERIALS entry `material`;
    `constant`: the program's link into the shader removed, so that the socket's own value is used
    (the cost comparison's twin: the same lobes without a program)."""
    for obj in (o for o in scene.objects if o.type == 'MESH' and o.name != "Cube"):
        program_material, tree, output = output_only_material(f"{material} {obj.name}")
        LIT_MATERIALS[material](tree, output.inputs["Surface"])
        if constant:  # every link of a value into a shader node or the output's Displacement goes
            for link_ in list(tree.links):
                into_shader = bool(link_.to_node.outputs) and link_.to_node.outputs[0].type == 'SHADER'
                if link_.to_socket.type != 'SHADER' and (into_shader or link_.to_socket.name == "Displacement"):
                    tree.links.remove(link_)
        obj.data.materials.clear()
        obj.data.materials.append(program_material)
    return scene
