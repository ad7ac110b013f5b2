"""If this fails, `farm --still-split K` merges its parts wrongly (not weighted by the photons each
emitted), renders finished parts again or reuses them under --overwrite, rewrites a merged still
that exists, or accepts options it cannot honour. The farm runs for real: a LocalCluster of two
worker processes (test_farm.py has the frames and the faults)."""
import json

import bpy
import numpy as np
import pytest

from test_farm import _farm, _save_animated_cornell_box

pytest.importorskip("distributed")

from adaptive_ppm_addon.cli import still_merge  # noqa: E402

OPTIONS = ["--frame", "1", "--passes", "2", "--resolution", "16x16", "--no-png", "--seed", "5"]
# The merged pixel is float32(sum w_i p_i / sum w_i), the sums in float64 of float32 parts: at most
# half a float32 ulp from the float64 value, 2^-24 of it relative; 2^-23 leaves room for the
# summation order.
MERGE_RTOL = 2.0 ** -23


def _parts(output, k):
    """(photons emitted, float64 RGBA) of each part, from its JSON record and its EXR."""
    parts = []
    for path in still_merge.part_paths(output, k):
        record = json.loads(path.with_suffix(".json").read_text())
        parts.append((record["stats"]["photons_emitted"], still_merge.read_rgba(path)[1].astype(np.float64)))
    return parts


def _weighted_mean(parts):
    weights = np.array([photons for photons, _ in parts], dtype=np.float64)
    return sum(w * image for w, (_, image) in zip(weights, parts)) / weights.sum()


@pytest.fixture(scope="module")
def blend(tmp_path_factory):
    return _save_animated_cornell_box(tmp_path_factory.mktemp("still") / "still.blend", diffuse=True)


def test_parts_of_unequal_photons_merge_to_their_photon_weighted_mean_and_finished_parts_are_reused(blend, tmp_path):
    output = tmp_path / "still.exr"
    first = _farm(blend, "--still-split", 2, "-o", output, "--photons", 1000, *OPTIONS)
    assert first.returncode == 0, first.stdout + first.stderr
    part_1, part_2 = still_merge.part_paths(output, 2)
    kept = part_1.stat().st_mtime_ns
    # Part 2 again with 4 times the photons: the merge must weight it 4:1 against the reused part 1.
    for path in (part_2, part_2.with_suffix(".json"), output):
        path.unlink()
    second = _farm(blend, "--still-split", 2, "-o", output, "--photons", 4000, *OPTIONS)
    assert second.returncode == 0, second.stdout + second.stderr
    assert "reusing 1 finished part(s)" in second.stdout, second.stdout
    assert part_1.stat().st_mtime_ns == kept, "a finished part was rendered again"
    parts = _parts(output, 2)
    assert [photons for photons, _ in parts] == [2 * 1000, 2 * 4000]
    merged = still_merge.read_rgba(output)[1]
    expected = _weighted_mean(parts)
    plain_mean = 0.5 * (parts[0][1] + parts[1][1])
    assert np.abs(expected - plain_mean).max() > 1e3 * MERGE_RTOL * np.abs(expected).max(), \
        "the parts are too alike to tell a weighted mean from a plain one"
    np.testing.assert_allclose(merged, expected, rtol=MERGE_RTOL, atol=0)


def test_a_direct_light_only_still_merges_by_passes(blend, tmp_path):
    # Max Bounces 0 with sampled direct light traces no photon: the parts are weighted by their passes.
    direct_only = tmp_path / "direct_only.blend"
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    bpy.context.scene.adaptive_ppm.max_bounces = 0
    bpy.ops.wm.save_as_mainfile(filepath=str(direct_only), copy=True)
    output = tmp_path / "direct.exr"
    options = ["--frame", "1", "--resolution", "16x16", "--no-png", "--seed", "5"]  # OPTIONS but its passes
    first = _farm(direct_only, "--still-split", 2, "-o", output, "--passes", 2, *options)
    assert first.returncode == 0, first.stdout + first.stderr
    # Part 2 again with 6 passes: the merge must weight it 3:1 against the reused part 1.
    part_2 = still_merge.part_paths(output, 2)[1]
    for path in (part_2, part_2.with_suffix(".json"), output):
        path.unlink()
    second = _farm(direct_only, "--still-split", 2, "-o", output, "--passes", 6, *options)
    assert second.returncode == 0, second.stdout + second.stderr
    parts = _parts(output, 2)
    assert [photons for photons, _ in parts] == [0, 0]
    merged = still_merge.read_rgba(output)[1]
    assert merged[..., :3].max() > 0, "the merged still is black"
    expected = (2 * parts[0][1] + 6 * parts[1][1]) / 8
    assert np.abs(expected - 0.5 * (parts[0][1] + parts[1][1])).max() > 1e3 * MERGE_RTOL * np.abs(expected).max(), \
        "the parts are too alike to tell a pass-weighted mean from a plain one"
    np.testing.assert_allclose(merged, expected, rtol=MERGE_RTOL, atol=0)


def test_a_merged_still_that_exists_is_kept_and_overwrite_renders_every_part_again(blend, tmp_path):
    output = tmp_path / "still.exr"
    arguments = ["--still-split", 2, "-o", output, "--photons", 1000, *OPTIONS]
    assert _farm(blend, *arguments).returncode == 0
    written = {path: path.stat().st_mtime_ns for path in [output, *still_merge.part_paths(output, 2)]}
    again = _farm(blend, *arguments)
    assert again.returncode == 0, again.stdout + again.stderr
    assert f"{output} exists; --overwrite renders it again" in again.stdout, again.stdout
    assert {path: path.stat().st_mtime_ns for path in written} == written, "an existing still was rewritten"

    overwritten = _farm(blend, "--still-split", 2, "-o", output, "--photons", 3000, *OPTIONS, "--overwrite")
    assert overwritten.returncode == 0, overwritten.stdout + overwritten.stderr
    assert "reusing" not in overwritten.stdout
    assert all(path.stat().st_mtime_ns != mtime for path, mtime in written.items()), "--overwrite kept a file"
    parts = _parts(output, 2)
    assert [photons for photons, _ in parts] == [2 * 3000, 2 * 3000], "the parts were rendered with the new options"
    np.testing.assert_allclose(still_merge.read_rgba(output)[1], _weighted_mean(parts), rtol=MERGE_RTOL, atol=0)


@pytest.mark.parametrize("arguments, said", [
    (["--frames", "1-2", "-o", "still.exr"], "--still-split: it splits one frame"),
    (["-o", "still.png"], "--still-split: the merged image is an EXR"),
    (["-o", "still.exr", "--maps"], "--still-split: the per-pixel maps (--maps) are not merged"),
    (["-o", "still.exr", "--denoise"], "would denoise each part"),
    (["-o", "still.exr", "--denoise-prefilter", "accurate"], "would denoise each part"),
    (["-o", "still.exr", "--noise-threshold", "0.05"], "each part would stop at the noise threshold"),
])
def test_a_still_split_it_cannot_honour_is_refused_before_any_render(blend, tmp_path, arguments, said):
    arguments = [str(tmp_path / a) if a.startswith("still.") else a for a in arguments]
    run = _farm(blend, "--still-split", 2, *arguments)
    assert run.returncode == 2 and said in run.stderr, run.stdout + run.stderr
    assert not list(tmp_path.iterdir()), "something was written"


def test_still_split_merge_noise_falls_by_the_part_count(tmp_path):
    """Two split stills of K parts each (seeds 10.. and 20..): the spread of the 2K parts gives
    one part's noise variance, the difference of the two merges the merged noise variance.
    Their ratio is K (independent parts, equal photon weights), within a tolerance from the
    spread of that ratio over blocks of pixels. The diffuse box: seen through the glass sphere,
    the light makes single-pixel outliers whose variance estimates from 8 samples are too rough."""
    k = 4
    blend = _save_animated_cornell_box(tmp_path / "still.blend", diffuse=True)
    options = ["--frame", "1", "--passes", "2", "--photons", "4000", "--resolution", "32x32", "--no-png"]
    merged, parts = [], []
    for seed in (10, 20):
        output = tmp_path / f"still_{seed}.exr"
        run = _farm(blend, "--still-split", k, "-o", output, "--seed", seed, *options)
        assert run.returncode == 0, run.stdout + run.stderr
        spec, pixels = still_merge.read_rgba(output)
        assert spec.get_string_attribute("adaptive_ppm:seeds") == ",".join(str(seed + i) for i in range(k))
        stats = json.loads(spec.get_string_attribute("adaptive_ppm:stats"))
        assert stats["photons_emitted"] == k * 2 * 4000 and stats["passes"] == k * 2
        part_images = [still_merge.read_rgba(path)[1] for path in still_merge.part_paths(output, k)]
        # The merge is the photon-weighted mean of the parts (here equal weights).
        np.testing.assert_allclose(pixels, np.mean(np.asarray(part_images, dtype=np.float64), axis=0),
                                   rtol=1e-6, atol=1e-7)
        merged.append(pixels[..., :3].astype(np.float64))
        parts += [image[..., :3].astype(np.float64) for image in part_images]
    part_variance = np.var(np.asarray(parts), axis=0, ddof=1).sum(axis=-1)          # per pixel
    merged_variance = (0.5 * (merged[0] - merged[1]) ** 2).sum(axis=-1)
    # Blocks of 4x4 pixels: the ratio of block means, and its spread over the blocks.
    blocks = lambda image: image.reshape(8, 4, 8, 4).mean(axis=(1, 3)).ravel()  # noqa: E731
    part_blocks, merged_blocks = blocks(part_variance), blocks(merged_variance)
    lit = (part_blocks > 0) & (merged_blocks > 0)
    ratio = part_blocks[lit].sum() / merged_blocks[lit].sum()
    log_ratios = np.log(part_blocks[lit] / merged_blocks[lit])
    tolerance = 4 * log_ratios.std(ddof=1) / np.sqrt(lit.sum())
    assert abs(np.log(ratio) - np.log(k)) < tolerance, (ratio, np.exp(tolerance))
    assert np.exp(tolerance) < 2, "too noisy an estimate to tell K from 1"


def test_the_merged_stills_png_is_the_exr_through_the_view_transform(empty_file, tmp_path):
    # The PNG beside a merged still is written by the `render` command's own function.
    import OpenImageIO as oiio
    linear = np.zeros((4, 8, 4), np.float32)
    linear[..., :3] = np.linspace(0.0, 1.0, 8, dtype=np.float32)[None, :, None]
    linear[..., 3] = 1.0
    exr, png = tmp_path / "merged.exr", tmp_path / "merged.png"
    out = oiio.ImageOutput.create(str(exr))
    assert out.open(str(exr), oiio.ImageSpec(8, 4, 4, oiio.FLOAT)) and out.write_image(linear)
    out.close()
    empty_file.view_settings.view_transform = 'Standard'
    empty_file.render.dither_intensity = 0.0
    empty_file.render.image_settings.file_format = 'OPEN_EXR'
    still_merge.save_merged_png(exr, png, empty_file)
    shown = oiio.ImageBuf(str(png)).get_pixels(oiio.UINT8)
    srgb = np.where(linear[..., :3] <= 0.0031308, 12.92 * linear[..., :3],
                    1.055 * linear[..., :3] ** (1 / 2.4) - 0.055)
    assert np.abs(shown[..., :3].astype(int) - np.round(255 * srgb)).max() <= 1
    assert empty_file.render.image_settings.file_format == 'OPEN_EXR', "the scene's output format was not restored"
    assert str(exr) not in [image.filepath for image in bpy.data.images], "the loaded EXR was not removed"
    assert not list(tmp_path.glob(".*partial*")), "a temporary file was left behind"
