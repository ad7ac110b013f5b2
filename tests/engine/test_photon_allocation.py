"""If these fail, the photons of a pass are not shared among emitters by what their photons bring to the visible
points (photon_allocation.cpp), or the sharing changes the image's expectation (a photon's power not divided by
the share it was emitted with)."""
import math

import numpy as np

from ppm_testlib import SceneBuilder, box_outward, camera, centered_quad, frame_looking, ppm, read_image, translation

RES = (32, 24)
PASSES = 4
PHOTONS = 20000


def scene(boxed_light=True):
    """A floor lit by a point light, and (boxed_light) a second light of the same power shut in a closed cube
    beside it: none of its photons can reach a point the camera sees. The cube floats 0.3 above the floor, more
    than the gather radius (0.1): resting on it, its photons on the inside of its bottom face would be gathered
    by the floor's points around it (a thin-wall leak of every photon map, gone as the radius shrinks)."""
    b = SceneBuilder()
    grey = b.material("DIFFUSE", color=(0.6, 0.6, 0.6))
    b.mesh(*centered_quad((0, 0, 0), (2, 0, 0), (0, 2, 0)), grey)
    b.meshes(box_outward((1.0, 1.0, 0.3), (1.6, 1.6, 0.9)), grey)
    b.light("POINT", translation((-0.3, -0.2, 1.5)), 60.0)
    if boxed_light:
        b.light("POINT", translation((1.3, 1.3, 0.6)), 60.0)
    return b.build()


def render(s, seed, passes=PASSES):
    cam = camera(frame_looking((0, -3.0, 3.0), (0, 0.9, -1.0)), RES)
    r = ppm.Renderer(s, cam, ppm.Settings(direct_light="PHOTONS", photons_per_pass=PHOTONS, seed=seed,
                                          alpha_mode="FIXED", alpha=2 / 3, initial_radius=0.1))
    emitted, used = [], []  # per emitter, over the passes so far, after each pass
    for _ in range(passes):
        assert r.run_pass()
        emitted.append(r.stats()["photons_per_emitter"].astype(np.float64))
        used.append(r.stats()["photons_used_per_emitter"].astype(np.float64))
    return read_image(r)[..., :3], np.array(emitted), np.array(used)


def test_an_emitter_whose_photons_no_visible_point_gathers_keeps_a_small_share():
    _, emitted, used = render(scene(), seed=1)
    free, boxed = 0, 1
    per_pass = np.diff(emitted, axis=0, prepend=0)
    # Pass 1 shares by the power each sends into the scene: equal lights, equal halves (binomial, 5 sigma).
    assert per_pass[0].sum() == PHOTONS
    assert abs(per_pass[0][boxed] - PHOTONS / 2) <= 5 * math.sqrt(PHOTONS / 4), per_pass[0]
    # No photon of the boxed light is ever gathered; the free light's are.
    assert used[-1][boxed] == 0 and used[-1][free] > 0, used[-1]
    # Pass k + 1 shares by 0.9 a sqrt((used + 1) / (emitted + 2)), normalized, + 0.1 a, normalized (a: the power
    # into the scene, equal here), from the counts after pass k: the boxed light's count follows that share
    # within 5 binomial sigma.
    for k in range(1, PASSES):
        adaptive = np.sqrt((used[k - 1] + 1) / (emitted[k - 1] + 2))
        share = 0.9 * adaptive[boxed] / adaptive.sum() + 0.1 * 0.5
        assert share < 0.2, share  # the boxed light's photons move to the free one
        sigma = math.sqrt(PHOTONS * share * (1 - share))
        assert abs(per_pass[k][boxed] - PHOTONS * share) <= 5 * sigma, (k, per_pass[k], share)


def test_the_sharing_leaves_the_image_unbiased():
    # The boxed light adds nothing the camera can see, so the scene with it and the scene without it have the
    # same expected image; with it, the free light's photons are shared 50% in pass 1 and ~90% later, and each
    # carries its power over its share. The mean over the image of 4 seeds each: within 5 standard errors of
    # the difference (the seeds' spread), so a photon power off by its share (factor 1.7) fails by far.
    with_box = np.array([render(scene(True), seed)[0].mean() for seed in (1, 2, 3, 4)])
    without = np.array([render(scene(False), seed)[0].mean() for seed in (11, 12, 13, 14)])
    se = math.sqrt(with_box.var(ddof=1) / 4 + without.var(ddof=1) / 4)
    assert abs(with_box.mean() - without.mean()) <= 5 * se + 1e-6, (with_box, without, se)
