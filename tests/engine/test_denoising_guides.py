"""If this fails, the denoiser's guides take their extra paths in the wrong pixels, or gain nothing by
them: Renderer.denoising_features traces `samples` paths per pixel, and `varying_samples` in all
where those paths disagree (edges, glass), which must leave every other pixel as it was and bring the
varying ones nearer to a guide of many paths."""
import numpy as np
import pytest

import adaptive_ppm_native as ppm
from adaptive_ppm_native import scenes

SIZE = 64


@pytest.fixture(scope="module")
def renderer():
    spec = scenes.cornell_box()  # flat walls, the boxes' and the sphere's edges, a glass sphere
    return ppm.Renderer(spec.native_scene(), spec.native_camera(SIZE, SIZE), ppm.Settings(threads=0))


def _guides(renderer, samples, varying_samples=0):
    albedo, normal = np.zeros((SIZE, SIZE, 3), np.float32), np.zeros((SIZE, SIZE, 3), np.float32)
    renderer.denoising_features(albedo, normal, samples=samples, varying_samples=varying_samples)
    return np.concatenate([albedo, normal], axis=-1).astype(np.float64)


def test_more_paths_go_only_to_the_pixels_whose_paths_disagree(renderer):
    plain, adaptive, many = _guides(renderer, 16), _guides(renderer, 16, 128), _guides(renderer, 1024)
    changed = (plain != adaptive).any(axis=-1)
    # Some pixels took more (edges, the glass), most did not (the walls' insides).
    assert 0.01 < changed.mean() < 0.5, changed.mean()
    # Those that did are nearer the many-path guide: 8 times the paths, a few times less squared
    # error (the 1024-path guide's own noise is an eighth of the 128's).
    error_plain = np.sqrt(((plain[changed] - many[changed]) ** 2).mean())
    error_adaptive = np.sqrt(((adaptive[changed] - many[changed]) ** 2).mean())
    assert error_adaptive < np.sqrt(0.4) * error_plain, (error_adaptive, error_plain)
    # Those that did not are guides whose 16 paths agreed: the many-path guide is nearly the same
    # there. Only an edge that covers so little of a pixel that no path of 16 met it is missed.
    missed = np.abs(adaptive[~changed] - many[~changed]).max(axis=-1) > 0.02
    assert missed.mean() < 0.02, missed.mean()
    assert np.sqrt(((adaptive[~changed] - many[~changed]) ** 2).mean()) < 0.1 * error_plain


def test_varying_samples_at_most_samples_changes_nothing(renderer):
    plain = _guides(renderer, 16)
    for varying in (0, 8, 16):
        np.testing.assert_array_equal(_guides(renderer, 16, varying), plain)
    with pytest.raises(ValueError, match="varying_samples"):
        _guides(renderer, 16, -1)


@pytest.mark.parametrize("brightness", [1.0, 313.7, 4871.3])  # (313.7 and 4871.3: not sums exact in float)
def test_a_bright_flat_world_seen_directly_takes_no_extra_paths(brightness):
    # The world seen directly counts as albedo at its radiance: a spread found in float from sums of
    # squares of such values would be rounding, and send every such pixel the extra paths for nothing.
    import ppm_testlib as lib
    builder = lib.SceneBuilder()
    builder.mesh(*lib.centered_quad((0, 0, 5), (1, 0, 0), (0, 1, 0)), builder.material())  # behind the camera
    builder.world = (brightness, 0.5 * brightness, 0.25 * brightness)
    camera = lib.camera(lib.frame_looking((0, 0, 0), (0, 0, -1)), (SIZE, SIZE))
    renderer = ppm.Renderer(builder.build(), camera, ppm.Settings(threads=0))
    plain, adaptive = _guides(renderer, 16), _guides(renderer, 16, 128)
    assert plain[..., 0].min() > 0.99 * brightness  # the world fills the view
    np.testing.assert_array_equal(adaptive, plain)
