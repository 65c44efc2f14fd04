"""Texel sampling of lightmaps (core.transfer.atlas) against what can be said exactly: a quad's
texels land where its bilinear map puts their centres, every triangle gets a sample however
small, a fold is told apart from a seam, the fill reaches MARGIN texels and no further, the
lifted points of a faceted sphere lie on the sphere it approximates, and packed squares neither
overlap nor leave the atlas."""
import numpy as np
import pytest

from basis_lighting.addon.core.transfer import atlas

QUAD = np.array([[0, 1, 2], [0, 2, 3]])


def floor(size=2.0):
    """A size x size floor at z = 0 whose UV is its own position over its size (two triangles)."""
    p = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float) * size / 2
    uv = p[:, :2] / size + 0.5
    return uv[QUAD], p[QUAD], np.tile([0.0, 0.0, 1.0], (2, 3, 1))


def test_a_floor_is_sampled_at_every_texel_centre_where_its_uv_puts_it():
    n = 16
    t = atlas.sample(*floor(), n)
    j, i = np.divmod(t.index, n)
    assert len(t.index) == n * n and t.overlap == 0.0
    # uv = p / 2 + 1/2 exactly, so texel (i, j) is at ((i + 0.5) / n * 2 - 1, ...): float64 rounding.
    np.testing.assert_allclose(t.points[:, 0], (i + 0.5) / n * 2 - 1, atol=1e-12)
    np.testing.assert_allclose(t.points[:, 1], (j + 0.5) / n * 2 - 1, atol=1e-12)
    np.testing.assert_allclose(t.normals, np.tile([0.0, 0.0, 1.0], (n * n, 1)), atol=0)


def test_a_sliver_smaller_than_a_texel_still_gets_a_sample():
    uv = np.array([[[0.40, 0.40], [0.41, 0.40], [0.40, 0.41]]])  # a tenth of a texel at n = 10
    points = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]], float)
    t = atlas.sample(uv, points, np.tile([0.0, 0.0, 1.0], (1, 3, 1)), 10)
    assert list(t.index) == [4 * 10 + 4]  # the texel under its centroid
    np.testing.assert_allclose(t.points[0], [1 / 3, 1 / 3, 0], atol=1e-12)


def test_folds_are_overlap_and_shared_edges_are_not():
    uv, points, normals = floor()
    assert atlas.sample(uv, points, normals, 32).overlap == 0.0  # the diagonal is shared, not folded
    doubled = atlas.sample(np.concatenate([uv, uv]), np.concatenate([points, points]),
                           np.concatenate([normals, normals]), 32)
    assert doubled.overlap > 0.9  # all but the texels on edges, which the strict test skips


def test_the_fill_reaches_margin_texels_around_an_island_and_no_further():
    n = 12
    index = np.array([5 * n + 5])  # one sampled texel
    fill = atlas.fill(index, n, margin=2).reshape(n, n)
    y, x = np.nonzero(fill >= 0)
    assert (fill[fill >= 0] == 0).all()
    assert set(np.maximum(np.abs(y - 5), np.abs(x - 5))) == {0, 1, 2}  # a 5 x 5 block (8-neighbourhood rings)
    assert len(y) == 25


def test_lifted_points_of_a_smooth_faceted_sphere_lie_near_the_sphere():
    """Texels inside the flat faces of a coarse sphere (16 x 8) lie up to 2-4 % inside it, below
    their neighbours' planes; lifted by the corner normals (the sphere's radial ones) none lies
    inside the sphere (their rays leave from the surface they shade), and the lift overshoots by
    no more than the flat face sank (the quadratic of Hanika's construction)."""
    rings, segments = 8, 16
    theta, phi = np.meshgrid(np.linspace(0.2, np.pi - 0.2, rings), np.linspace(0, 2 * np.pi, segments + 1))
    grid = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)
    uvs = np.stack([phi / (2 * np.pi), theta / np.pi], -1)
    a, b, c, d = grid[:-1, :-1], grid[1:, :-1], grid[1:, 1:], grid[:-1, 1:]
    ua, ub, uc, ud = uvs[:-1, :-1], uvs[1:, :-1], uvs[1:, 1:], uvs[:-1, 1:]
    points = np.concatenate([np.stack([a, b, c], -2).reshape(-1, 3, 3), np.stack([a, c, d], -2).reshape(-1, 3, 3)])
    uv = np.concatenate([np.stack([ua, ub, uc], -2).reshape(-1, 3, 2), np.stack([ua, uc, ud], -2).reshape(-1, 3, 2)])
    t = atlas.sample(uv, points, points, 64)  # unit sphere: the normals are the positions
    radius = np.linalg.norm(t.points, axis=1)
    flat = np.einsum("sk,skd->sd", np.full((len(points), 3), 1 / 3), points)
    sink = 1 - np.linalg.norm(flat, axis=1).min()
    assert sink > 0.015  # the flat faces sink this far
    assert radius.min() > 1 - 1e-9 and radius.max() < 1 + sink


@pytest.mark.parametrize("sides", [[4], [96, 36, 36, 38], [64] * 9, [5, 300, 7, 7, 33, 128]])
def test_packed_squares_neither_overlap_nor_leave_the_atlas(sides):
    positions, width = atlas.pack(sides)
    used = np.zeros((width, width), int)
    for (x, y), s in zip(positions, sides):
        assert x + s <= width and y + s <= width
        used[y : y + s, x : x + s] += 1
    assert used.max() == 1 and width & (width - 1) == 0
    assert width < 2 * max(max(sides), np.sqrt(sum(s * s for s in sides))) * 2  # within a power of two of the least


@pytest.mark.parametrize("sides,shared,copies", [([], [16], 3), ([40, 8], [16, 4, 30], 5), ([64], [], 2)])
def test_nested_blocks_repeat_one_layout_and_overlap_nothing(sides, shared, copies):
    """A collection's squares (shared) laid out alike in each instance's block: every copy of
    square j is its block's corner plus the same offset, and no two squares share a texel."""
    at, inner, blocks, width = atlas.nest(sides, shared, copies)
    squares = list(zip(at, sides)) + [((bx + x, by + y), s) for bx, by in blocks for (x, y), s in zip(inner, shared)]
    assert len(blocks) == (copies if shared else 0) and len(squares) == len(sides) + len(blocks) * len(shared)
    used = np.zeros((width, width), int)
    for (x, y), s in squares:
        assert x + s <= width and y + s <= width
        used[y : y + s, x : x + s] += 1
    assert used.max() == 1


def test_side_gives_texels_of_the_asked_size():
    # 4 m^2 laid over the whole unit square at 0.1 m a texel: 2 m / 0.1 m = 20 texels a side.
    assert atlas.side(4.0, 1.0, 0.1) == 20
    assert atlas.side(4.0, 0.25, 0.1) == 40  # the UV covers a quarter: the square grows to keep the texel
    assert atlas.side(0.0, 1.0, 0.1) == 4


def test_an_atlas_shows_each_squares_samples_where_its_fill_says():
    """Two squares: what a relight writes must land at (x0 + i, y0 + j) of texel j * n + i, the
    fill's copies included, the first square's alpha (the sun's share) per sample and the second's
    1 by default, and nothing outside the squares (alpha 1 there)."""
    sides = [8, 4]
    fills = [atlas.fill(np.array([9, 10, 27]), 8), atlas.fill(np.arange(16), 4)]
    laid = atlas.Atlas(sides, fills)
    values = [np.array([[1, 2, 3], [4, 5, 6], [7, 8, 9]], np.float32), np.arange(48, dtype=np.float32).reshape(16, 3)]
    alphas = [np.array([0.0, 1.0, 0.5], np.float32), np.ones(16, np.float32)]
    laid.write(0, values[0], alphas[0])
    laid.write(1, values[1])
    pixels = laid.rgba.reshape(laid.width, laid.width, 4)
    covered = np.zeros((laid.width, laid.width), bool)
    for (x, y), n, fill, v, a, (u0, v0, size) in zip(laid.positions, sides, fills, values, alphas, laid.rects()):
        assert (u0, v0, size) == (x / laid.width, y / laid.width, n / laid.width)
        for texel in np.flatnonzero(fill >= 0):
            j, i = divmod(texel, n)
            np.testing.assert_array_equal(pixels[y + j, x + i], np.append(v[fill[texel]], a[fill[texel]]))
            covered[y + j, x + i] = True
    assert (pixels[~covered, 3] == 1).all() and (pixels[~covered, :3] == 0).all()
    assert (pixels[covered, 3] == 0).sum() > 0  # the hidden sample's texel and its fill's copies
