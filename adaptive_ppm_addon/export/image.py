"""Images: a Blender image datablock to the float RGB pixels the engine samples.

Each image is read once per export and shared by every texture (and material) that uses
it. `image.pixels` holds, as measured on bpy 5.0.1:
- float images (EXR, HDR, 16-bit PNG, float generated images): scene-linear values,
  Blender having converted them from the image's colour space when loading;
- byte images: the file's encoded values / 255, in the image's colour space.
Non-Color (is_data) images are used as they are. Byte sRGB images are sent encoded and
decoded by the engine after interpolation, as Cycles keeps 8-bit sRGB images; byte images
in a linear colour space are converted with Blender's own matrices (mathutils.Color).
Alpha is ignored: the engine has no transparency (Cycles would use it only through an
Alpha socket or a Mix Shader).

An image without pixels (a missing file, an unreadable one) is magenta (1, 0, 1), as
Cycles renders it, with one warning naming it.
"""
from dataclasses import dataclass

import numpy as np

MISSING_COLOR = (1.0, 0.0, 1.0)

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

    def linear(self):
        """(height * width, 3) float64 linear values."""
        rgb = self.rgb.astype(np.float64)
        return srgb_to_linear(rgb) if self.srgb_encoded else rgb

    def average(self):
        return self.linear().mean(axis=0)


def srgb_to_linear(c):
    """The sRGB transfer function (the curve of Blender's and Cycles' sRGB)."""
    c = np.maximum(c, 0.0)
    return np.where(c < 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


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


def read_image(image):
    """ImagePixels of a bpy Image (packed, external or generated)."""
    if image is None:
        return _missing()
    width, height = (int(s) for s in image.size[:2])  # reading the size loads the image
    channels = image.channels
    if width == 0 or height == 0 or channels == 0:
        return _missing()
    pixels = np.empty(width * height * channels, dtype=np.float32)
    image.pixels.foreach_get(pixels)
    pixels = pixels.reshape(-1, channels)
    rgb = pixels[:, :3] if channels >= 3 else np.repeat(pixels[:, :1], 3, axis=1)
    rgb = np.ascontiguousarray(np.maximum(rgb, 0.0), dtype=np.float32)
    settings = image.colorspace_settings
    space = settings.name
    if image.is_float or settings.is_data or space == "scene_linear":
        return ImagePixels(rgb, width, height, False)
    identity = _to_scene_linear_matrix(_LINEAR_SPACES["Linear Rec.709"])
    if space in _LINEAR_SPACES:
        matrix = _to_scene_linear_matrix(_LINEAR_SPACES[space])
        return ImagePixels((rgb @ matrix.T.astype(np.float32)).clip(0.0).astype(np.float32), width, height, False)
    note = "" if space == "sRGB" else f"colour space {space} of image '{image.name}' read as sRGB"
    if np.allclose(identity, np.eye(3), atol=1e-6):
        return ImagePixels(rgb, width, height, True, note=note)
    # Scene linear is not Rec.709 (Blender 5's working space): decode here, then convert.
    linear = srgb_to_linear(rgb.astype(np.float64)) @ identity.T
    return ImagePixels(linear.clip(0.0).astype(np.float32), width, height, False, note=note)


class ImageTable:
    """The images of one export in order of first use, each read once."""

    def __init__(self, report):
        self.report = report
        self._index_of = {}
        self.images = []

    def index(self, image):
        key = None if image is None else image.original.name_full
        if key not in self._index_of:
            pixels = read_image(image)
            if pixels.missing and image is None:
                self.report.warn("An Image Texture node has no image: it renders magenta, as in Cycles")
            elif pixels.missing:
                where = f" ({image.filepath})" if image.filepath else ""
                self.report.warn(f"Image '{image.name}'{where} could not be loaded: it renders magenta, as in Cycles")
            self._index_of[key] = len(self.images)
            self.images.append(pixels)
        return self._index_of[key]

    def average(self, index):
        return self.images[index].average()

    def note(self, index):
        return self.images[index].note

    def arrays(self, indices):
        """image_pixels and image_info of native.Scene holding the images `indices` (the ones
        textures use; images only averaged stay here), in that order."""
        images = [self.images[i] for i in indices]
        return dict(
            image_pixels=np.concatenate([i.rgb for i in images]),
            image_info=np.array([[i.width, i.height, int(i.srgb_encoded)] for i in images], np.int32),
        )
