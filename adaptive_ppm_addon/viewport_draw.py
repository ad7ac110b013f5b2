"""Drawing the Rendered viewport's image with Blender's gpu module (Blender 3.4 to 5.x; no bgl).

The image is scene-linear and premultiplied: it is drawn through the engine's display-space
shader, so Blender's colour management (view transform, look, exposure) applies as for Cycles.
"""
import gpu
from gpu_extras.presets import draw_texture_2d


class ImageDrawer:
    """Draws one viewport's latest image; its texture is uploaded again only for a new image."""

    def __init__(self):
        self._texture = None
        self._image = None

    def draw(self, engine, scene, image, width, height):
        """Draw `image` ((rows, columns, 4) float32, rows bottom-up) over width x height pixels
        of the region (a coarse first image is scaled up)."""
        if image is not self._image:
            rows, columns = image.shape[:2]
            buffer = gpu.types.Buffer('FLOAT', rows * columns * 4, image.reshape(-1))
            self._texture = gpu.types.GPUTexture((columns, rows), format='RGBA16F', data=buffer)
            self._image = image
        gpu.state.blend_set('ALPHA_PREMULT')
        engine.bind_display_space_shader(scene)
        draw_texture_2d(self._texture, (0, 0), width, height)
        engine.unbind_display_space_shader()
        gpu.state.blend_set('NONE')
