"""If these fail, Blender's data passes (Depth, Mist, Position, Normal, Object Index, Material Index) and
the Emission and Environment passes of a render with our engine do not say what Cycles' passes of the
same name say of the same scene, rendered in the same process: the compositor and the EXR a pipeline
reads would change with the engine. (The passes' names are Blender 5.0's; blender_passes.py gives 3.x
and 4.x theirs.)

The scene is Blender's default one with a floor, an emitting panel and a cutout (Principled Alpha 0.3,
below the Alpha Threshold 0.5) in front of the cube; each object and material has its own pass index.
Both engines write Depth, Position and the indices at their first sample and average the others, so a
pixel's value is a point of its own footprint: inside an object, it lies within the range Cycles'
values take over the pixel and its eight neighbours. That bound is the whole tolerance; a wrong
convention (planar depth against distance, a world-space normal against camera space, the cutout
writing Depth) moves values far outside it."""
import json

import bpy
import numpy as np
import pytest

import OpenImageIO as oiio

from adaptive_ppm_addon import blender_passes, cryptomatte
from conftest import ENGINE_ID, compositor, render_exr
from measure.cycles import configure_reference_cycles

WIDTH, HEIGHT = 96, 64
PASSES = {  # pass name (Blender 5.0's): channels in the EXR part
    "Depth": "Z", "Mist": "Z", "Position": "XYZ", "Normal": "XYZ", "Object Index": "X", "Material Index": "X",
    "Emission": "BGR", "Environment": "BGR",
}
LAYER_PROPERTIES = tuple(p for p in blender_passes.PROPERTIES if p not in cryptomatte.PROPERTIES)


def _material(name, pass_index, **inputs):
    material = bpy.data.materials.new(name)
    material.use_nodes = True
    material.pass_index = pass_index
    bsdf = material.node_tree.nodes["Principled BSDF"]
    for key, value in inputs.items():
        bsdf.inputs[key].default_value = value
    return material


def _add(operator, pass_index, material, **kwargs):
    operator(**kwargs)
    obj = bpy.context.object
    obj.pass_index = pass_index
    obj.data.materials.append(material)
    return obj


def _scene(scene):
    cube = scene.objects["Cube"]
    cube.pass_index = 1
    cube.data.materials[0].pass_index = 2
    _add(bpy.ops.mesh.primitive_plane_add, 3, _material("floor", 4), size=20, location=(0, 0, -1))
    panel = _material("panel", 6)
    panel.node_tree.nodes["Principled BSDF"].inputs["Emission Strength"].default_value = 2.0
    panel.node_tree.nodes["Principled BSDF"].inputs["Emission Color"].default_value = (1.0, 0.6, 0.2, 1.0)
    _add(bpy.ops.mesh.primitive_plane_add, 5, panel, size=1.5, location=(-2.5, 1.0, 1.0), rotation=(1.2, 0, 0.3))
    _add(bpy.ops.mesh.primitive_plane_add, 7, _material("cutout", 8, Alpha=0.3), size=1.2,
         location=(1.0, -1.2, 0.6), rotation=(1.2, 0, 0.9))
    ball = _add(bpy.ops.mesh.primitive_uv_sphere_add, 9, _material("ball", 10), radius=0.6,
                location=(-1.6, -1.4, -0.4))
    bpy.ops.object.shade_smooth()
    rig = bpy.data.objects.new("Rig", None)  # the ball's asset is its parent's name
    scene.collection.objects.link(rig)
    ball.parent = rig
    scene.world.mist_settings.start, scene.world.mist_settings.depth = 4.0, 12.0
    layer = scene.view_layers[0]
    for prop in blender_passes.PROPERTIES:
        setattr(layer, prop, True)
    scene.render.resolution_x, scene.render.resolution_y = WIDTH, HEIGHT
    scene.render.resolution_percentage = 100
    return scene


def _passes(parts):
    out = {}
    for name, channels in PASSES.items():
        keys = [k for k in parts if k.endswith("." + name)]
        assert len(keys) == 1, (name, sorted(parts))
        got = parts[keys[0]]
        out[name] = np.stack([got[c] for c in sorted(got)], axis=-1)
        assert out[name].shape[-1] == len(channels), (name, sorted(got))
    return out


def _cryptomatte(parts, layer):
    """(ids, coverages), each (height, width, levels), of a Cryptomatte layer's passes."""
    pairs = []
    for index in range(3):
        (key,) = [k for k in parts if k.endswith(f".{layer}{index:02d}")]
        channels = parts[key]
        values = [channels[c] for c in sorted(channels, key=lambda c: "rgba".index(c[-1].lower()))]
        pairs += [(values[0], values[1]), (values[2], values[3])]
    return np.stack([p[0] for p in pairs], -1), np.stack([p[1] for p in pairs], -1)


def _exr_metadata(path):
    image = oiio.ImageInput.open(str(path))
    try:
        return {a.name: a.value for a in image.spec().extra_attribs if a.name.startswith("cryptomatte/")}
    finally:
        image.close()


def _neighbourhood_range(image):
    """Per pixel and channel, the (min, max) over the pixel and its eight neighbours (edges clamped)."""
    padded = np.pad(image, ((1, 1), (1, 1), (0, 0)), mode="edge")
    stack = np.stack([padded[dy:dy + HEIGHT, dx:dx + WIDTH] for dy in range(3) for dx in range(3)])
    return stack.min(axis=0), stack.max(axis=0)


def _render_with(engine_id, scene, path, cycles_samples=16):
    """The scene's multilayer EXR parts, rendered by Cycles as a reference or by ours (one pass)."""
    if engine_id == "CYCLES":
        configure_reference_cycles(scene, cycles_samples, seed=1, bounces=2)
    else:
        scene.render.engine = ENGINE_ID
        scene.adaptive_ppm.passes, scene.adaptive_ppm.photons_per_pass = 1, 1000
    return render_exr(scene, path, multilayer=True)


@pytest.fixture(scope="module")
def both(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("data_passes")
    bpy.ops.wm.read_factory_settings(use_empty=False)
    scene = _scene(bpy.context.scene)
    cycles_parts = _render_with("CYCLES", scene, tmp / "cycles.exr")
    cycles = _passes(cycles_parts)
    our_parts = _render_with(ENGINE_ID, scene, tmp / "ours.exr")
    ours = _passes(our_parts)
    for engine_passes, parts, name in ((cycles, cycles_parts, "cycles"), (ours, our_parts, "ours")):
        for layer in ("CryptoObject", "CryptoMaterial", "CryptoAsset"):
            engine_passes[layer] = _cryptomatte(parts, layer)
        engine_passes["metadata"] = _exr_metadata(tmp / f"{name}.exr")
    return cycles, ours


def _interior(cycles, ours):
    """Pixels whose neighbourhood is one object in both engines' Object Index, off the image's border
    (the bound needs all eight neighbours)."""
    low, high = _neighbourhood_range(cycles["Object Index"])
    our_low, our_high = _neighbourhood_range(ours["Object Index"])
    inside = ((low == high) & (our_low == our_high) & (low == our_low))[..., 0]
    inside[[0, -1], :] = inside[:, [0, -1]] = False
    return inside


def test_every_object_and_the_world_are_in_view(both):
    cycles, _ = both
    seen = set(np.unique(cycles["Object Index"]).astype(int))
    assert {0, 1, 3, 5, 9} <= seen, seen  # the world, the cube, floor, panel and ball (the cutout hides)


@pytest.mark.parametrize("name", ["Object Index", "Material Index"])
def test_the_indices_are_cycles_own(both, name):
    cycles, ours = both
    inside = _interior(cycles, ours)
    assert inside.mean() > 0.6
    np.testing.assert_array_equal(ours[name][inside], cycles[name][inside])


@pytest.mark.parametrize("name", ["Depth", "Position", "Normal", "Mist", "Emission", "Environment"])
def test_values_lie_within_what_cycles_sees_around_the_pixel(both, name):
    cycles, ours = both
    inside = _interior(cycles, ours)
    low, high = _neighbourhood_range(cycles[name])
    slack = 1e-4 * np.maximum(1.0, np.abs(cycles[name]))  # float rounding of the two engines' geometry
    if name == "Depth":  # the world's 1e10
        slack = np.where(cycles[name] >= 1e9, 1e4, slack)
    outside = ((ours[name] < low - slack) | (ours[name] > high + slack)).any(axis=-1) & inside
    assert outside.sum() <= 0.005 * inside.sum(), (
        f"{name}: {outside.sum()} of {inside.sum()} interior pixels outside Cycles' neighbourhood range; "
        f"first at {np.argwhere(outside)[:3].tolist()}: ours {ours[name][outside][:3].tolist()}, "
        f"Cycles {cycles[name][outside][:3].tolist()}")
    # Something to compare: the pass is not empty in Cycles.
    assert np.abs(cycles[name][inside]).max() > 0


def test_the_cutout_below_the_threshold_keeps_the_indices_where_cycles_ray_scatters_off_it(both):
    # Below the threshold, Cycles' first sample writes the cutout only where its camera ray scatters
    # there, picking the Principled closure by its sample weight (Alpha 0.3 times its albedo, about
    # 0.81) against the transparency (0.7): p = 0.26 of the pixels it covers, what lies behind in the
    # others. Ours draws the same choice; the counts of cutout pixels are two binomial draws of one n, p.
    cycles, ours = both
    counts = [int((image["Object Index"][..., 0] == 7).sum()) for image in (cycles, ours)]
    p = 0.3 * 0.81 / (0.3 * 0.81 + 0.7)
    n = sum(counts) / (2 * p)  # the pixels the cutout covers, estimated
    assert min(counts) > 20, counts
    assert abs(counts[0] - counts[1]) <= 5 * np.sqrt(2 * n * p * (1 - p)), counts


def test_passes_the_engine_does_not_write_are_named_in_the_warning(startup_file, tmp_path):
    # Vector and a Cycles light pass asked for: one warning names them by their panel names, rather
    # than leaving the passes out without a word. Those it writes (Z, Cryptomatte) are not named.
    from adaptive_ppm_addon import engine
    scene = startup_file
    scene.render.engine = ENGINE_ID
    scene.render.resolution_x, scene.render.resolution_y = 16, 16
    scene.adaptive_ppm.passes, scene.adaptive_ppm.photons_per_pass = 1, 1000
    layer = scene.view_layers[0]
    layer.use_pass_cryptomatte_object = layer.use_pass_vector = layer.use_pass_diffuse_direct = True
    layer.use_pass_z = True
    render_exr(scene, tmp_path / "named.exr", multilayer=True)
    (said,) = [w for w in engine.last_render_stats["export_warnings"] if "not written" in w]
    named = said.split(": ", 1)[1].split(", ")
    properties = layer.bl_rna.properties
    assert sorted(named) == sorted(properties[p].name for p in ("use_pass_vector", "use_pass_diffuse_direct")), said


def test_cryptomatte_metadata_names_each_layer_and_hashes_each_name_as_cycles_does(both):
    cycles, ours = both
    for field in ("name", "hash", "conversion"):
        assert ({k: v for k, v in ours["metadata"].items() if k.endswith(field)}
                == {k: v for k, v in cycles["metadata"].items() if k.endswith(field)}), field
    for key, manifest in ours["metadata"].items():
        if key.endswith("manifest"):
            theirs = json.loads(cycles["metadata"][key])
            mine = json.loads(manifest)
            assert mine and all(theirs.get(name) == value for name, value in mine.items()), (key, mine, theirs)
    assert "Rig" in json.loads(next(v for k, v in ours["metadata"].items()
                                    if k.endswith("manifest") and "Rig" in v))


@pytest.mark.parametrize("layer", ["CryptoObject", "CryptoMaterial", "CryptoAsset"])
def test_cryptomatte_ids_are_cycles_own_and_cover_the_pixels_inside_objects(both, layer):
    cycles, ours = both
    inside = _interior(cycles, ours)
    (cycles_ids, cycles_cover), (our_ids, our_cover) = cycles[layer], ours[layer]
    # The most covering id, where Cycles' choice is clear: behind the cutout (0.7 of the ray, the cutout
    # 0.3) Cycles' 16 random choices put the cutout first in about 5% of the pixels; ours weights them.
    clear = inside & (cycles_cover[..., 0] >= 0.75)
    np.testing.assert_array_equal(our_ids[clear][:, 0], cycles_ids[clear][:, 0])
    # One id, all of the pixel, where nothing transparent is in front.
    solid = inside & (np.abs(cycles_cover[..., 0] - 1) < 1e-5)
    assert solid.mean() > 0.5
    np.testing.assert_allclose(our_cover[solid][:, 0], 1.0, atol=1e-5)


def _cryptomatte_matte_compositor(scene, name):
    """Render Layers -> Cryptomatte (object layer, `name` picked) -> Matte as the compositor's image."""
    tree, output = compositor(scene, "Cryptomatte matte")
    layers = tree.nodes.new("CompositorNodeRLayers")
    matte = tree.nodes.new("CompositorNodeCryptomatteV2")
    matte.source = 'RENDER'
    matte.scene = scene
    matte.layer_name = f"{scene.view_layers[0].name}.CryptoObject"
    matte.matte_id = name
    tree.links.new(layers.outputs["Image"], matte.inputs["Image"])
    tree.links.new(matte.outputs["Matte"], output.inputs[0])


def test_blenders_cryptomatte_node_picks_the_same_matte_from_our_passes(startup_file, tmp_path):
    # The node reads the layer by the render result's metadata and finds the picked name's id in the
    # passes. The cube's matte: 1 inside it, 0 away from it; its area matches Cycles' up to its edge
    # pixels (whose coverage each engine samples with its own jitters).
    scene = _scene(startup_file)
    _cryptomatte_matte_compositor(scene, "Cube")
    mattes = {}
    for engine_id in ("CYCLES", ENGINE_ID):
        parts = _render_with(engine_id, scene, tmp_path / f"{engine_id}.exr")
        (key,) = [k for k in parts if k.endswith("Composite.Combined")]
        mattes[engine_id] = parts[key][f"{key}.G"]
    cycles, ours = mattes["CYCLES"], mattes[ENGINE_ID]
    edge = (cycles > 0.01) & (cycles < 0.99) | (ours > 0.01) & (ours < 0.99)
    assert (cycles > 0.99).sum() > 100, "the cube is in view"
    assert np.abs(ours - cycles)[~edge].max() < 1e-3
    assert abs(ours.sum() - cycles.sum()) <= 0.5 * edge.sum() + 1


def test_the_render_layers_node_offers_the_passes_to_the_compositor(startup_file, tmp_path):
    # The compositor's Render Layers node has a socket for each pass the engine registers; one of them
    # linked to the output composites that pass (here Normal, which the cube shows in three colours).
    scene = startup_file
    for prop in LAYER_PROPERTIES:
        setattr(scene.view_layers[0], prop, True)
    scene.render.engine = ENGINE_ID  # the sockets are the registered engine's passes
    scene.render.resolution_x, scene.render.resolution_y = 48, 32
    tree, output = compositor(scene, "Normal out")
    layers = tree.nodes.new("CompositorNodeRLayers")
    for name in PASSES:
        assert layers.outputs[name].enabled, name
    tree.links.new(layers.outputs["Normal"], output.inputs[0])
    parts = _render_with(ENGINE_ID, scene, tmp_path / "composited.exr")
    (key,) = [k for k in parts if k.endswith("Composite.Combined")]
    composited = np.stack([parts[key][f"{key}.{c}"] for c in "RGB"], axis=-1)
    normal = _passes(parts)["Normal"]  # X, Y, Z
    np.testing.assert_allclose(composited, normal, atol=1e-6)
    assert len(np.unique(np.round(normal.reshape(-1, 3), 3), axis=0)) >= 4  # the cube's faces and the world


def test_an_instances_asset_is_its_own_objects_topmost_parent_as_in_cycles(startup_file, tmp_path):
    # A collection instance of the cube, its instancer parented to a rig: Cycles' asset manifest names
    # the cube, not the instancer nor its rig; ours must name what Cycles names.
    scene = startup_file
    cube = scene.objects["Cube"]
    props = bpy.data.collections.new("Props")
    for collection in list(cube.users_collection):
        collection.objects.unlink(cube)
    props.objects.link(cube)
    scene.collection.children.link(props)
    bpy.context.view_layer.layer_collection.children["Props"].exclude = True
    instancer = bpy.data.objects.new("Instancer", None)
    instancer.instance_type, instancer.instance_collection = 'COLLECTION', props
    rig = bpy.data.objects.new("Rig", None)
    for obj in (instancer, rig):
        scene.collection.objects.link(obj)
    instancer.parent = rig
    scene.view_layers[0].use_pass_cryptomatte_asset = True
    scene.render.resolution_x, scene.render.resolution_y = 16, 16
    manifests = {}
    for engine_id in ("CYCLES", ENGINE_ID):
        _render_with(engine_id, scene, tmp_path / f"{engine_id}.exr", cycles_samples=1)
        (manifest,) = [v for k, v in _exr_metadata(tmp_path / f"{engine_id}.exr").items() if k.endswith("manifest")]
        manifests[engine_id] = json.loads(manifest)
    ours, theirs = manifests[ENGINE_ID], manifests["CYCLES"]
    assert ours == {"Cube": theirs["Cube"]}, (ours, theirs)
