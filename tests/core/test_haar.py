"""Haar wavelets on cube maps: transform, resampling, selection (no Blender)."""
import math

import numpy as np
import pytest

from basis_lighting.addon.core.basis import haar, irradiance, rotation
from basis_lighting.addon.core.image import cubemap, sphere
from basis_lighting.addon.core.model import metrics
from tests.tolerances import FLOAT64


# Every term kept rebuilds the float32 cube exactly; its irradiance then differs by float32 rounding.
FLOAT32_CUBE = 1e-6


def test_seed_example_one_dimension():
    x = np.array([9.0, 7.0, 3.0, 5.0])
    avg, detail = haar.step(x, 0, orthonormal=False)
    np.testing.assert_allclose(avg, [8, 4])
    np.testing.assert_allclose(detail, [1, -1])
    avg2, detail2 = haar.step(avg, 0, orthonormal=False)
    np.testing.assert_allclose(avg2, [6])
    np.testing.assert_allclose(detail2, [2])
    # Orthonormal: the averaging coefficient times sqrt(support size).
    o_avg, o_detail = haar.step(x, 0)
    o_avg2, o_detail2 = haar.step(o_avg, 0)
    np.testing.assert_allclose(o_detail, np.array([1, -1]) * math.sqrt(2), rtol=FLOAT64)
    np.testing.assert_allclose([o_avg2[0], o_detail2[0]], [6 * 2, 2 * 2], rtol=FLOAT64)


@pytest.mark.parametrize("n", [1, 2, 8, 64])
def test_perfect_reconstruction_and_parseval(n):
    x = np.random.default_rng(n).normal(size=(6, n, n, 3))
    c = haar.forward(x)
    np.testing.assert_allclose(haar.inverse(c), x, atol=FLOAT64)
    np.testing.assert_allclose((c**2).sum(), (x**2).sum(), rtol=FLOAT64)


def test_against_pywt_free_two_by_two_formula():
    # Independent closed form for one 2x2 block: orthonormal average and three details.
    a, b, c, d = 4.0, 1.0, 3.0, 8.0
    out = haar.forward(np.array([[[a], [b]], [[c], [d]]]))[..., 0]
    np.testing.assert_allclose(out, [[(a + b + c + d) / 2, (a - b + c - d) / 2],
                                     [(a + b - c - d) / 2, (a - b - c + d) / 2]], atol=FLOAT64)


def test_texel_solid_angles_sum_to_4pi_and_directions_land_in_their_texels():
    for n in (1, 16, 64, 256):
        assert abs(6 * cubemap.solid_angles(n).sum() - 4 * math.pi) < FLOAT64
    n = 16
    face, row, col = cubemap.texel_of(cubemap.directions(n), n)
    grid = np.indices((6, n, n))
    assert (face == grid[0]).all() and (row == grid[1]).all() and (col == grid[2]).all()


def test_face_orientation_documented_in_blender_axes():
    d = cubemap.directions(2)
    np.testing.assert_allclose(d[0].mean(axis=(0, 1)) / np.linalg.norm(d[0].mean(axis=(0, 1))), [1, 0, 0], atol=FLOAT64)
    assert d[0, 0, 0, 2] > 0 and d[0, 0, 0, 1] > 0  # +X face: top-left is up (+Z) and left (+Y)
    assert d[4, 0, 0, 0] > 0  # +Z face: the top row leans to +X


def test_tiny_sun_keeps_its_energy():
    from tests.samples import sun_world
    img = sun_world(height=512, radius_deg=0.15, power=1.0)  # a sun of a few pixels
    _, w = sphere.equirect_grid(*img.shape[:2])
    energy = (img[..., 0] * w).sum()
    cube = cubemap.from_equirect(img, 64)
    # Every source piece's energy is shared out between texels, never lost: conserved to rounding.
    assert abs((cube[..., 0] * cubemap.solid_angles(64)).sum() - energy) < 1e-9 * energy
    assert (cube[..., 0] > 0).sum() <= 4  # and stays where the sun is


def test_smooth_world_resamples_without_texel_noise():
    # Each source piece is shared between the texels it overlaps (across face edges too), by
    # area, so a smooth world comes out smooth. A texel holds its footprint's mean, not its
    # centre's value, and footprints are bounding boxes: for this world (slope <= 1.6 per radian,
    # 1.4 degree texels) measured 0.17 % median, 2.2 % max. Whole pieces per texel gave 2.5 %
    # median and 22 % max; bounding boxes clamped at face edges 9.8 % max.
    smooth = lambda d: np.stack([1.5 + d[..., 0], 1.5 + 0.8 * d[..., 1] * d[..., 2], 1.2 + d[..., 2] ** 2], -1)
    dirs, _ = sphere.equirect_grid(512, 1024)
    cube = cubemap.from_equirect(smooth(dirs).astype(np.float32), 64)
    error = np.abs(cube / smooth(cubemap.directions(64)) - 1.0)
    assert np.median(error) < 0.004 and error.max() < 0.04


@pytest.mark.parametrize("layout, shape", [("HORIZONTAL_CROSS", (288, 384)), ("MIRROR_BALL", (1024, 1024))])
def test_other_layouts_resample_smoothly_at_any_size(layout, shape):
    # A 96-texel cross into 64-texel faces: 1.5 source texels per texel. With each source pixel
    # going wholly to one texel, texels got 1, 2 or 4 of them: 33 % median error (mirror ball
    # 2.5 %). Footprints shared by area: measured 0.2 % and 0.07 % median, p99 0.4 % and 1.7 %
    # (the mirror ball's rim, where one pixel spans a wide ring of directions).
    from basis_lighting.addon.core.image import layouts
    smooth = lambda d: np.stack([1.5 + d[..., 0], 1.5 + 0.8 * d[..., 1] * d[..., 2], 1.2 + d[..., 2] ** 2], -1)
    dirs, weights = layouts.grid(layout, *shape)
    img = smooth(dirs).astype(np.float32)
    cube = cubemap.from_grid(img, dirs, weights, 64)
    error = np.abs(cube / smooth(cubemap.directions(64)) - 1.0)
    assert np.median(error) < 0.005 and np.percentile(error, 99) < 0.03
    energy = (img * weights[..., None]).sum()
    assert abs((cube * cubemap.solid_angles(64)[None, ..., None]).sum() - energy) < FLOAT64 * energy


def test_kept_resampling_plans_give_what_row_chunks_give(forest, monkeypatch):
    # Images up to PLAN_PIECES reuse where their pixels go; larger ones are resampled in row
    # chunks. The same sums in another order: equal to float64 rounding.
    turn = rotation.euler_xyz(np.array([0.3, 0.1, 1.0]))
    planned = [cubemap.from_equirect(forest, 16, m) for m in (None, turn, None)]
    monkeypatch.setattr(cubemap, "PLAN_PIECES", 0)
    chunked = [cubemap.from_equirect(forest, 16, m) for m in (None, turn)]
    for got, want in zip(planned, chunked + chunked[:1]):
        np.testing.assert_allclose(got, want, rtol=FLOAT64, atol=FLOAT64 * want.max())
    assert np.abs(planned[0] - planned[1]).max() > 0.01 * planned[0].max()  # the turn is not ignored


def test_all_terms_reproduce_brute_force_irradiance(forest):
    n = 32
    cube = cubemap.from_equirect(forest, n)
    c = haar.analyse(cube)
    normals = sphere.fibonacci(256)
    direct = irradiance.brute_force(cubemap.directions(n), cube, np.broadcast_to(cubemap.solid_angles(n), (6, n, n)), normals)
    everything = haar.irradiance_of(np.arange(len(c)), c, n, normals)
    np.testing.assert_allclose(everything, direct, rtol=FLOAT32_CUBE)


@pytest.mark.parametrize("n", [16, 64])
@pytest.mark.parametrize("edit", ["scale a fine detail", "scale a 16-texel detail", "zero a face mean", "add a term",
                                  "drop half"])
def test_a_map_changes_by_the_changed_terms_alone(forest, edit, n):
    # Terms of 16 texels and more come from haar.edit_table, the finer ones from over_cube.
    h, w = 32, 32
    index, rgb = haar.select(haar.analyse(cubemap.from_equirect(forest, n)), 64)
    new_index, new_rgb = index.copy(), rgb.copy()
    if edit == "scale a fine detail":
        new_rgb[-1] *= 3.0
    elif edit == "scale a 16-texel detail":
        new_rgb[np.flatnonzero(haar.support_side(n)[index] == 16)[-1]] *= 3.0
    elif edit == "zero a face mean":
        new_rgb[0] = 0.0
    elif edit == "add a term":
        spare = np.setdiff1d(np.arange(6 * n * n), index)[5]
        new_index, new_rgb = np.append(index, spare), np.vstack([rgb, [[0.5, 0.2, 0.1]]])
    else:
        new_index, new_rgb = index[::2], rgb[::2]
    before = haar.irradiance_map(index, rgb, n, h, w)
    after = haar.irradiance_map(new_index, new_rgb, n, h, w)
    changed = before + haar.map_change((index, rgb), (new_index, new_rgb), n, h, w)
    # Two float32 brute-force sums, each good to FLOAT32_CUBE of the map's values.
    np.testing.assert_allclose(changed, after, rtol=FLOAT32_CUBE, atol=FLOAT32_CUBE * np.abs(after).max())
    assert np.abs(after - before).max() > 100 * FLOAT32_CUBE * np.abs(after).max()  # the edit shows


def sunny_sky(n=64, ratio=1e5):
    """A uniform sky with one texel-sized sun ratio times brighter, as a cube map."""
    cube = np.ones((6, n, n, 3))
    cube[4, 10, 20] = ratio
    return cube


@pytest.mark.parametrize("k", [8, 32, 128])
def test_default_rule_survives_a_sun(k):
    n = 64
    cube = sunny_sky(n)
    c = haar.analyse(cube)
    normals = sphere.fibonacci(512)
    truth = haar.irradiance_of(np.arange(len(c)), c, n, normals)
    err = {rule: metrics.errors(haar.irradiance_of(*haar.select(c, k, rule), n, normals), truth)["rel_rms"]
           for rule in haar.RULES}
    # Measured: the irradiance rule keeps the six face means and the sun's coarsest terms
    # first, 13.5 % at k = 8 (the sun needs ~19 terms to be sharp), 0.43 % at 32, 0.08 % at 128.
    assert err["IRRADIANCE"] < {8: 0.15, 32: 0.01, 128: 0.002}[k], err
    if k == 8:  # magnitude ranking keeps the sun's fine details, whose energy is zero: ~100 %
        assert err["MAGNITUDE"] > 0.9, err


def test_default_rule_keeps_the_mean_on_bundled_hdris(hdris):
    # DESIGN.md: magnitude top-9 lost ~100 % of the irradiance on 7 of 8 HDRIs. Measured here:
    # the irradiance rule gives 8-21 % at k = 9, magnitude 36-104 %.
    from basis_lighting.addon.core.image import pixels
    from tests.data import read_exr
    normals = sphere.fibonacci(512)
    lost = 0
    for name, path in hdris.items():
        img, _ = pixels.sanitize(read_exr(path))
        c = haar.analyse(cubemap.from_equirect(img, 64))
        dirs, w = sphere.equirect_grid(*img.shape[:2])
        truth = irradiance.brute_force(dirs, img, w, normals)
        err = lambda rule: metrics.errors(haar.irradiance_of(*haar.select(c, 9, rule), 64, normals), truth)
        default = err("IRRADIANCE")
        assert default["rel_rms"] < 0.25 and default["min_rel"] > -0.05, name
        lost += err("MAGNITUDE")["rel_rms"] > 0.9
    assert lost >= 5  # the failure the default rule avoids


def test_pipeline_and_storage_round_trip(forest):
    from basis_lighting.addon.core.basis import rotation
    from basis_lighting.addon.core.model import fit
    from basis_lighting.addon.core.record import storage
    m = rotation.euler_xyz([0.0, 0.0, math.pi / 2])
    result = fit.project_haar(forest, terms=128, face_size=32, strength=2.0, image_from_world=m)
    group = storage.haar_group(result, "forest.exr")
    assert group["method"] == "HAAR" and len(group["haar_index"]) == 128 and len(group["haar_rgb"]) == 384
    n, index, rgb = storage.haar_terms(group)
    assert n == 32 and (index == result.index).all()
    # Independent route for the rotation: project the image in world axes by hand.
    dirs, w = sphere.equirect_grid(*forest.shape[:2])
    normals = sphere.fibonacci(256)
    truth = 2.0 * irradiance.brute_force(dirs.reshape(-1, 3) @ m, forest, w, normals)
    assert metrics.errors(haar.irradiance_of(index, rgb, n, normals), truth)["rel_rms"] < 0.02
    assert result.errors["rel_rms"] < 0.02
    with pytest.raises(storage.StorageError, match="inconsistent"):
        storage.haar_terms(dict(group, haar_rgb=group["haar_rgb"][:-1]))


def test_mirror_ball_resamples_like_equirect(forest):
    # Forest in Blender's mirror-ball layout (inverse map written here from Cycles' formula).
    from basis_lighting.addon.core.model import fit
    size = 768
    x = (np.arange(size) + 0.5) / size * 2 - 1
    X, Z = np.meshgrid(x, -x)
    ny = -np.sqrt(np.clip(1 - X**2 - Z**2, 0, None))
    d = 2 * (-ny)[..., None] * np.stack([X, ny, Z], -1) + [0, 1, 0]
    u = 0.5 - np.arctan2(d[..., 1], d[..., 0]) / (2 * math.pi)
    v = 0.5 + np.arcsin(np.clip(d[..., 2], -1, 1)) / math.pi
    col = np.clip((u * forest.shape[1]).astype(int), 0, forest.shape[1] - 1)
    row = np.clip(((1 - v) * forest.shape[0]).astype(int), 0, forest.shape[0] - 1)
    ball = np.where((X**2 + Z**2 < 1)[..., None], forest[row, col], 0).astype(np.float32)
    normals = sphere.fibonacci(256)
    from_ball = fit.project_haar(ball, "MIRROR_BALL", terms=6 * 32 * 32, face_size=32)
    from_equirect = fit.project_haar(forest, terms=6 * 32 * 32, face_size=32)
    e_ball = haar.irradiance_of(from_ball.index, from_ball.rgb, 32, normals)
    e_eq = haar.irradiance_of(from_equirect.index, from_equirect.rgb, 32, normals)
    # Nearest-neighbour resampling into the ball and its singular rim: ~1 %.
    assert metrics.errors(e_ball, e_eq)["rel_rms"] < 0.02
