"""The 3D viewport's view as native.Camera keywords: what the region shows, from its own
view and projection matrices (perspective, orthographic, or the camera view with its zoom
and offset), its size in pixels and its clipping planes.

A projection matrix of Blender's viewport (OpenGL convention) is
    perspective:  P00 = 2n/(r-l), P02 = (r+l)/(r-l), P11 = 2n/(t-b), P12 = (t+b)/(t-b),
                  P22 = -(f+n)/(f-n), P23 = -2fn/(f-n)
    orthographic: P00 = 2/(r-l), P03 = -(r+l)/(r-l), P11 = 2/(t-b), P13 = -(t+b)/(t-b),
                  P22 = -2/(f-n), P23 = -(f+n)/(f-n)
It maps onto a camera with a horizontal sensor fit: the image plane's half width at unit
depth is 1/P00 (lens 1, sensor 2/P00) or its full width 2/P00 (ortho scale), and the
off-centre window is a shift in units of that width.
"""
import numpy as np

from .report import ExportError


def view_camera_keywords(width, height, view_matrix, window_matrix):
    """native.Camera keywords for a region of width x height pixels showing the view
    `view_matrix` (world to view) through the projection `window_matrix`."""
    if width <= 0 or height <= 0:
        raise ExportError(f"The viewport region {width}x{height} is empty")
    view = np.array(view_matrix, dtype=np.float64)
    projection = np.array(window_matrix, dtype=np.float64)
    if not (np.isfinite(view).all() and np.isfinite(projection).all()):
        raise ExportError("The viewport's view matrix is not finite")
    camera_to_world = np.linalg.inv(view)
    p = projection
    keywords = dict(resolution=(int(width), int(height)), sensor_fit='HORIZONTAL', pixel_aspect=(1.0, 1.0),
                    crop=None)
    if p[3, 3] == 0.0:  # perspective
        near, far = p[2, 3] / (p[2, 2] - 1.0), p[2, 3] / (p[2, 2] + 1.0)
        keywords.update(projection='PERSPECTIVE', lens=1.0, sensor_width=2.0 / p[0, 0],
                        sensor_height=2.0 / p[1, 1], ortho_scale=1.0,
                        shift_x=p[0, 2] / 2.0, shift_y=p[1, 2] * p[0, 0] / (2.0 * p[1, 1]),
                        clip_start=near, clip_end=far)
    else:
        near, far = (p[2, 3] + 1.0) / p[2, 2], (p[2, 3] - 1.0) / p[2, 2]
        if near < 0.0:
            # Blender's orthographic views see behind the view origin (near is -clip_end / 2):
            # move the camera back so that everything starts at depth 0.
            camera_to_world = camera_to_world.copy()
            camera_to_world[:3, 3] += camera_to_world[:3, 2] * (-near)
            near, far = 0.0, far - near
        keywords.update(projection='ORTHOGRAPHIC', lens=50.0, sensor_width=36.0, sensor_height=24.0,
                        ortho_scale=2.0 / p[0, 0],
                        shift_x=-p[0, 3] / 2.0, shift_y=-p[1, 3] * p[0, 0] / (2.0 * p[1, 1]),
                        clip_start=near, clip_end=far)
    keywords["matrix_world"] = camera_to_world.astype(np.float32)
    for name in ("lens", "sensor_width", "sensor_height", "ortho_scale", "shift_x", "shift_y",
                 "clip_start", "clip_end"):
        keywords[name] = float(keywords[name])
    return keywords
