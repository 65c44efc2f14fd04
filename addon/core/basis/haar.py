"""Orthonormal Haar wavelets on cube maps (Ng, Ramamoorthi and Hanrahan 2003).

Each face is transformed with the non-standard 2D decomposition, in place: the face's scaling
coefficient at [0, 0], and at each level s = 1, 2, 4, ... N/2 the horizontal, vertical and
diagonal details in [0:s, s:2s], [s:2s, 0:s] and [s:2s, s:2s]. The transform acts on L * sqrt(dOmega),
so dot products of coefficient vectors are integrals over the sphere. A coefficient's global index
is face * N^2 + row * N + column. RGB share one set of kept indices: one set costs a third of the
index storage, and the terms that matter (the means and coarse levels) matter in every channel.
"""
import functools
import threading

import numpy as np

from ..image import cubemap, sphere
from ..image.pixels import LUMINANCE
from . import irradiance

__all__ = ["RULES", "SQRT_HALF", "step", "forward", "inverse", "analyse", "synthesise", "support_side",
           "support_fraction", "scores", "select", "turned", "irradiance_of", "map_normals", "irradiance_map", "edit_table", "map_change", "by_tiles"]

RULES = ("MAGNITUDE", "AREA", "IRRADIANCE")
SQRT_HALF = np.sqrt(0.5)
EDIT_TILE = 8  # irradiance.over_cube's tiles; map_change takes terms constant on them from edit_table
TABLE_FACE_MAX = 64  # edit_table is 6 (N/8)^2 tiles x 16384 normals of float32: 25 MB at 64, 100 MB at 128


def step(x, axis, orthonormal=True):
    """One 1D Haar level along `axis`: (averages, details) of neighbouring pairs."""
    a, b = np.take(x, range(0, x.shape[axis], 2), axis), np.take(x, range(1, x.shape[axis], 2), axis)
    scale = SQRT_HALF if orthonormal else 0.5
    return (a + b) * scale, (a - b) * scale


def forward(faces):
    """(..., N, N, ...) per-face arrays, face axes at -3 and -2 -> Haar coefficients, same shape."""
    out = np.array(faces, dtype=np.float64)
    size = out.shape[-2]
    while size > 1:
        block = out[..., :size, :size, :]
        low, high = step(block, -2)  # columns
        ll, lh = step(low, -3)  # rows of the averages
        hl, hh = step(high, -3)
        half = size // 2
        out[..., :half, :half, :], out[..., :half, half:size, :] = ll, hl
        out[..., half:size, :half, :], out[..., half:size, half:size, :] = lh, hh
        size = half
    return out


def _unstep(low, high, axis):
    a, b = (low + high) * SQRT_HALF, (low - high) * SQRT_HALF
    shape = list(low.shape)
    shape[axis] *= 2
    out = np.empty(shape)
    idx = [slice(None)] * len(shape)
    idx[axis] = slice(0, None, 2)
    out[tuple(idx)] = a
    idx[axis] = slice(1, None, 2)
    out[tuple(idx)] = b
    return out


def inverse(coeffs):
    """Inverse of forward()."""
    out = np.array(coeffs, dtype=np.float64)
    n, size = out.shape[-2], 1
    while size < n:
        two = 2 * size
        ll, hl = out[..., :size, :size, :], out[..., :size, size:two, :]
        lh, hh = out[..., size:two, :size, :], out[..., size:two, size:two, :]
        low, high = _unstep(ll, lh, -3), _unstep(hl, hh, -3)
        out[..., :two, :two, :] = _unstep(low, high, -2)
        size = two
    return out


def analyse(radiance):
    """Cube radiance (6, N, N, 3) -> Haar coefficients (6 N^2, 3) of L * sqrt(dOmega)."""
    n = radiance.shape[1]
    weighted = radiance * np.sqrt(cubemap.solid_angles(n))[None, ..., None]
    return forward(weighted).reshape(-1, 3)


def _weighted(index, rgb, n):
    """The kept terms' L * sqrt(dOmega) on the cube (6, N, N, 3)."""
    coeffs = np.zeros((6 * n * n, 3))
    coeffs[np.asarray(index, dtype=np.int64)] = np.reshape(rgb, (-1, 3))
    return inverse(coeffs.reshape(6, n, n, 3))


def synthesise(index, rgb, n):
    """Cube radiance (6, N, N, 3) of the kept terms."""
    return _weighted(index, rgb, n) / np.sqrt(cubemap.solid_angles(n))[None, ..., None]


def support_side(n):
    """Each coefficient's support, as its side in texels (6 N^2,): N for the scaling terms."""
    level = np.maximum.outer(np.arange(n), np.arange(n))
    size = np.where(level == 0, 1, 2 ** np.floor(np.log2(np.maximum(level, 1))).astype(int))
    return np.tile((n // size).reshape(-1), 6)


def support_fraction(n):
    """Each coefficient's support, as a fraction of its face (6 N^2,): 1 for the scaling terms."""
    return (support_side(n) / n) ** 2


@functools.lru_cache(maxsize=4)
def _irradiance_norms(n, normals=512):
    """Per coefficient: the RMS over normals of its basis function's irradiance (read-only)."""
    dirs = cubemap.directions(n).reshape(-1, 3)
    kernel = np.maximum(sphere.fibonacci(normals) @ dirs.T, 0.0)  # (normals, texels)
    kernel *= np.sqrt(np.tile(cubemap.solid_angles(n).reshape(-1), 6))
    transfer = forward(kernel.reshape(normals, 6, n, n)[..., None])[..., 0].reshape(normals, -1)
    norms = np.sqrt(np.mean(transfer**2, axis=0))
    norms.flags.writeable = False
    return norms


def scores(coeffs, rule):
    """Importance of each term under a selection rule, by luminance of |coefficient|."""
    n = int(round(np.sqrt(len(coeffs) / 6)))
    magnitude = np.abs(coeffs) @ LUMINANCE
    if rule == "MAGNITUDE":
        return magnitude
    if rule == "AREA":
        return magnitude * support_fraction(n)
    if rule == "IRRADIANCE":
        return magnitude * _irradiance_norms(n)
    raise ValueError(f"unknown rule {rule!r}; expected one of {', '.join(RULES)}")


def select(coeffs, k, rule="IRRADIANCE"):
    """Indices (sorted) of the k most important terms and their RGB values."""
    k = min(int(k), len(coeffs))
    keep = np.sort(np.argsort(-scores(coeffs, rule), kind="stable")[:k])
    return keep, coeffs[keep]


def turned(index, rgb, n, matrix, terms, rule="IRRADIANCE"):
    """The kept terms of d -> f(matrix @ d), f being the radiance of the terms (index, rgb):
    Haar does not rotate, so the cube of the terms is resampled, turned, energy-exactly
    (cubemap.from_grid: a texel's energy is shared by area among the texels it overlaps; read by
    nearest texel, a sun's energy moved in sixteenths and popped 22 % per 0.25 degree step), and
    its `terms` most important terms are kept again. 20 ms at face size 32."""
    cube = synthesise(index, rgb, n).reshape(6 * n, n, 3)
    dirs = (cubemap.directions(n) @ np.asarray(matrix, np.float64)).reshape(6 * n, n, 3)
    solid = np.broadcast_to(cubemap.solid_angles(n), (6, n, n)).reshape(6 * n, n)
    return select(analyse(cubemap.from_grid(cube, dirs, solid, n, per_texel=1)), terms, rule)


def irradiance_of(index, rgb, n, normals):
    """Irradiance (N, 3) of the kept terms at unit normals: the brute-force integral of the cube."""
    return irradiance.over_cube(synthesise(index, rgb, n), normals)


def map_normals(height, width):
    """The normals (H, W, 3) whose irradiance the lat-long map holds: its pixel centres, but the top
    and bottom rows at the poles. A lookup along +-Z clamps to those rows, so a floor or a ceiling
    reads its own irradiance (at the row centres, 0.7 degrees off, a floor under sunrise's low sun
    read 0.8 % off, more under a lower sun); normals within a row of the poles blend towards the
    pole's value."""
    dirs, _ = sphere.equirect_grid(height, width)
    dirs[0], dirs[-1] = (0.0, 0.0, 1.0), (0.0, 0.0, -1.0)
    return dirs


def irradiance_map(index, rgb, n, height, width):
    """Lat-long irradiance (H, W, 3) of the kept terms at map_normals, top row first: the texture
    the EEVEE node group samples by normal (bilinear, exact at those normals)."""
    return irradiance_of(index, rgb, n, map_normals(height, width).reshape(-1, 3)).reshape(height, width, 3)


def edit_table(n, height, width):
    """irradiance.tile_transfer at the map's pixel-centre normals (read-only), for map_change;
    None above TABLE_FACE_MAX. 0.3-0.5 s to build at face size 64, once: the projection's job
    builds it, and a lock keeps Blender's thread from building it a second time meanwhile."""
    with _table_lock:
        return _edit_table(n, height, width)


_table_lock = threading.Lock()


@functools.lru_cache(maxsize=2)
def _edit_table(n, height, width):
    if n > TABLE_FACE_MAX:
        return None
    table = irradiance.tile_transfer(n, map_normals(height, width).reshape(-1, 3), EDIT_TILE)
    table.flags.writeable = False
    return table


def map_change(old, new, n, height, width):
    """What irradiance_map gains going from the terms `old` to `new` ((index, rgb) pairs on
    faces of size n): the integral of the change alone (by_tiles), so an edit costs
    milliseconds at any level instead of a whole map."""
    coeffs = np.zeros((6 * n * n, 3))
    np.add.at(coeffs, np.asarray(new[0], dtype=np.int64), np.reshape(new[1], (-1, 3)))
    np.subtract.at(coeffs, np.asarray(old[0], dtype=np.int64), np.reshape(old[1], (-1, 3)))
    normals = map_normals(height, width).reshape(-1, 3)
    return by_tiles(coeffs, n, normals, edit_table(n, height, width)).reshape(height, width, 3)


def by_tiles(coeffs, n, normals, table):
    """Irradiance (M, 3) at unit normals of Haar coefficients (6 n^2, 3), mostly zero: terms
    constant on EDIT_TILE tiles (support of 2 tiles or more) are their tile values times `table`
    (irradiance.tile_transfer at the normals, or None), the finer ones go through
    irradiance.over_cube, whose dark tiles cost nothing. Both are the same texel sum."""
    changed = np.flatnonzero(np.any(coeffs != 0, axis=1))
    coarse = changed[support_side(n)[changed] >= 2 * EDIT_TILE] if table is not None else changed[:0]
    fine = np.setdiff1d(changed, coarse)
    e = np.zeros((len(normals), 3))
    if len(coarse):
        tiles = _weighted(coarse, coeffs[coarse], n)[:, ::EDIT_TILE, ::EDIT_TILE]
        e += table @ tiles.reshape(-1, 3).astype(np.float32)
    if len(fine):
        e += irradiance.over_cube(synthesise(fine, coeffs[fine], n), normals, EDIT_TILE)
    return e
