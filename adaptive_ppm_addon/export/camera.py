"""Camera: Blender camera fields and render resolution to native.Camera keywords."""
import numpy as np

from .report import ExportError


def render_size(render):
    """Pixel size of the full frame after the resolution percentage (integer division, as Blender)."""
    return (render.resolution_x * render.resolution_percentage // 100,
            render.resolution_y * render.resolution_percentage // 100)


def border_crop(render, width, height):
    """(x_min, y_min, x_max, y_max) in pixels, row 0 = top, max exclusive; None without a border.

    Blender truncates border fractions times the frame size (its y runs up from the bottom).
    """
    if not render.use_border:
        return None
    x_min, x_max = int(render.border_min_x * width), int(render.border_max_x * width)
    y_min_up, y_max_up = int(render.border_min_y * height), int(render.border_max_y * height)
    if x_max <= x_min or y_max_up <= y_min_up:
        return None
    return (x_min, height - y_max_up, x_max, height - y_min_up)


def _unscaled(matrix_world):
    """The camera matrix with its scale removed: Cycles ignores camera object scale."""
    matrix = np.array(matrix_world, dtype=np.float64)
    for axis in range(3):
        length = np.linalg.norm(matrix[:3, axis])
        if length == 0.0 or not np.isfinite(length):
            raise ExportError("The active camera has a zero or invalid scale")
        matrix[:3, axis] /= length
    return matrix


def export_camera(scene, camera_object, report, crop=None):
    """native.Camera keyword arguments for the scene's active camera."""
    if camera_object is None:
        raise ExportError("The scene has no active camera: add one and set it as Scene > Camera")
    if camera_object.type != 'CAMERA':
        raise ExportError(f"The active camera '{camera_object.name}' is not a camera object")
    camera = camera_object.data
    render = scene.render
    width, height = render_size(render)
    if width <= 0 or height <= 0:
        raise ExportError(f"The render resolution {width}x{height} is empty")
    matrix = _unscaled(camera_object.matrix_world)
    projection = 'ORTHOGRAPHIC' if camera.type == 'ORTHO' else 'PERSPECTIVE'
    if camera.type == 'PANO':
        report.approximate('Camera', camera.name, "panoramic camera rendered as perspective")
    keywords = dict(
        matrix_world=matrix.astype(np.float32),
        resolution=(width, height),
        projection=projection,
        lens=float(camera.lens),
        sensor_width=float(camera.sensor_width),
        sensor_height=float(camera.sensor_height),
        sensor_fit=camera.sensor_fit,
        ortho_scale=float(camera.ortho_scale),
        shift_x=float(camera.shift_x),
        shift_y=float(camera.shift_y),
        clip_start=float(camera.clip_start),
        clip_end=float(camera.clip_end),
        pixel_aspect=(float(render.pixel_aspect_x), float(render.pixel_aspect_y)),
        crop=crop,
    )
    keywords.update(_depth_of_field(camera, matrix, projection))
    return keywords


def _depth_of_field(camera, matrix, projection):
    dof = camera.dof
    if not dof.use_dof:
        return {}
    fstop = max(float(dof.aperture_fstop), 1e-5)
    # Cycles' aperture: lens / (2 f-stop) for perspective (lens in mm, result in m), 1 / (2 f-stop) ortho.
    aperture = 1.0 / (2.0 * fstop) if projection == 'ORTHOGRAPHIC' else camera.lens * 1e-3 / (2.0 * fstop)
    focus = float(dof.focus_distance)
    if dof.focus_object is not None:
        view_axis = -matrix[:3, 2]
        offset = np.array(dof.focus_object.matrix_world.translation) - matrix[:3, 3]
        focus = float(abs(np.dot(offset, view_axis)))
    return dict(aperture_radius=float(aperture), focus_distance=max(focus, 1e-6))
