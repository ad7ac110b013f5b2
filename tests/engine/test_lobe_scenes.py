"""If these fail, a material that mixes a delta lobe with a smooth one counts the light behind it twice, glass of
index 1 leaves black or NaN pixels, or a point light seen through rough glass is lost (found by a review of the
lobe engine; each case rendered its wrong value before the fix)."""
import numpy as np
import pytest

from ppm_testlib import SceneBuilder, camera, centered_quad, frame_looking, ppm, run, translation

CAMERA = camera(frame_looking((0, 0, 2), (0, 0, -1)), (16, 16))


def pane_in_front_of_an_emitter(pane_lobes, emission=1.0):
    """A 2 m pane at z = 0 with the given lobes, seen from above, before a black emitter of radiance
    `emission` at z = -1 that fills the view: nothing else lights or reflects anything."""
    b = SceneBuilder()
    b.mesh(*centered_quad((0, 0, 0), (2, 0, 0), (0, 2, 0)), b.material(lobes=pane_lobes))
    b.mesh(*centered_quad((0, 0, -1), (5, 0, 0), (0, 5, 0)),
           b.material("DIFFUSE", color=(0, 0, 0), emission=(emission,) * 3))
    return b.build()


@pytest.mark.parametrize("direct_light", ["SAMPLED", "PHOTONS"])
def test_a_transparent_mix_passes_half_the_light_once(direct_light):
    # Mix 0.5 of a Transparent BSDF (glass of index 1: a delta pass) and a sharp Glossy (continued by the
    # camera path): the emitter behind shows at exactly half its radiance through the transparent half; the
    # glossy half reflects the black above. The delta direction must be counted by the continuation only, not
    # also by the smooth lobe's direct-light sample (which gave 0.98). Seeds' spread: 5 sigma.
    rows = [dict(kind=ppm.LOBE_GLASS, weight=(0.5,) * 3, color=(1, 1, 1), tint=(1, 1, 1), ior=1.0),
            dict(kind=ppm.LOBE_GLOSSY, weight=(0.5,) * 3, color=(1, 1, 1), roughness=0.2)]
    means = [run(pane_in_front_of_an_emitter(rows), CAMERA, 16, photons_per_pass=2000, direct_light=direct_light,
                 seed=seed)[0][4:12, 4:12, :3].mean() for seed in range(4)]
    error = np.std(means, ddof=1) / 2
    assert abs(np.mean(means) - 0.5) <= 5 * error + 1e-3, (means, error)


def test_rough_glass_of_index_one_passes_light_straight():
    # Glass of index 1 bends and reflects nothing at any roughness: the emitter behind shows unchanged, with no
    # NaN (its refraction half vector is undefined; it rendered 0.15 with NaN pixels).
    rows = [dict(kind=ppm.LOBE_GLASS, color=(1, 1, 1), tint=(1, 1, 1), ior=1.0, roughness=0.5)]
    image, _ = run(pane_in_front_of_an_emitter(rows), CAMERA, 4, photons_per_pass=2000, seed=3)
    assert not np.isnan(image).any()
    np.testing.assert_allclose(image[4:12, 4:12, :3], 1.0, rtol=1e-5)


def test_a_point_light_behind_rough_glass_shows_through_it():
    # A frosted pane (rough glass 0.3) with a point light 0.5 m behind it, seen from in front: its glow comes
    # through the pane (light samples on the far side of a rough glass surface). Without them only the floor lit
    # behind showed (0.085 at the centre against about 20); the same light with a small radius (found by BSDF
    # samples too) must agree within the seeds' noise.
    def scene(radius):
        b = SceneBuilder()
        b.mesh(*centered_quad((0, 0, 0), (2, 0, 0), (0, 2, 0)),
               b.material(lobes=[dict(kind=ppm.LOBE_GLASS, color=(1, 1, 1), tint=(1, 1, 1), ior=1.5, roughness=0.3)]))
        b.mesh(*centered_quad((0, 0, -3), (3, 0, 0), (0, 3, 0)), b.material("DIFFUSE", color=(0.5, 0.5, 0.5)))
        b.light("POINT", translation((0, 0, -0.5)), 100.0, radius=radius)
        return b.build()
    glow = {radius: [run(scene(radius), CAMERA, 32, photons_per_pass=5000, seed=seed)[0][6:10, 6:10, :3].mean()
                     for seed in range(6)] for radius in (0.0, 0.02)}
    point, sphere = np.array(glow[0.0]), np.array(glow[0.02])
    error = np.hypot(point.std(ddof=1), sphere.std(ddof=1)) / np.sqrt(len(point))
    assert point.mean() > 5.0, glow
    assert abs(point.mean() - sphere.mean()) <= 5 * error, (glow, error)
