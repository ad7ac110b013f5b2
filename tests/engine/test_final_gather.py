"""If these fail, final gathering (indirect_light 'FINAL_GATHER') counts a light path twice or not at all
(the visible point's caustic photons against the final-gather point's photons), its radius does not follow
its schedule, or it is allowed where it cannot work. The closed forms it must meet are the other engine
tests' (the direct_light fixture's "FINAL_GATHER" mode: furnaces, analytic lights, lobe scenes)."""
import numpy as np
import pytest

from ppm_testlib import (SceneBuilder, box_inward, camera, centered_quad, check_against_reference, frame_looking, ppm,
                         read_map, render_seeds, run, uv_sphere)

RES = (24, 24)


def lit_box(glass_sphere):
    """A closed diffuse box lit by an emissive quad under its ceiling, with a glass sphere or without."""
    b = SceneBuilder()
    white = b.material("DIFFUSE", color=(0.7, 0.7, 0.7))
    lamp = b.material("DIFFUSE", color=(0.0, 0.0, 0.0), emission=(10.0, 10.0, 10.0))
    b.meshes(box_inward((-1, -1, -1), (1, 1, 1)), white)
    b.mesh(*centered_quad((0, 0.98, 0), (0.3, 0, 0), (0, 0, -0.3)), lamp)
    if glass_sphere:
        b.mesh(*uv_sphere((0, -0.55, 0), 0.4, 48, 24), b.material("GLASS", color=(1, 1, 1), ior=1.5))
    return b.build()


def cam():
    return camera(frame_looking((0, 0, 0.95), (0, 0, -1)), RES, scale=1.0)


def test_visible_points_gather_only_caustic_photons():
    # Without glass no photon is a caustic: the visible points gather none (all indirect light comes
    # through the final gather), while the same scene's visible points gather photons without it.
    # With a glass sphere the caustic photons (light through the glass onto the floor) are gathered.
    diffuse = lit_box(glass_sphere=False)
    _, fg = run(diffuse, cam(), 3, direct_light="SAMPLED", indirect_light="FINAL_GATHER", photons_per_pass=20000)
    _, photons = run(diffuse, cam(), 3, direct_light="SAMPLED", photons_per_pass=20000)
    assert read_map(fg, "photon_count").max() == 0
    assert read_map(photons, "photon_count").min() > 0
    assert fg.stats()["final_gather_rays"] > 0 and photons.stats()["final_gather_rays"] == 0
    _, glass = run(lit_box(glass_sphere=True), cam(), 3, direct_light="SAMPLED", indirect_light="FINAL_GATHER",
                   photons_per_pass=20000)
    assert read_map(glass, "photon_count").max() > 0


def test_a_scene_without_caustics_probes_no_coverage_after_its_first_pass():
    # The coverage of the gather disks divides the visible points' own photons: with final gathering
    # and no caustic photons, only the first pass (before any photon is known) probes it.
    r = ppm.Renderer(lit_box(glass_sphere=False), cam(),
                     ppm.Settings(indirect_light="FINAL_GATHER", photons_per_pass=20000))
    assert r.run_pass()
    first = r.stats()["coverage_rays"]
    for _ in range(3):
        assert r.run_pass()
    assert first > 0 and r.stats()["coverage_rays"] == first


def test_the_final_gather_radius_follows_its_schedule():
    # Pass 1: twice the median starting radius (here the world radius every visible point starts at);
    # then r_{i+1}^2 = r_i^2 (i + 2/3) / (i + 1), whatever the photons found (Knaus and Zwicker 2011).
    r = ppm.Renderer(lit_box(glass_sphere=False), cam(),
                     ppm.Settings(indirect_light="FINAL_GATHER", photons_per_pass=5000, initial_radius=0.05))
    radii = []
    for _ in range(6):
        assert r.run_pass()
        radii.append(r.stats()["final_gather_radius"])
    expected = [0.1]
    for i in range(1, 6):
        expected.append(expected[-1] * np.sqrt((i + 2 / 3) / (i + 1)))
    # (The pixels keep their radii in float32: the start is 0.05^2 rounded to float, 1e-8 off.)
    np.testing.assert_allclose(radii, expected, rtol=1e-7)


def test_final_gathering_needs_sampled_direct_light():
    with pytest.raises(ValueError, match="FINAL_GATHER' needs direct_light 'SAMPLED'"):
        ppm.Renderer(lit_box(glass_sphere=False), cam(),
                     ppm.Settings(direct_light="PHOTONS", indirect_light="FINAL_GATHER"))
    with pytest.raises(ValueError, match="indirect_light must be 'PHOTONS' or 'FINAL_GATHER'"):
        ppm.Settings(indirect_light="PATHS").validate()


def test_without_bounces_final_gathering_traces_nothing():
    # Max bounces 0 is direct light only: no final-gather rays, and the image is sampled direct light's.
    scene = lit_box(glass_sphere=False)
    fg_image, fg = run(scene, cam(), 2, indirect_light="FINAL_GATHER", max_bounces=0)
    image, _ = run(scene, cam(), 2, max_bounces=0)
    assert fg.stats()["final_gather_rays"] == 0
    np.testing.assert_array_equal(fg_image, image)


# ---------------------------------------------------------------- spherical furnaces

RHO = np.array([0.3, 0.5, 0.7])     # enclosure albedo per channel (catches channel mix-ups)
LE = np.array([1.0, 1.0, 1.0])      # enclosure emission, radiance
L_EXPECTED = LE / (1 - RHO)         # L = Le + rho L everywhere inside a closed enclosure
FURNACE_RES = 32
SEEDS = (1, 2, 3, 4)
PASSES = 24
PHOTONS = 40000
PRINCIPLED = [dict(kind=ppm.LOBE_SPECULAR, color=(0.04,) * 3, roughness=None, ior=1.5),
              dict(kind=ppm.LOBE_DIFFUSE, color=(1.0, 1.0, 1.0), layer=0)]


def spherical_furnace(kind, ior=1.5, roughness=0.0):
    """A closed sphere of radius 1.5 emitting LE and reflecting RHO, with a lossless white sphere of
    `kind` inside. A sphere has no edge: the photons within chord distance r of a point on it cover
    exactly pi r^2 (the cap of height h has area 2 pi R h = pi r^2), so the kernel reads the uniform
    field without bias; the facets (256 x 128) change that area by less than 1e-4."""
    b = SceneBuilder()
    wall = b.material("DIFFUSE", color=RHO, emission=LE)
    positions, triangles = uv_sphere((0, 0, 0), 1.5, 256, 128)
    b.mesh(positions, triangles[:, ::-1].copy(), wall)  # facing inward
    if kind is not None:
        lobes = None
        if kind == "PRINCIPLED":
            lobes = [dict(row, roughness=roughness) if row["kind"] == ppm.LOBE_SPECULAR else row for row in PRINCIPLED]
            kind = "DIFFUSE"
        inner = b.material(kind, color=(1.0, 1.0, 1.0), ior=ior, roughness=roughness, lobes=lobes)
        b.mesh(*uv_sphere((0, 0, -0.2), 0.45, 128, 64), inner)
    return b.build()


@pytest.mark.parametrize("kind,roughness", [(None, 0.0), ("MIRROR", 0.0), ("GLASS", 0.0), ("GLASS", 0.5),
                                            ("GLOSSY", 0.05), ("GLOSSY", 0.5), ("PRINCIPLED", 0.2),
                                            ("PRINCIPLED", 1.0)])
def test_spherical_furnace_is_uniform_with_final_gathering(kind, roughness):
    # The field is Le / (1 - rho) everywhere, on the inner sphere too: a light path counted by both the
    # visible point's caustic photons and the final gather (or by neither) moves it. The mirror, smooth
    # glass and sharp glossy sphere send the final-gather paths through themselves and make caustic
    # photons; the rough glossy and the Principled sphere split between the two kinds; rough glass
    # never gathers. Every pixel counts (nothing has an edge). Tolerances: check_against_reference
    # (5.5 sigma per pixel, 4.5 sigma globally, sigma from 4 seeds).
    ior = {"GLOSSY": 1.45, "MIRROR": 1.0}.get(kind, 1.5)
    scene = spherical_furnace(kind, ior, roughness)
    cam = camera(frame_looking((0, 0, 1.1), (0, 0, -1)), (FURNACE_RES, FURNACE_RES))
    # Smooth glass focuses light onto the wall and shows that caustic through itself again (paths
    # specular-diffuse-specular): the final gather's kernel blurs the caustic where its rays, focused
    # by the same glass, land, a bias in proportion to its radius (measured on the mean: -0.42% at a
    # final-gather radius of 0.08, 6 sigma; within the noise at 0.04 and 0.02). It starts at half the radius.
    initial_radius = 0.02 if (kind, roughness) == ("GLASS", 0.0) else 0.04
    imgs, r = render_seeds(scene, cam, PASSES, SEEDS, photons_per_pass=PHOTONS, max_bounces=64, threads=0,
                           direct_light="FINAL_GATHER", alpha_mode="FIXED", alpha=2 / 3,
                           initial_radius=initial_radius)
    assert r.stats()["final_gather_rays"] > 0
    ref = np.broadcast_to(L_EXPECTED, imgs.shape[1:])
    mask = np.ones((FURNACE_RES, FURNACE_RES), bool)
    # Behind glass the caustic photons focus: a few pixels' noise is heavy-tailed, which the 5x5 pooled
    # variance underestimates (measured: the same pixel 9-13% low over seeds 1-4 with sampled direct light
    # and no final gathering; rough glass passes up to twice a photon's power, test_furnace's rough glass).
    # There the mean over the image only.
    check_against_reference(imgs, ref, ref, mask, what=f"spherical furnace, {kind} {roughness}",
                            per_pixel=kind != "GLASS")
