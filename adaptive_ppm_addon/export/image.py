"""Images: a Blender image datablock to the float RGB pixels the engine samples.

Each image is read once per export and shared by every texture (and material) that uses
it. `image.pixels` holds, as measured on bpy 5.0.1:
- float images (EXR, HDR, 16-bit PNG, float generated images): scene-linear values,
  Blender having converted them from the image's colour space when loading;
- byte images: the file's encoded values / 255, in the image's colour space.
Non-Color (is_data) images are used as they are. sRGB images are sent encoded and decoded
by the engine after interpolation, as Cycles interpolates them (measured: 8- and 16-bit PNGs
and sRGB-tagged EXRs alike; Blender's linear pixels of float ones are encoded again); byte
images in a linear colour space are converted with Blender's own matrices (mathutils.Color).

Alpha: an Image Texture's Alpha output is read as the image's alpha channel, as grey
(`channel` ALPHA: an alpha cutout's opacity, a factor). Cycles keeps a colour image with alpha (straight
or premultiplied) associated: where an Image Texture node's Alpha output is unused its
colour is the straight colour times alpha, on the stored (still encoded) values, a byte
image's product truncated to bytes; where it is used, the straight colour (measured). The
export does the same (`associated`). Non-Color images and channel-packed or alpha-less
ones are read as they are. Blender's float pixels of a colour image are premultiplied and
linear; its byte pixels straight. The image's average alpha is kept for an Alpha output
read as a constant.

An image without pixels (a missing file, an unreadable one) is magenta (1, 0, 1), as
Cycles renders it, with one warning naming it.
"""
from dataclasses import dataclass

import numpy as np

MISSING_COLOR = (1.0, 0.0, 1.0)
ALPHA = 3  # the channel of read_image that is the alpha (1 where the image has none)

# Linear colour spaces of byte images, and the mathutils.Color method Blender converts
# them to scene linear with.
_LINEAR_SPACES = {
    "Linear Rec.709": "from_rec709_linear_to_scene_linear",
    "Linear Rec.2020": "from_rec2020_linear_to_scene_linear",
    "Linear CIE-XYZ D65": "from_xyz_d65_to_scene_linear",
    "ACEScg": "from_acescg_to_scene_linear",
    "ACES2065-1": "from_aces_to_scene_linear",
}


@dataclass
class ImagePixels:
    """One image as the engine takes it."""
    rgb: np.ndarray       # (height * width, 3) float32, row 0 at the bottom
    width: int
    height: int
    srgb_encoded: bool    # values sRGB-encoded (decoded after interpolation)
    missing: bool = False
    note: str = ""        # an approximation to report, or ""
    alpha_average: float = 1.0

    def linear(self):
        """(height * width, 3) float64 linear values."""
        rgb = self.rgb.astype(np.float64)
        return srgb_to_linear(rgb) if self.srgb_encoded else rgb

    def average(self, latitude_weighted=False):
        """Mean linear RGB; latitude_weighted: of an equirectangular environment, each row weighted by
        the solid angle it covers (the cosine of its latitude)."""
        rgb = self.linear()
        if not latitude_weighted:
            return rgb.mean(axis=0)
        latitude = (np.arange(self.height) + 0.5) / self.height * np.pi - np.pi / 2
        weights = np.repeat(np.cos(latitude), self.width)
        return (rgb * weights[:, None]).sum(axis=0) / weights.sum()


def srgb_to_linear(c):
    """The sRGB transfer function (the curve of Blender's and Cycles' sRGB)."""
    c = np.maximum(c, 0.0)
    return np.where(c < 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(c):
    """The inverse of srgb_to_linear."""
    c = np.maximum(c, 0.0)
    return np.where(c < 0.0031308, c * 12.92, 1.055 * c ** (1 / 2.4) - 0.055)


def _to_scene_linear_matrix(method):
    """3x3 matrix of a mathutils.Color conversion to scene linear (linear in its input)."""
    import mathutils
    columns = []
    for axis in np.eye(3):
        color = mathutils.Color(tuple(axis))
        columns.append(tuple(getattr(color, method)()))
    return np.array(columns).T


def _missing():
    return ImagePixels(np.array([MISSING_COLOR], np.float32), 1, 1, False, missing=True)


def read_image(image, associated=False, channel=None):
    """ImagePixels of a bpy Image (packed, external or generated); `associated`: its colour multiplied by
    its alpha if the image has straight alpha (an Image Texture whose Alpha output is unused); `channel`
    (0, 1, 2): that channel as grey (a Separate Color node's output, per point); ALPHA: the alpha as grey
    (linear, as Cycles reads an Alpha output)."""
    if channel == ALPHA:
        return _read_alpha(image)
    pixels = _read_image(image, associated)
    if channel is None:
        return pixels
    # On the stored values: interpolating a channel and decoding it equals separating after both.
    grey = np.ascontiguousarray(np.repeat(pixels.rgb[:, channel:channel + 1], 3, axis=1))
    return ImagePixels(grey, pixels.width, pixels.height, pixels.srgb_encoded, missing=pixels.missing,
                       note=pixels.note, alpha_average=pixels.alpha_average)


def _load(image):
    """(pixels (width * height, channels) float32, width, height) of a bpy Image, or None without pixels
    (no image, a missing or unreadable file). Reading the size loads the image."""
    if image is None:
        return None
    width, height = (int(s) for s in image.size[:2])
    channels = image.channels
    if width == 0 or height == 0 or channels == 0:
        return None
    pixels = np.empty(width * height * channels, dtype=np.float32)
    image.pixels.foreach_get(pixels)
    return pixels.reshape(-1, channels), width, height


def _alpha_of(image, pixels):
    """The straight alpha (n,) in [0, 1] of loaded pixels (NaN read as 0), or None where the image has none."""
    if pixels.shape[1] != 4 or image.alpha_mode == 'NONE':
        return None
    return np.clip(np.nan_to_num(pixels[:, 3], nan=0.0), 0.0, 1.0)


def _read_alpha(image):
    """ImagePixels of an image's alpha as grey: 1 where it has none (no alpha channel, alpha mode None),
    as Cycles' Alpha output; a missing image's is 1 (Cycles renders it opaque magenta)."""
    loaded = _load(image)
    if loaded is None:
        return ImagePixels(np.ones((1, 3), np.float32), 1, 1, False, missing=True)
    pixels, width, height = loaded
    alpha = _alpha_of(image, pixels)
    if alpha is None:
        alpha = np.ones(width * height, np.float32)
    grey = np.ascontiguousarray(np.repeat(alpha[:, None], 3, axis=1), dtype=np.float32)
    return ImagePixels(grey, width, height, False, alpha_average=float(alpha.mean()))


def alpha_matters(image):
    """Whether Cycles' alpha association changes the image's colour (a colour image with alpha)."""
    return (image.channels == 4 and not image.colorspace_settings.is_data
            and image.alpha_mode in ('STRAIGHT', 'PREMUL'))


def _read_image(image, associated):
    loaded = _load(image)
    if loaded is None:
        return _missing()
    pixels, width, height = loaded
    rgb = pixels[:, :3] if pixels.shape[1] >= 3 else np.repeat(pixels[:, :1], 3, axis=1)
    finite = np.isfinite(rgb)
    bad_note = "" if finite.all() else (f"{int((~finite.all(axis=1)).sum())} pixels of image '{image.name}' "
                                        "that are not finite (NaN or infinite) read as black")
    rgb = np.maximum(np.where(finite, rgb, 0.0), 0.0)
    alpha = _alpha_of(image, pixels)
    alpha_average = 1.0 if alpha is None else float(alpha.mean())
    premultiply = False
    if alpha is not None and alpha_matters(image):
        premultiply = associated
        if image.is_float:  # Blender's premultiplied linear pixels: back to the straight colour
            rgb = np.where(alpha[:, None] > 0, rgb / np.maximum(alpha, 1e-30)[:, None], 0.0)

    def associate(stored):
        """The stored (still encoded) values times alpha, as Cycles associates them (a byte image's
        product truncated to bytes, as Cycles stores it: measured)."""
        if not premultiply:
            return stored
        product = stored * alpha[:, None]
        return product if image.is_float else np.floor(product * 255.0 + 1e-4) / 255.0

    def pixels_of(values, encoded, note=""):
        return ImagePixels(np.ascontiguousarray(values, dtype=np.float32), width, height, encoded,
                           note="; ".join(n for n in (bad_note, note) if n), alpha_average=alpha_average)

    settings = image.colorspace_settings
    space = settings.name
    identity = _to_scene_linear_matrix(_LINEAR_SPACES["Linear Rec.709"])
    rec709_scene = np.allclose(identity, np.eye(3), atol=1e-6)
    if image.is_float and space == "sRGB" and not settings.is_data and rec709_scene:
        # Blender decoded them; Cycles interpolates the encoded values.
        return pixels_of(associate(linear_to_srgb(rgb.astype(np.float64))), True)
    if image.is_float or settings.is_data or space == "scene_linear":
        return pixels_of(associate(rgb), False)
    if space in _LINEAR_SPACES:
        matrix = _to_scene_linear_matrix(_LINEAR_SPACES[space])
        return pixels_of((associate(rgb) @ matrix.T).clip(0.0), False)
    note = "" if space == "sRGB" else f"colour space {space} of image '{image.name}' read as sRGB"
    if rec709_scene:
        return pixels_of(associate(rgb), True, note)
    # Scene linear is not Rec.709 (Blender 5's working space): decode here, then convert.
    linear = srgb_to_linear(associate(rgb).astype(np.float64))
    return pixels_of((linear @ identity.T).clip(0.0), False, note)

class ImageTable:
    """The images of one export in order of first use, each read once."""

    def __init__(self, report):
        self.report = report
        self._index_of = {}
        self.images = []

    def index(self, image, alpha_used=False, channel=None):
        """The image's index, its colour times its straight alpha as Cycles reads it where a node's Alpha
        output is unused; `alpha_used`: the colour as it is (a separate entry, if that differs); `channel`:
        one channel as grey (a separate entry)."""
        associated = not alpha_used
        key = None if image is None else (image.original.name_full, associated and alpha_matters(image), channel)
        if key not in self._index_of:
            pixels = read_image(image, associated, channel)
            if pixels.missing and image is None:
                self.report.warn("An Image or Environment Texture node has no image: it renders magenta, as in Cycles")
            elif pixels.missing:
                where = f" ({image.filepath})" if image.filepath else ""
                self.report.warn(f"Image '{image.name}'{where} could not be loaded: it renders magenta, as in Cycles")
            self._index_of[key] = len(self.images)
            self.images.append(pixels)
        return self._index_of[key]

    def add_table(self, *rows):
        """The index of a new linear image of the given rows (each a list of (r, g, b), row 0 first):
        a Color Ramp's table, which a program reads texel by texel."""
        rgb = np.asarray(rows, dtype=np.float32)
        height, width = rgb.shape[:2]
        return self.add_pixels(ImagePixels(rgb=rgb.reshape(-1, 3), width=width, height=height, srgb_encoded=False))

    def add_pixels(self, pixels):
        """The index of a new image of ImagePixels made by the export (a table, a baked world)."""
        self.images.append(pixels)
        return len(self.images) - 1

    def average(self, index, latitude_weighted=False):
        return self.images[index].average(latitude_weighted)

    def alpha_average(self, index):
        return self.images[index].alpha_average

    def note(self, index):
        return self.images[index].note

    def arrays(self, indices, native):
        """image_pixels and the image records of native.Scene holding the images `indices` (the
        ones textures use; images only averaged stay here), in that order."""
        images = [self.images[i] for i in indices]
        return dict(
            image_pixels=np.concatenate([i.rgb for i in images]) if images else np.zeros((0, 3), np.float32),
            images=native.records("image", [dict(width=i.width, height=i.height, srgb=int(i.srgb_encoded))
                                            for i in images]),
        )
