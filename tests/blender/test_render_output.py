"""If this fails, a render through Blender's own operator does not produce what Cycles would
write: wrong size, missing passes or view layers, transparency, border or frame handling."""
import bpy
import numpy as np

from adaptive_ppm_addon import engine

from conftest import build, image_xy, patch, read_exr, render_exr, rgba, scenes, set_exr_output
from scripted_engine import Script, scripted_engine  # noqa: F401 (fixture)

FAST = dict(passes=3, photons_per_pass=20000, threads=0)


def _luminance(image):
    return image[..., :3] @ np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)


def test_operator_renders_cornell_box_to_exr(empty_file, tmp_path):
    scene = build(scenes.cornell_box(), 96, 64, **FAST)
    scene.render.resolution_percentage = 50  # 48 x 32, as Blender computes it
    image = rgba(render_exr(scene, tmp_path / "cornell.exr"))
    assert image.shape == (32, 48, 4)
    assert np.isfinite(image).all() and (image >= 0).all()
    assert (image[..., 3] == 1.0).all()
    assert (_luminance(image) > 0).mean() > 0.95, "most pixels see a lit wall"
    # The red wall is on the left, the green wall on the right.
    left = patch(scene, image, (-1.0, -0.2, 1.3), 1)[:, :3].mean(axis=0)
    right = patch(scene, image, (1.0, -0.2, 1.3), 1)[:, :3].mean(axis=0)
    assert image_xy(scene, (-1.0, -0.2, 1.3), image)[0] < 24 < image_xy(scene, (1.0, -0.2, 1.3), image)[0]
    assert left[0] > 2 * left[1] and right[1] > 2 * right[0], (left, right)


def test_film_transparent_background_is_zero_alpha(empty_file, tmp_path):
    spec = scenes.lit_plane('SUN', energy=2.0)
    scene = build(spec, 32, 32, **FAST)
    bpy.data.objects["plane"].scale = (0.1, 0.1, 1.0)  # the plane now covers the middle of the view only
    scene.world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.3, 0.3, 0.3, 1.0)
    scene.render.film_transparent = True
    image = rgba(render_exr(scene, tmp_path / "transparent.exr"))
    corners = np.concatenate([image[:4, :4], image[:4, -4:], image[-4:, :4], image[-4:, -4:]]).reshape(-1, 4)
    assert (corners == 0).all(), "background must be (0, 0, 0, 0) with film_transparent"
    centre = image[14:18, 14:18].reshape(-1, 4)
    assert (centre[:, 3] == 1).all() and (centre[:, :3] > 0).all()
    # The world still lights the scene: sun (2 W/m^2) + sky (0.3 * pi W/m^2) on albedo 0.5. Both are sampled
    # without noise (the sun's one direction; the uniform sky cosine-weighted, Li cos / pdf = pi Li for every
    # sample) and the lone plane bounces no light onto itself: exact but for float32 rounding of the passes'
    # sums (a few 6e-8 relative each; measured 4e-6 at most over 4 seeds): 1e-5, every pixel and channel.
    expected = 0.5 / np.pi * (2.0 + 0.3 * np.pi)
    assert np.all(np.abs(centre[:, :3] / expected - 1) < 1e-5), centre[:, :3] / expected - 1


def test_border_render_fills_only_the_border(empty_file, tmp_path):
    scene = build(scenes.cornell_box(), 32, 32, **FAST)
    render = scene.render
    render.use_border = True
    render.border_min_x, render.border_max_x = 0.25, 0.75
    render.border_min_y, render.border_max_y = 0.5, 1.0  # Blender's y runs up: the top half
    render.use_crop_to_border = False
    image = rgba(render_exr(scene, tmp_path / "border.exr"))
    assert image.shape == (32, 32, 4)
    inside = np.zeros((32, 32), dtype=bool)
    inside[0:16, 8:24] = True
    assert (image[~inside] == 0).all(), "pixels outside the border must stay empty"
    assert (image[inside][:, 3] == 1).all() and (_luminance(image[inside]) > 0).mean() > 0.95

    render.use_crop_to_border = True
    cropped = rgba(render_exr(scene, tmp_path / "cropped.exr"))
    assert cropped.shape == (16, 16, 4)
    assert (cropped[..., 3] == 1).all()


def test_map_passes_and_view_layers_in_multilayer_exr(empty_file, tmp_path):
    scene = build(scenes.cornell_box(), 32, 32, **FAST)
    first = scene.view_layers[0]
    for prop in ("use_pass_alpha", "use_pass_radius", "use_pass_gradient", "use_pass_photon_count"):
        setattr(first.adaptive_ppm, prop, True)
    # A second view layer without the block: a fresh export per layer.
    blockers = bpy.data.collections.new("blockers")
    scene.collection.children.link(blockers)
    block = bpy.data.objects["block"]
    scene.collection.objects.unlink(block)
    blockers.objects.link(block)
    second = scene.view_layers.new("NoBlock")
    second.layer_collection.children["blockers"].exclude = True

    parts = render_exr(scene, tmp_path / "layers.exr", multilayer=True)
    layer = first.name
    expected = {f"{layer}.Combined", f"{layer}.Adaptive Alpha", f"{layer}.Radius", f"{layer}.Relative Gradient",
                f"{layer}.Photon Count", "NoBlock.Combined"}
    assert expected <= set(parts), sorted(parts)
    assert "NoBlock.Adaptive Alpha" not in parts, "passes are switchable per view layer"

    def channel(part, name):
        return parts[part][f"{part}.{name}"]

    photons = channel(f"{layer}.Photon Count", "X")
    alpha = channel(f"{layer}.Adaptive Alpha", "X")
    radius = channel(f"{layer}.Radius", "X")
    gradient = channel(f"{layer}.Relative Gradient", "X")
    has_photons = photons > 0
    assert has_photons.mean() > 0.9 and np.isfinite(photons).all()
    settings = scene.adaptive_ppm
    assert (alpha[has_photons] >= settings.alpha_min - 1e-6).all() and (alpha[has_photons] <= settings.alpha_max + 1e-6).all()
    assert alpha[has_photons].std() > 0, "adaptive alpha varies over the image"
    assert (radius > 0).all() and np.isfinite(radius).all()
    assert (gradient >= 0).all() and np.isfinite(gradient).all()

    # Where the block's front face is seen, the two layers differ.
    with_block = channel(f"{layer}.Combined", "R")[..., None]
    without_block = channel("NoBlock.Combined", "R")[..., None]
    block_face = scenes.CORNELL_BLOCK_CENTER
    assert np.abs(patch(scene, with_block, block_face, 1) - patch(scene, without_block, block_face, 1)).mean() > 0.05


def test_animation_renders_each_frame_with_a_fresh_export(empty_file, tmp_path):
    scene = build(scenes.cornell_box(glass_sphere=False), 32, 32, **FAST)
    block = bpy.data.objects["block"]
    block.keyframe_insert("location", frame=1)
    block.location.x -= 0.8
    block.keyframe_insert("location", frame=2)
    scene.frame_start, scene.frame_end = 1, 2
    set_exr_output(scene, tmp_path / "frame_####.exr")
    bpy.ops.render.render(animation=True, scene=scene.name)
    frames = [rgba(read_exr(tmp_path / f"frame_{n:04d}.exr")) for n in (1, 2)]
    # The block moved left by 0.8 m: where it was at frame 1, frame 2 sees the floor and back wall.
    scene.frame_set(1)
    was_there = [patch(scene, frame, scenes.CORNELL_BLOCK_CENTER, 1) for frame in frames]
    assert np.abs(was_there[0] - was_there[1]).mean() > 0.05


class HalfSecondPasses(Script):
    """Each finished pass takes 0.5 s of the render loop's clock; refreshes take none."""

    def seconds(self, render_loop):
        return 0.5 * render_loop.renderer.passes


def test_1080p_streams_when_the_refresh_scheduler_says_so(empty_file, tmp_path, scripted_engine):
    # The streaming budget itself (the interval follows the measured refresh cost, first and final
    # image counted) is tested on the scheduler with a fake clock (test_refresh_scheduler) and
    # measured in `python -m measure.streaming`. Here: a 1920 x 1080 render whose
    # clock says 0.5 s per pass streams exactly as the scheduler decides with a 1 s Refresh
    # Interval: the first image after pass 1, then after passes 3 and 5, and the final image.
    scene = build(scenes.cornell_box(), 1920, 1080, passes=6, photons_per_pass=10000, threads=0)
    scene.adaptive_ppm.refresh_interval = 1.0
    scripted_engine(scene, HalfSecondPasses())
    image = rgba(render_exr(scene, tmp_path / "hd.exr"))
    stats = engine.last_render_stats
    assert image.shape == (1080, 1920, 4) and stats["passes"] == 6
    assert stats["refresh_passes"] == [1, 3, 5, 6]
    assert (image[..., 3] == 1).all() and (_luminance(image) > 0).any(), "the rendered image is in the result"
