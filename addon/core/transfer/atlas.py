"""Transfer in textures (lightmaps; "PRTT", Dhawal et al. 2022): samples at the texels of a
lightmap UV laid over a surface, so that a 4-vertex floor or a Subdivision cage is sampled as
densely as it renders, and objects that share a mesh each own a rectangle of one atlas.

An object's rectangle is n x n texels over its lightmap UV's unit square; texel (i, j) (column,
row from the bottom, as Blender's pixels) is sampled where the surface maps the texel's centre
((i + 0.5) / n, (j + 0.5) / n). A triangle whose area covers no texel centre (a sliver, or an
island smaller than a texel) is sampled at its centroid's texel, so every face has a value.
Bilinear lookups reach one texel past an island: `fill` copies each empty texel within MARGIN of
an island the value of its nearest sample, so island edges read the island, not black."""
import math

import numpy as np

__all__ = ["MARGIN", "Texels", "sample", "fill", "side", "pack", "nest", "Atlas"]

MARGIN = 2  # texels filled around islands: the bilinear lookup's reach, and one for the mip-free sampler
_TEXEL = np.dtype((np.void, 16))  # one RGBA float32 texel
_CANDIDATES = 1 << 22  # texel-triangle tests per chunk (bounding boxes): about 200 MB of temporaries


class Texels:
    """The sampled texels of one rectangle: `index` (S,) j * n + i, world `points` (S, 3) and unit
    `normals` (S, 3), and the share of covered texels that more than one triangle covers
    (`overlap`: a lightmap UV must not fold over itself)."""

    def __init__(self, n, index, points, normals, overlap):
        self.n, self.index, self.points, self.normals, self.overlap = n, index, points, normals, overlap


def _boxes(uv, n):
    """Each triangle's texel-centre bounding box (x0, y0, x1, y1), inclusive, clipped to the rectangle."""
    lo = np.clip(np.ceil(uv.min(axis=1) * n - 0.5), 0, n - 1).astype(np.int64)
    hi = np.clip(np.floor(uv.max(axis=1) * n - 0.5), 0, n - 1).astype(np.int64)
    return lo, hi


def _candidates(lo, hi):
    """(triangle, x, y) of every texel centre inside each triangle's box, as flat arrays."""
    size = np.maximum(hi - lo + 1, 0)
    count = size[:, 0] * size[:, 1]
    tri = np.repeat(np.arange(len(lo)), count)
    local = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    y, x = np.divmod(local, np.maximum(size[tri, 0], 1))
    return tri, lo[tri, 0] + x, lo[tri, 1] + y


def _weights(uv, tri, x, y, n):
    """Barycentric weights (K, 3) of texel centres in their triangles' UV, and the triangles' signed area."""
    a, b, c = uv[tri, 0], uv[tri, 1], uv[tri, 2]
    p = np.stack([(x + 0.5) / n, (y + 0.5) / n], axis=1)
    cross = lambda u, v: u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    area = cross(b - a, c - a)
    safe = np.where(np.abs(area) > 1e-30, area, 1.0)
    w1, w2 = cross(p - a, c - a) / safe, cross(b - a, p - a) / safe
    return np.stack([1.0 - w1 - w2, w1, w2], axis=1), area


def _covered(uv, n):
    """(texel, triangle, weights) of every texel centre inside a triangle, chunked by triangles."""
    lo, hi = _boxes(uv, n)
    group = np.cumsum(np.maximum(hi - lo + 1, 0).prod(axis=1)) // _CANDIDATES
    bounds = np.concatenate([[0], np.flatnonzero(np.diff(group)) + 1, [len(uv)]])
    texel, triangle, weights = [], [], []
    for start, end in zip(bounds[:-1], bounds[1:]):
        tri, x, y = _candidates(lo[start:end], hi[start:end])
        tri += start
        w, area = _weights(uv, tri, x, y, n)
        inside = (w.min(axis=1) >= -1e-9) & (np.abs(area) > 1e-30)
        texel.append((y * n + x)[inside]), triangle.append(tri[inside]), weights.append(w[inside])
    return np.concatenate(texel), np.concatenate(triangle), np.concatenate(weights)


def _centroids(uv, n, covered):
    """(texel, triangle, weights) at the centroid of each triangle none of whose texels is covered."""
    centre = np.clip(np.floor(uv.mean(axis=1) * n), 0, n - 1).astype(np.int64)
    texel = centre[:, 1] * n + centre[:, 0]
    alone = np.flatnonzero(~np.isin(texel, covered))
    texel, first = np.unique(texel[alone], return_index=True)
    return texel, alone[first], np.full((len(texel), 3), 1.0 / 3.0)


def sample(uv, points, normals, n):
    """The texels of an n x n rectangle over triangles given per corner: lightmap `uv` (T, 3, 2)
    in 0-1, world `points` (T, 3, 3) and `normals` (T, 3, 3); a Texels."""
    uv = np.asarray(uv, np.float64)
    texel, triangle, weights = _covered(uv, n)
    unique, first, seen = np.unique(texel, return_index=True, return_counts=True)
    # A texel on an edge two triangles share counts for both; a fold covers its inside twice.
    strict = np.bincount(texel[weights.min(axis=1) > 1e-6], minlength=n * n)
    overlap = float((strict > 1).sum()) / max(len(unique), 1)
    extra = _centroids(uv, n, unique)
    index = np.concatenate([unique, extra[0]])
    triangle = np.concatenate([triangle[first], extra[1]])
    weights = np.concatenate([weights[first], extra[2]])
    corners, turned = np.asarray(points, np.float64)[triangle], np.asarray(normals, np.float64)[triangle]
    normal = np.einsum("sk,skd->sd", weights, turned)
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    order = np.argsort(index, kind="stable")
    return Texels(n, index[order].astype(np.int32), _lifted(corners, turned, weights)[order],
                  np.where(length > 1e-12, normal / np.maximum(length, 1e-30), 0.0)[order], overlap)


def _lifted(corners, normals, weights):
    """Points on a flat triangle lifted towards the smooth surface its corner normals describe
    (Hanika 2021, "Hacking the shadow terminator"): each corner's tangent plane pulls the point
    out by as much as it lies below it, blended by the weights. Left flat, a texel inside a face
    of a smooth-shaded sphere lies below its neighbours' planes and its own rays hit them."""
    flat = np.einsum("sk,skd->sd", weights, corners)
    unit = normals / np.maximum(np.linalg.norm(normals, axis=2, keepdims=True), 1e-30)
    below = np.minimum(np.einsum("skd,skd->sk", flat[:, None] - corners, unit), 0.0)
    return flat - np.einsum("sk,sk,skd->sd", weights, below, unit)


def fill(index, n, margin=MARGIN):
    """(n * n,) int32: the sample each texel of the rectangle shows (-1: none): its own, or for an
    empty texel within `margin` texels of a sampled one (8-neighbourhood, in rings) a neighbour's."""
    out = np.full(n * n, -1, np.int32)
    out[index] = np.arange(len(index), dtype=np.int32)
    grid = out.reshape(n, n)
    for _ in range(margin):
        padded = np.pad(grid, 1, constant_values=-1)
        ring = grid.copy()
        for dy, dx in ((0, 1), (0, -1), (1, 0), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1)):
            near = padded[1 + dy : 1 + dy + n, 1 + dx : 1 + dx + n]
            ring = np.where((ring < 0) & (near >= 0), near, ring)
        grid = ring
    return grid.ravel()


def side(world_area, uv_area, texel):
    """The rectangle's side in texels for texels of `texel` world units over a surface of
    `world_area` whose lightmap UV covers `uv_area` of its unit square (at least 4)."""
    if world_area <= 0 or uv_area <= 0:
        return 4
    return max(4, int(math.ceil(math.sqrt(world_area / uv_area) / texel)))


def pack(sides):
    """Places squares of `sides` texels in one square atlas of a power-of-two width, in shelves
    (largest first, ties in the given order): (positions [(x, y)] in the given order, width)."""
    order = sorted(range(len(sides)), key=lambda k: -sides[k])
    width = 1 << max(2, math.ceil(math.log2(max(max(sides, default=4), math.sqrt(sum(s * s for s in sides))))))
    while True:
        at, x, y, shelf = {}, 0, 0, 0
        for k in order:
            s = sides[k]
            if x + s > width:
                x, y, shelf = 0, y + shelf, 0
            at[k], x, shelf = (x, y), x + s, max(shelf, s)
        if y + shelf <= width:
            return [at[k] for k in range(len(sides))], width
        width *= 2


def nest(sides, shared, copies):
    """Places squares of `sides` and `copies` blocks alike, each holding squares of `shared` sides
    (a collection's objects, once per instance of it): (the squares' positions, the shared
    squares' positions inside a block, the blocks' positions, width)."""
    inner, _ = pack(shared)
    block = max((max(x, y) + s for (x, y), s in zip(inner, shared)), default=0)
    at, width = pack(list(sides) + [block] * (copies if shared else 0))
    return at[: len(sides)], inner, at[len(sides) :], width


class Atlas:
    """The pixels (width^2, 4) float32, rows bottom first, of squares of `sides` texels at
    `positions` (by default packed together, pack), each showing its samples through its
    `fills`: the atlas texels each square's samples reach and which sample each shows are
    worked out once, so a relight is one gather and scatter per square (1 M texels: a fifth of
    building the squares anew)."""

    def __init__(self, sides, fills, positions=None, width=None):
        self.sides = list(sides)
        self.positions, self.width = (positions, width) if positions is not None else pack(self.sides)
        self.rgba = np.zeros((self.width * self.width, 4), np.float32)
        self.rgba[:, 3] = 1.0
        self.moves = []
        for n, (x, y), shows in zip(sides, self.positions, fills):
            texel = np.flatnonzero(np.asarray(shows) >= 0)
            j, i = np.divmod(texel, n)
            source = np.asarray(shows)[texel]
            padded = np.ones((int(source.max()) + 1 if len(source) else 0, 4), np.float32)  # alpha 1
            self.moves.append(((y + j) * self.width + x + i, source, padded))

    def rects(self):
        """Each square as (u0, v0, size) in the atlas's unit square."""
        return [(x / self.width, y / self.width, n / self.width) for (x, y), n in zip(self.positions, self.sides)]

    def write(self, k, values, alpha=1.0):
        """Shows square k's samples' values (S, 3), and `alpha` (S,) in the fourth channel."""
        to, source, padded = self.moves[k]
        padded[:, :3], padded[:, 3] = values, alpha
        # Moved as whole 16-byte texels: a quarter of the time of a fancy assignment to rows' slices.
        self.rgba.view(_TEXEL).ravel()[to] = padded.view(_TEXEL).ravel().take(source)
