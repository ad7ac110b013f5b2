"""If these fail, an object's Visibility (Ray Visibility: Camera, Diffuse, Glossy, Shadow; Mask >
Holdout; a holdout or indirect-only collection) renders differently from Cycles, or the export
loses it: a hidden object still shows, casts its shadow, colours the floor or shows in a mirror."""
import math

import bpy
import numpy as np
import pytest

from conftest import ENGINE_ID, render_exr, rgba, with_export
from cycles_blocks import assert_blocks_agree, render_cycles, render_ppm
from adaptive_ppm_addon import engine
from adaptive_ppm_addon.native_module import import_native
from measure.program_scenes import cube_and_sphere_scene

SIZE = 96


def _in_collection(obj, name, flag):
    """Moves obj into a new collection whose view-layer flag (holdout, indirect_only) is set."""
    collection = bpy.data.collections.new(name)
    bpy.context.scene.collection.children.link(collection)
    for other in list(obj.users_collection):
        other.objects.unlink(obj)
    collection.objects.link(obj)
    setattr(bpy.context.view_layer.layer_collection.children[name], flag, True)


VARIANTS = {
    "all visible": lambda cube: None,
    "camera off": lambda cube: setattr(cube, "visible_camera", False),
    "shadow off": lambda cube: setattr(cube, "visible_shadow", False),
    "diffuse off": lambda cube: setattr(cube, "visible_diffuse", False),
    "glossy off": lambda cube: setattr(cube, "visible_glossy", False),
    "holdout": lambda cube: setattr(cube, "is_holdout", True),
    "holdout collection": lambda cube: _in_collection(cube, "held", "holdout"),
    "indirect-only collection": lambda cube: _in_collection(cube, "indirect", "indirect_only"),
}
CASES = [(variant, "SAMPLED") for variant in VARIANTS] + [("shadow off", "PHOTONS"), ("camera off", "PHOTONS")]


@pytest.mark.parametrize("variant, direct_light", CASES)
def test_an_objects_visibility_agrees_with_cycles(empty_file, tmp_path, variant, direct_light):
    scene = cube_and_sphere_scene()
    VARIANTS[variant](bpy.data.objects["Cube"])
    settings = dict(passes=32, photons_per_pass=100000, threads=0, max_bounces=8, direct_light=direct_light)
    ours, exported = with_export(lambda: render_ppm(scene, tmp_path, 4, settings))
    assert engine.last_render_stats["export_warnings"] == []
    cycles = render_cycles(scene, tmp_path, samples=256, bounces=8)
    assert_blocks_agree(ours, cycles, what=variant)
    if "holdout" in variant:  # a hole in the image: alpha 0 where the cube is, in both
        alpha = rgba(render_exr(scene, tmp_path / "alpha.exr"))[..., 3]
        assert alpha.min() == 0.0 and 0.02 < np.mean(alpha == 0.0) < 0.3


def test_the_export_gives_each_visibility_of_a_material_its_own_row(empty_file, tmp_path):
    # Two cubes of one material, one hidden from camera rays, and an instance of a collection holding a
    # third through an instancer hidden from glossy rays: an instance sees what both see, as in Cycles.
    native = import_native()
    scene = cube_and_sphere_scene()
    cube = bpy.data.objects["Cube"]
    bpy.ops.mesh.primitive_cube_add(size=0.5, location=(-2.0, 1.0, 0.25))
    hidden = bpy.context.object
    hidden.data.materials.append(cube.data.materials[0])
    hidden.visible_camera = False
    source = bpy.data.collections.new("source")
    bpy.ops.mesh.primitive_cube_add(size=0.5, location=(0.0, 0.0, 0.0))
    instanced = bpy.context.object
    instanced.data.materials.append(cube.data.materials[0])
    instanced.visible_shadow = False
    for other in list(instanced.users_collection):
        other.objects.unlink(instanced)
    source.objects.link(instanced)
    instancer = bpy.data.objects.new("instancer", None)
    instancer.instance_type, instancer.instance_collection = 'COLLECTION', source
    instancer.location = (2.0, 2.0, 0.25)
    instancer.visible_glossy = False
    scene.collection.objects.link(instancer)
    bpy.data.objects["Cube"].is_shadow_catcher = True
    scene.adaptive_ppm.passes = 1
    _, exported = with_export(lambda: rgba(render_exr(scene, tmp_path / "one.exr")))
    materials = exported.scene_arrays["materials"]
    red = [i for i, name in enumerate(exported.material_names) if name == cube.data.materials[0].name]
    every = native.RAY_CAMERA | native.RAY_DIFFUSE | native.RAY_GLOSSY | native.RAY_TRANSMISSION | native.RAY_SHADOW
    assert sorted(materials["visibility"][red].tolist()) == sorted(
        [every, every & ~native.RAY_CAMERA, every & ~(native.RAY_SHADOW | native.RAY_GLOSSY)])
    lobes = exported.scene_arrays["lobes"]
    rows = [lobes[lobes["material"] == i] for i in red]
    assert all(np.array_equal(rows[0][["kind", "color", "weight"]], r[["kind", "color", "weight"]]) for r in rows)
    notes = exported.report.approximated('Object')["Cube"]
    assert notes == ["shadow catcher not built: rendered as an ordinary object"], notes


def test_an_emitter_hidden_from_bounce_rays_is_named(empty_file, tmp_path):
    # Its light samples and photons ignore its Ray Visibility (Cycles would not light diffuse surfaces
    # with it): said, not silently different.
    scene = cube_and_sphere_scene()
    cube = bpy.data.objects["Cube"]
    tree = cube.data.materials[0].node_tree
    emission = tree.nodes.new("ShaderNodeEmission")
    tree.links.new(emission.outputs[0], tree.nodes["Material Output"].inputs["Surface"])
    cube.visible_diffuse = False
    scene.adaptive_ppm.passes = 1
    _, exported = with_export(lambda: rgba(render_exr(scene, tmp_path / "one.exr")))
    notes = exported.report.approximated('Object')["Cube"]
    assert any("emits light while hidden from diffuse, glossy or transmission rays" in n for n in notes), notes
