"""pytest set-up of the measurement tests: a `render` fixture running the real engine on a SceneSpec."""
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # the repository root, for `measure`

import adaptive_ppm_native as native  # noqa: E402  (the built module; a missing build fails loudly)


class Rendered:
    """Image and per-pixel maps of a renderer after its passes."""

    def __init__(self, renderer):
        h, w = renderer.height, renderer.width
        self.rgba = np.empty((h, w, 4), np.float32)
        renderer.image(self.rgba)
        self.image = self.rgba[..., :3]
        self.alpha, self.radius, self.count, self.s = (np.empty((h, w), np.float32) for _ in range(4))
        renderer.alpha(self.alpha)
        renderer.radius(self.radius)
        renderer.photon_count(self.count)
        renderer.s(self.s)
        self.stats = renderer.stats()


def _render(spec, size, passes, **settings):
    settings.setdefault("threads", 1)
    renderer = native.Renderer(spec.native_scene(), spec.native_camera(size, size), native.Settings(**settings))
    for _ in range(passes):
        renderer.run_pass()
    return Rendered(renderer)


@pytest.fixture
def render():
    """render(spec, size, passes, **settings) -> Rendered."""
    return _render
