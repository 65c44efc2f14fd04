"""Haar transfer (Ng, Ramamoorthi and Hanrahan 2003) from one visibility bake, and its sparse relight.

Per vertex, what the scene blocks of the clamped cosine, B(w) = (1 - V(w)) max(0, n.w) / pi, is
sampled at the cube texels of a face size, weighted by sqrt(dOmega) as the lighting is
(basis.haar.analyse) and transformed with the same orthonormal 2D Haar, so the dot product of a
vertex's terms with the lighting's is the light its occluders block, sum_texels L B dOmega. The
shadowed diffuse is then the unshadowed diffuse at its normal, which the world's model gives
whole (the irradiance map the preview samples), minus that:

    L . T = E(n) / pi - L . B.

Keeping the blocked part, not T itself, is what makes few terms enough: B is zero on an open
vertex and wherever the sky is seen, so a sun there meets no truncated cosine (keeping T's 256
largest terms left an open plane 7 % dark under a half-degree sun, measured). The cosine is
normalised per vertex so that sum_texels max(0, n.w) dOmega = pi, as the unshadowed integral is.

Each vertex keeps its `terms` largest terms (by |value|: the transform is orthonormal, so they
hold the most of the blocked part's energy, reported per vertex). A term is packed into one
int32: its index in the high 16 bits, its value as float16 in the low 16 (0.05 % of the value),
so a term costs 4 bytes. Face sizes up to 64 (6 x 64^2 = 24,576 indices) fit 16 bits.

The same visibility projects onto SH too (bake's `bands`): Auto compares both bases on one bake."""
import math

import numpy as np

from ..basis import haar, irradiance, sh
from ..image import cubemap, layouts
from ..image.pixels import LUMINANCE
from . import rays
from .sh import unshadowed

__all__ = ["MAX_FACE", "TERMS", "texels", "aims", "bake", "pack", "unpack", "terms_size", "on_faces", "Terms", "Unshadowed",
           "relight"]

MAX_FACE = 64
TERMS = 256  # per vertex by default: 99.6 % of an open or half-shadowed vertex's energy at face 32


def texels(n):
    """Directions (6 N^2, 3) and exact solid angles (6 N^2,) of a cube's texels, in index order."""
    cubemap.check_face_size(n)
    if n > MAX_FACE:
        raise ValueError(f"Haar transfer needs a face size of at most {MAX_FACE}, got {n}")
    return cubemap.directions(n).reshape(-1, 3), np.tile(cubemap.solid_angles(n).reshape(-1), 6)


def aims(rgb, layout, n, image_from_world=None):
    """Where each texel's ray looks (6 n^2, 3): the light's centroid inside it, the mean direction
    of its pixels weighted by luminance x solid angle (the centre where it holds no light). One
    ray estimates a texel's visibility; aimed where its light is, a sun's shadow edge falls where
    the sun casts it, not up to half a texel away (1.4 degrees at face 32)."""
    centres, _ = texels(n)
    dirs, omega = layouts.grid(layout, *rgb.shape[:2])
    world = (dirs if image_from_world is None else dirs @ np.asarray(image_from_world)).reshape(-1, 3)
    face, row, col = cubemap.texel_of(world, n)
    texel = (face * n + row) * n + col
    weight = np.maximum(rgb.reshape(-1, 3) @ LUMINANCE, 0.0) * omega.reshape(-1)
    mean = np.stack([np.bincount(texel, weight * world[:, k], len(centres)) for k in range(3)], axis=1)
    length = np.linalg.norm(mean, axis=1, keepdims=True)
    return np.where(length > 1e-30, mean / np.maximum(length, 1e-30), centres)


def pack(index, values):
    """Terms (index, value) (..., K) -> int32 (..., K): index << 16 | float16 bits of value."""
    bits = np.asarray(values, np.float32).astype(np.float16).view(np.uint16).astype(np.uint32)
    return ((np.asarray(index, np.uint32) << 16) | bits).view(np.int32)


def unpack(packed):
    """int32 terms (..., K) -> (index int64, value float32)."""
    word = np.asarray(packed, np.int32).view(np.uint32)
    return (word >> 16).astype(np.int64), (word & 0xFFFF).astype(np.uint16).view(np.float16).astype(np.float32)


def terms_size(terms):
    """Bytes per vertex of a transfer with `terms` terms: the terms, and the vertex's normal
    (3 float32), at which the relight reads the unshadowed diffuse."""
    return 4 * int(terms) + 12


def _keep(coeffs, terms):
    """The `terms` largest |coefficients| per row (sorted by index) and their share of each row's energy."""
    terms = min(int(terms), coeffs.shape[1])
    index = np.sort(np.argpartition(-np.abs(coeffs), terms - 1, axis=1)[:, :terms], axis=1)
    kept = np.take_along_axis(coeffs, index, axis=1)
    total = np.einsum("vi,vi->v", coeffs, coeffs)
    share = np.where(total > 0, np.einsum("vi,vi->v", kept, kept) / np.where(total > 0, total, 1.0), 1.0)
    return index, kept, share


def bake(points, normals, occluded, n, terms=TERMS, bands=0, offset=1e-4, aim=None):
    """The blocked part B of vertices at `points` (N, 3) with unit `normals` on faces of size n: a
    generator of the fraction done, returning (packed terms (N, terms) int32, energy kept (N,)
    float32, SH transfer T (N, bands^2) float32 of the same visibility, or None without `bands`).
    `occluded(origins, directions)` tells which rays meet the scene; one ray per texel in each
    vertex's hemisphere (about 3 n^2), along `aim` (6 n^2, 3) where given (aims()), else the
    texels' centres. A vertex with a zero normal blocks nothing and gets no SH."""
    dirs, solid = texels(n)
    toward = dirs if aim is None else np.asarray(aim, np.float64)
    points, normals = np.asarray(points, np.float64), np.asarray(normals, np.float64)
    usable = np.linalg.norm(normals, axis=1) > 1e-12
    unit = np.where(usable[:, None], normals, (0.0, 0.0, 1.0))
    terms = min(int(terms), 6 * n * n)
    packed, share = np.zeros((len(points), terms), np.int32), np.ones(len(points), np.float32)
    basis = sh.evaluate(dirs, bands) * solid[:, None] if bands else None
    projected = np.zeros((len(points), sh.count(bands)), np.float32) if bands else None
    spans = rays.chunks(len(points), 3 * n * n)
    for done, (s, e) in enumerate(spans, 1):
        cos = np.maximum(unit[s:e] @ dirs.T, 0.0)
        v, t = np.nonzero(cos > 0)
        hit = np.asarray(occluded(points[s:e][v] + offset * unit[s:e][v], toward[t]))
        blocked = np.zeros_like(cos)
        blocked[v, t] = np.where(hit, cos[v, t], 0.0)
        blocked *= (usable[s:e] / np.maximum(cos @ solid, 1e-30))[:, None]  # B = (1 - V) cos / sum(cos dOmega)
        coeffs = haar.forward((blocked * np.sqrt(solid)).reshape(e - s, 6, n, n, 1)).reshape(e - s, -1)
        index, kept, share[s:e] = _keep(coeffs, terms)
        packed[s:e] = pack(index, kept)
        if bands:
            projected[s:e] = (unshadowed(unit[s:e], bands) - blocked @ basis) * usable[s:e, None]
        yield done / len(spans)
    return packed, share, projected


def on_faces(index, n_from, n):
    """Lighting term indices on faces of size n_from as indices on faces of size n, -1 where a
    term is finer than n resolves. The non-standard decomposition keeps a face's coarser levels
    in its top-left block, and the coarse block of a finer transform is the coarser transform
    (to the texels' solid-angle variation across a 2x2 block), so a transfer baked on 32^2 faces
    relights a world projected on 64^2 with the world's terms down to its own finest level."""
    face, rest = np.divmod(np.asarray(index, np.int64), n_from * n_from)
    row, col = np.divmod(rest, n_from)
    inside = (row < n) & (col < n)
    return np.where(inside, face * n * n + row * n + col, -1)


class Terms:
    """A bake's packed terms (N, K) on faces of size n, indexed by term: a vertex's value of term
    t, for every vertex that kept t, is found without reading the others, so gathering at k
    lighting terms costs what those k hold (a turn of the world changes every kept index:
    reading all N K words took 40 ms at 10 k vertices, this 1-3 ms). 4 bytes a term more."""

    def __init__(self, packed, n):
        self.packed, self.n = np.asarray(packed, np.int32), n
        high = self.packed.view(np.uint16).reshape(*self.packed.shape, 2)[..., 1].ravel()  # little-endian
        self.order = np.argsort(high, kind="stable").astype(np.int32)
        self.starts = np.searchsorted(high[self.order], np.arange(6 * n * n + 1)).astype(np.int64)

    def at(self, index, n_light):
        """The terms at the lighting's kept terms (`index` on faces of size n_light): (N, k)
        float32, 0 where a vertex kept no such term. With it a relight is one small dense product,
        and a value edit of the lighting needs nothing else."""
        mapped = on_faces(index, n_light, self.n)
        columns = np.flatnonzero(mapped >= 0)
        first, count = self.starts[mapped[columns]], np.diff(self.starts)[mapped[columns]]
        ends = np.cumsum(count)
        position = self.order[np.repeat(first - ends + count, count) + np.arange(ends[-1] if len(ends) else 0)]
        words = self.packed.ravel()[position].view(np.uint32)
        out = np.zeros((len(self.packed), len(index)), np.float32)
        out[position // self.packed.shape[1], np.repeat(columns, count)] = \
            (words & 0xFFFF).astype(np.uint16).view(np.float16)
        return out


class Unshadowed:
    """E(n) / pi of Haar lighting at fixed normals (a mesh's baked ones; zero normals get 0),
    kept up to date by each change of the lighting alone (basis.haar.by_tiles), so an edit of a
    term costs what it covers. Normals repeat on flat parts, so each distinct one is summed once;
    the tile table costs 4 bytes per tile and distinct normal, and above `budget` bytes every
    term is summed texel by texel instead."""

    def __init__(self, normals, n, budget=64 << 20):
        unique, inverse = np.unique(np.asarray(normals, np.float32), axis=0, return_inverse=True)
        self.inverse, self.n = np.ravel(inverse), n
        self.normals, self.lit = unique.astype(np.float64), np.any(unique != 0, axis=1)
        tiles = 6 * (n // math.gcd(n, haar.EDIT_TILE)) ** 2
        fits = len(unique) * tiles * 4 <= budget
        self.table = irradiance.tile_transfer(n, self.normals, haar.EDIT_TILE) if fits else None
        self.coeffs, self.e = np.zeros((6 * n * n, 3)), np.zeros((len(unique), 3))

    def __call__(self, index, rgb):
        new = np.zeros_like(self.coeffs)
        new[np.asarray(index, np.int64)] = np.reshape(rgb, (-1, 3))
        self.e += haar.by_tiles(new - self.coeffs, self.n, self.normals, self.table)
        self.coeffs = new
        # take, not fancy indexing: 4 ms instead of 17 at a million texels of one floor's normal
        return np.take((self.e * (self.lit[:, None] / math.pi)).astype(np.float32), self.inverse, axis=0)


def relight(matrix, rgb, open_):
    """Shadowed outgoing radiance per unit albedo, max(0, E(n) / pi - B . l): (N, 3) from the
    unshadowed diffuse per unit albedo at the vertices `open_` (N, 3), Terms.at()'s matrix (N, k)
    and the lighting's kept values (k, 3)."""
    return np.maximum(open_ - matrix @ np.asarray(rgb, np.float32).reshape(-1, 3), 0.0)
