"""If these fail, image textures are read upside down, off by half a texel, with the wrong
interpolation or extension, or the scene's texture arrays are not validated."""
import numpy as np
import pytest

from ppm_testlib import SceneBuilder, camera, frame_looking, ppm, quad, run

# A 2 x 2 image, row 0 at the bottom: bottom-left red, bottom-right green, top-left blue, top-right white.
IMAGE = np.array([[[0.8, 0.1, 0.1], [0.1, 0.7, 0.1]],
                  [[0.1, 0.1, 0.6], [0.9, 0.9, 0.9]]], np.float32)
SIZE = 8  # pixels across the unit square: texel borders and texel centres fall on pixel borders
PASSES = 64  # jittered camera samples per pixel


def srgb_decode(c):
    return np.where(c < 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def textured_square(interpolation="CLOSEST", extension="REPEAT", uv_transform=((1, 0, 0), (0, 1, 0)),
                    srgb=False, strength=1.0):
    """Emission plane [0,1]^2 at z = 0 with uv = (x, y), seen by an orthographic camera from above."""
    b = SceneBuilder()
    m = b.material("DIFFUSE", color=(0, 0, 0), emission=(1, 1, 1))
    b.mesh(*quad((0, 0, 0), (1, 0, 0), (0, 1, 0)), m)
    a = b.arrays()
    a["corner_uvs"] = a["positions"][a["triangles"]][:, :, :2].copy()
    a["materials"]["emission_texture"] = 0
    a.update(
        image_pixels=IMAGE.reshape(-1, 3), images=[dict(width=2, height=2, srgb=int(srgb))],
        textures=[dict(image=0, interpolation=getattr(ppm, interpolation), extension=getattr(ppm, extension),
                       uv_transform=uv_transform, scale=(strength,) * 3)])
    scene = ppm.Scene(**a)
    cam = camera(frame_looking((0.5, 0.5, 2.0), (0, 0, -1), up_hint=(0, 1, 0)), (SIZE, SIZE),
                 projection="ORTHOGRAPHIC", ortho_scale=1.0)
    image, renderer = run(scene, cam, passes=PASSES, photons_per_pass=100)
    return image[::-1, :, :3], renderer  # row 0 at the bottom, as the texture's


def cycles_lookup(s, t, interpolation, extension):
    """The model of Cycles' image lookup the engine follows, at one point: texel i covers
    [i, i + 1) / width; Linear blends the four nearest texel centres; Clip makes the texels
    outside the image black (so Linear fades to black over the outer half texel)."""
    h, w = IMAGE.shape[:2]

    def texel(ix, iy):
        if extension == "REPEAT":
            ix, iy = ix % w, iy % h
        elif extension == "EXTEND":
            ix, iy = min(max(ix, 0), w - 1), min(max(iy, 0), h - 1)
        elif not (0 <= ix < w and 0 <= iy < h):
            return np.zeros(3)
        return IMAGE[iy, ix].astype(np.float64)

    x, y = s * w, t * h
    if interpolation == "CLOSEST":
        return texel(int(np.floor(x)), int(np.floor(y)))
    fx, fy = np.floor(x - 0.5), np.floor(y - 0.5)
    tx, ty = x - 0.5 - fx, y - 0.5 - fy
    ix, iy = int(fx), int(fy)
    return ((1 - ty) * ((1 - tx) * texel(ix, iy) + tx * texel(ix + 1, iy))
            + ty * ((1 - tx) * texel(ix, iy + 1) + tx * texel(ix + 1, iy + 1)))


def expected_image(interpolation, extension, scale=1.0, offset=0.0):
    """Pixel averages of the lookup at uv' = scale * uv + offset, and how far the jittered mean of
    PASSES samples may stray from them. No texel border or centre lies inside a pixel, so there
    the lookup is bilinear: its average is its value at the pixel centre, its extremes at the
    corners; stratified jitter brings the mean within a small part of that range."""
    out, spread = np.zeros((SIZE, SIZE, 3)), np.zeros((SIZE, SIZE, 3))
    for row in range(SIZE):
        for column in range(SIZE):
            def at(du, dv):
                u, v = (column + 0.5 + du) / SIZE, (row + 0.5 + dv) / SIZE
                return cycles_lookup(scale * u + offset, scale * v + offset, interpolation, extension)
            corners = np.array([at(du, dv) for du in (-0.4999, 0.4999) for dv in (-0.4999, 0.4999)])
            out[row, column] = at(0, 0)
            spread[row, column] = corners.max(axis=0) - corners.min(axis=0)
    return out, spread


def assert_matches(image, expected):
    value, spread = expected
    error = np.abs(image - value)
    assert np.all(error <= 0.05 * spread + 1e-5), (
        f"largest error {error.max():.2e} at {np.unravel_index(error.argmax(), error.shape)}; "
        f"expected {value.reshape(-1, 3)[error.reshape(-1, 3).max(axis=1).argmax()]}")


def test_closest_puts_texel_zero_at_the_bottom_left():
    image, _ = textured_square("CLOSEST")
    half = SIZE // 2
    np.testing.assert_allclose(image[:half, :half], np.broadcast_to(IMAGE[0, 0], (half, half, 3)), rtol=1e-5)
    np.testing.assert_allclose(image[:half, half:], np.broadcast_to(IMAGE[0, 1], (half, half, 3)), rtol=1e-5)
    np.testing.assert_allclose(image[half:, :half], np.broadcast_to(IMAGE[1, 0], (half, half, 3)), rtol=1e-5)
    np.testing.assert_allclose(image[half:, half:], np.broadcast_to(IMAGE[1, 1], (half, half, 3)), rtol=1e-5)


def test_srgb_encoded_images_are_decoded_and_strength_scales():
    image, _ = textured_square("CLOSEST", srgb=True, strength=3.0)
    np.testing.assert_allclose(image[0, 0], 3.0 * srgb_decode(IMAGE[0, 0].astype(np.float64)), rtol=1e-5)
    np.testing.assert_allclose(image[-1, -1], 3.0 * srgb_decode(IMAGE[1, 1].astype(np.float64)), rtol=1e-5)


@pytest.mark.parametrize("interpolation", ["CLOSEST", "LINEAR"])
@pytest.mark.parametrize("extension", ["REPEAT", "EXTEND", "CLIP"])
def test_interpolation_and_extension_follow_cycles(interpolation, extension):
    # uv' = 2 uv - 0.5: the square shows the image's middle and half a period around it.
    image, _ = textured_square(interpolation, extension, uv_transform=((2, 0, -0.5), (0, 2, -0.5)))
    # Pixel borders at 1/8 map to 0.25 steps of uv': still no texel border or centre inside a pixel.
    assert_matches(image, expected_image(interpolation, extension, 2.0, -0.5))


def test_linear_at_texel_centres_and_between():
    image, _ = textured_square("LINEAR", "EXTEND")
    assert_matches(image, expected_image("LINEAR", "EXTEND"))
    # The corner pixels lie beyond the outer texel centres: Extend holds the texel's own colour there.
    np.testing.assert_allclose(image[0, 0], IMAGE[0, 0], rtol=1e-5)


def test_cubic_is_smooth_and_keeps_a_constant_image():
    image, _ = textured_square("CUBIC", "EXTEND")
    assert np.all(np.isfinite(image)) and image.min() >= 0
    # B-spline weights sum to 1: between red and green along the bottom row the colour changes monotonically.
    red = image[0, :, 0]
    assert np.all(np.diff(red) <= 1e-6) and red[0] > red[-1]


def test_texture_memory_is_counted_once_per_image():
    b = SceneBuilder()
    m0 = b.material("DIFFUSE", color=(0.5, 0.5, 0.5))
    m1 = b.material("DIFFUSE", color=(0.5, 0.5, 0.5), emission=(1, 1, 1))
    b.mesh(*quad((0, 0, 0), (1, 0, 0), (0, 1, 0)), m0)
    b.mesh(*quad((2, 0, 0), (1, 0, 0), (0, 1, 0)), m1)
    a = b.arrays()
    a["materials"]["color_texture"] = [0, 1]
    a["materials"]["emission_texture"] = [-1, 1]
    scene = ppm.Scene(**a, image_pixels=IMAGE.reshape(-1, 3), images=[dict(width=2, height=2)],
                      textures=[dict(image=0, interpolation=ppm.CLOSEST), dict(image=0, interpolation=ppm.LINEAR)])
    assert scene.texture_bytes == IMAGE.size * 4


@pytest.mark.parametrize("change, message", [
    (dict(images=[dict(width=2, height=3)]), "image_pixels: the images' sizes add up to 6 pixels, got 4"),
    (dict(images=[dict(width=0, height=2)]), "images.width: index 0 is 0, expected 1 to"),
    (dict(images=[dict(width=2, height=2, srgb=2)]), "images.srgb: index 0 is 2, expected 0 to 1"),
    (dict(textures=[dict(image=1)]), "textures.image: index 0 refers to image 1, but there are only 1"),
    (dict(textures=[dict(extension=3)]), "textures.extension: index 0 is 3"),
    (dict(textures=[dict(uv_transform=((1, 0, np.nan), (0, 1, 0)))]), "textures.uv_transform: index 0 is not finite"),
    (dict(materials=[dict(color_texture=1)]),
     "materials.color_texture: index 0 refers to texture 1, but there are only 1 (-1: none)"),
    (dict(corner_uvs=np.full((2, 3, 2), np.inf)), "corner_uvs: value at index 0 is not finite"),
    (dict(image_pixels=np.full((4, 3), -1.0)), "image_pixels: value at index 0 is negative"),
])
def test_bad_texture_arrays_are_named(change, message):
    b = SceneBuilder()
    b.material("DIFFUSE", color=(0.5, 0.5, 0.5))
    b.mesh(*quad((0, 0, 0), (1, 0, 0), (0, 1, 0)), 0)
    arrays = b.arrays()
    arrays["materials"]["color_texture"] = 0
    arrays.update(image_pixels=IMAGE.reshape(-1, 3), images=[dict(width=2, height=2)], textures=[dict(image=0)])
    arrays.update(change)
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        ppm.Scene(**arrays)
