"""If these fail, a pass ended early by finish_pass() (the engine's time limit inside a pass)
is lost, or kept with the wrong normalisation (the image then has the wrong brightness), or the
request leaks into the passes after it."""

import numpy as np

from ppm_testlib import assert_valid_render, check_against_reference, pass_in_background, ppm, read_image
from test_analytic_lights import FIXED, R0, RES, SEEDS, point_light_case, reference_band, view_camera

BATCH = 1 << 18  # photons per batch (renderer.cpp kPhotonBatch): a pass ends at a batch boundary
PASSES = 8


def test_passes_ended_after_one_batch_match_the_analytic_irradiance():
    # Passes of 16 batches, each ended after its first: the image must be that of 8 passes of one
    # batch each. Normalised by the photons of a whole pass instead, it would be 16 times too dark.
    # (Direct light from photons: sampled, the plane's light would not depend on them.)
    builder, irradiance = point_light_case()
    scene = builder.build()
    images = []
    for seed in SEEDS:
        r = ppm.Renderer(scene, view_camera(), ppm.Settings(photons_per_pass=16 * BATCH, initial_radius=R0,
                                                            threads=0, seed=seed, direct_light="PHOTONS",
                                                            **FIXED))
        for n in range(1, PASSES + 1):
            r.finish_pass()  # before the pass: it holds until the next pass ends
            assert r.run_pass(), "a pass ended early is kept"
            assert r.stats()["photons_emitted"] == n * BATCH
        assert r.passes == PASSES
        image = read_image(r)
        assert_valid_render(r, image)
        images.append(image[..., :3])
    _, lo, hi = reference_band(irradiance)
    check_against_reference(np.array(images), lo, hi, np.ones((RES, RES), bool), what="passes ended early")


def test_the_request_ends_only_the_pass_it_reaches():
    builder, _ = point_light_case()
    photons = 3 * BATCH + 5
    r = ppm.Renderer(builder.build(), view_camera(), ppm.Settings(photons_per_pass=photons, threads=0))
    r.finish_pass()
    assert r.run_pass() and r.stats()["photons_emitted"] == BATCH
    assert r.run_pass() and r.stats()["photons_emitted"] == BATCH + photons, "the next pass is whole"
    # A request for a pass that ends in its last batch changes nothing.
    one_batch = ppm.Renderer(builder.build(), view_camera(), ppm.Settings(photons_per_pass=BATCH // 2, threads=0))
    one_batch.finish_pass()
    assert one_batch.run_pass() and one_batch.stats()["photons_emitted"] == BATCH // 2


def test_finish_pass_from_another_thread_ends_a_running_pass():
    # A billion photons: minutes on any machine, so the pass is running when finish_pass() comes.
    builder, _ = point_light_case()
    r = ppm.Renderer(builder.build(), view_camera(), ppm.Settings(photons_per_pass=10**9, threads=0))
    returned = pass_in_background(r, r.finish_pass)
    emitted = r.stats()["photons_emitted"]
    assert returned is True and r.passes == 1
    assert 0 < emitted < 10**9 and emitted % BATCH == 0
    assert_valid_render(r)
    assert read_image(r)[..., :3].mean() > 0
