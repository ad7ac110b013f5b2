"""Run inside a separate Blender (the binary with -b, or Python with the bpy module): renders one world
with Cycles through an equirectangular camera and writes its pixels as raw float32 RGBA, row 0 at the
bottom, laid out as an Environment Texture's equirectangular image (the centre column looks along +X,
the top row along +Z). Imports only bpy: Blender's own Python may have no numpy.

Arguments (after "--" for the binary): library.blend world_name width height samples frame output.raw
(the frame: where the world's animation is evaluated)
"""
import math
import os
import sys
from array import array

import bpy

# The equirectangular camera looks along its -Z with +Y up; this turns that to the Environment
# Texture's frame (centre +X, up +Z), measured by baking a world whose colour is its direction.
CAMERA_ROTATION = (math.pi / 2, 0.0, -math.pi / 2)
CONCENTRATED = 1000.0   # a texel this many times the mean is a concentrated source (a sun disc)
REFINE_TEXELS = 32      # the window rendered again around it (texels on a side; the bake's sizes are larger)
REFINE_FACTOR = 64      # with this many times the samples


def _arguments():
    args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    library, name, width, height, samples, frame, output = args
    return library, name, int(width), int(height), int(samples), int(frame), output


def _panoramic_camera(scene):
    data = bpy.data.cameras.new("world bake")
    data.type = 'PANO'
    if hasattr(data, "panorama_type"):  # Blender 4.0+
        data.panorama_type = 'EQUIRECTANGULAR'
        data.longitude_min, data.longitude_max = -math.pi, math.pi
        data.latitude_min, data.latitude_max = -math.pi / 2, math.pi / 2
    else:
        data.cycles.panorama_type = 'EQUIRECTANGULAR'
    camera = bpy.data.objects.new("world bake", data)
    camera.rotation_euler = CAMERA_ROTATION
    scene.collection.objects.link(camera)
    scene.camera = camera


def _as_the_lights_see_it(world):
    """The world as it lights the scene, which is what the bake is for: seen by the bake's camera rays even
    where its Ray Visibility hides it from cameras, and without its volume (the engine renders none; the
    bake's rays would cross it)."""
    visibility = getattr(world, "cycles_visibility", None)
    if visibility is not None:
        visibility.camera = True
    tree = world.node_tree
    for output in (n for n in tree.nodes if n.type == 'OUTPUT_WORLD') if tree is not None else ():
        volume = output.inputs.get("Volume")
        for link in list(volume.links) if volume is not None else ():
            tree.links.remove(link)


def main():
    library, name, width, height, samples, frame, output = _arguments()
    for obj in list(bpy.data.objects):  # the startup file's cube, light and camera (before the world's own come)
        bpy.data.objects.remove(obj)
    with bpy.data.libraries.load(library) as (_, loaded):
        loaded.worlds = [name]
    world = loaded.worlds[0]
    if world is None:
        raise RuntimeError(f"world '{name}' is not in the file written for the bake")
    scene = bpy.context.scene
    _panoramic_camera(scene)
    scene.world = world
    _as_the_lights_see_it(world)
    scene.frame_set(frame)
    render = scene.render
    render.engine = 'CYCLES'
    cycles = scene.cycles
    cycles.device = 'CPU'
    cycles.samples = samples
    cycles.use_adaptive_sampling = False
    cycles.use_denoising = False
    cycles.pixel_filter_type = 'BOX'  # each texel the mean over its longitude-latitude rectangle
    cycles.filter_width = 1.0
    render.resolution_x, render.resolution_y, render.resolution_percentage = width, height, 100
    render.film_transparent = False
    render.use_compositing = False
    render.use_sequencer = False
    render.image_settings.file_format = 'OPEN_EXR'
    render.image_settings.color_depth = '32'
    render.use_file_extension = False
    pixels = _rendered(scene, output, width, height)
    _refine_brightest(scene, output, pixels, width, height, samples)
    with open(output, "wb") as out:
        pixels.tofile(out)


def _rendered(scene, output, width, height):
    """The RGBA pixels (array of floats, row 0 at the bottom) of the scene rendered now, `width` x `height`."""
    path = output + ".exr"
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(path)
    if tuple(image.size) != (width, height) or image.channels != 4:
        raise RuntimeError(f"the bake has size {tuple(image.size)} and {image.channels} channels; "
                           f"{width} x {height} x 4 were expected")
    pixels = array('f', bytes(4 * width * height * 4))
    image.pixels.foreach_get(pixels)
    bpy.data.images.remove(image)
    os.remove(path)
    return pixels


def _refine_brightest(scene, output, pixels, width, height, samples):
    """Renders again, with REFINE_FACTOR times the samples, the window of REFINE_TEXELS texels around the
    brightest texel where it is a concentrated source (a sun disc: a texel or two whose coverage the first
    samples estimate to a few percent, and nearly all of the world's light); its texels replace the first."""
    luminance = [0.2126 * pixels[4 * i] + 0.7152 * pixels[4 * i + 1] + 0.0722 * pixels[4 * i + 2]
                 for i in range(width * height)]
    brightest = max(range(len(luminance)), key=luminance.__getitem__)
    if luminance[brightest] <= CONCENTRATED * max(sum(luminance) / len(luminance), 1e-30):
        return
    half = REFINE_TEXELS // 2
    x0 = min(max(brightest % width - half, 0), width - REFINE_TEXELS)
    y0 = min(max(brightest // width - half, 0), height - REFINE_TEXELS)
    render = scene.render
    render.use_border, render.use_crop_to_border = True, True
    render.border_min_x, render.border_max_x = x0 / width, (x0 + REFINE_TEXELS) / width
    render.border_min_y, render.border_max_y = y0 / height, (y0 + REFINE_TEXELS) / height
    scene.cycles.samples = samples * REFINE_FACTOR
    window = _rendered(scene, output, REFINE_TEXELS, REFINE_TEXELS)
    for row in range(REFINE_TEXELS):
        start = 4 * ((y0 + row) * width + x0)
        pixels[start:start + 4 * REFINE_TEXELS] = window[4 * row * REFINE_TEXELS:4 * (row + 1) * REFINE_TEXELS]


if __name__ == "__main__":
    main()
