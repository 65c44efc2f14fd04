"""Diffuse irradiance from radiance: the SH route (Lambert A_l), the brute-force integral, and
the same integral over a cube map by tiles."""
import math

import numpy as np

from .. import progress as pg
from ..image import cubemap
from . import sh

__all__ = ["lambert", "convolve", "evaluate", "brute_force", "over_cube", "tile_transfer"]


def lambert(bands):
    """A_l for l < bands (Ramamoorthi-Hanrahan): the clamped-cosine kernel's SH weights.

    Even l: 2pi (-1)^(l/2-1) / ((l+2)(l-1)) * C(l, l/2) / 2^l, with C(l, l/2) / 2^l built by its
    ratio recurrence instead of factorials so that high bands do not overflow.
    """
    a = np.zeros(bands)
    a[0] = math.pi
    if bands > 1:
        a[1] = 2.0 * math.pi / 3.0
    central = 1.0  # C(l, l/2) / 2^l
    for l in range(2, bands, 2):
        central *= (l - 1.0) / l
        a[l] = 2.0 * math.pi * (-1.0) ** (l // 2 - 1) / ((l + 2.0) * (l - 1.0)) * central
    return a


def convolve(coeffs):
    """Radiance coefficients (n*n, 3) -> irradiance coefficients A_l L_lm."""
    l, _ = sh.degrees(sh.bands_of(len(coeffs)))
    return coeffs * lambert(l.max() + 1)[l, None]


def evaluate(coeffs, normals, chunk=8192):
    """Irradiance E(n) (N, 3) of radiance coefficients at unit normals (N, 3)."""
    bands = sh.bands_of(len(coeffs))
    e = convolve(coeffs)
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    return np.concatenate([sh.evaluate(n[s : s + chunk], bands) @ e for s in range(0, len(n), chunk)])


def brute_force(directions, values, weights, normals, chunk=4096, progress=None):
    """E(n) = sum over samples of L * max(0, n.w) * dOmega: the reference integral.

    Cosines and per-chunk sums in float32 (cache-sized chunks), chunk totals in float64.
    """
    d = np.asarray(directions, dtype=np.float32).reshape(-1, 3)
    lw = (np.asarray(values, dtype=np.float64).reshape(len(d), -1)[:, :3]
          * np.reshape(weights, (-1, 1))).astype(np.float32)
    n = np.asarray(normals, dtype=np.float32).reshape(-1, 3)
    out = np.zeros((len(n), 3))
    for s in range(0, len(d), chunk):
        cos = n @ d[s : s + chunk].T
        out += np.maximum(cos, 0.0, out=cos) @ lw[s : s + chunk]
        pg.report(progress, (s + chunk) / len(d))
    return out


def _tiles(a, t):
    """(6, N, N, C) -> (6 (N/t)^2, t^2, C): the cube's t x t tiles."""
    n = a.shape[1]
    return a.reshape(6, n // t, t, n // t, t, -1).transpose(0, 1, 3, 2, 4, 5).reshape(-1, t * t, a.shape[-1])


def _geometry(n, t):
    """The cube's t x t tiles: texel directions (tiles, t^2, 3), unit centres (tiles, 3), and each
    tile's reach, the sine of its angular radius: a normal whose |cosine| to the centre is at
    least that has the whole tile on one side of its horizon."""
    dirs = _tiles(cubemap.directions(n), t)
    centre = dirs.sum(1)
    centre /= np.linalg.norm(centre, axis=-1, keepdims=True)
    reach = np.sqrt(np.maximum(1.0 - np.min(np.einsum("tkd,td->tk", dirs, centre), axis=1) ** 2, 0.0)) + 1e-12
    return dirs, centre, reach


def _crossed(c, reach):
    """(tile, normals whose horizon crosses it) for the cosines c (normals, tiles) to tile centres."""
    for i in np.flatnonzero(np.any(np.abs(c) < reach, axis=0)):
        yield i, np.flatnonzero(np.abs(c[:, i]) < reach[i])


def over_cube(radiance, normals, tile=8):
    """E(n) (M, 3) of a cube map (6, N, N, 3) at unit normals: the brute-force sum over its texel
    centres, exactly, but by tiles. The clamped cosine is linear where it is not clamped, so a
    tile wholly above a normal's horizon adds n . (its sum of L dOmega d) at once, a tile wholly
    below adds nothing, and only the tiles that the horizon crosses are summed texel by texel.
    Dark tiles are skipped, so a change to a few terms costs in proportion to what it covers."""
    n = radiance.shape[1]
    t = math.gcd(n, tile)
    dirs, centre, reach = _geometry(n, t)
    light = _tiles(radiance * cubemap.solid_angles(n)[None, ..., None], t)[..., :3]
    lit = np.any(light != 0, axis=(1, 2))
    dirs, centre, reach, light = dirs[lit], centre[lit], reach[lit], light[lit]
    moment = np.einsum("tkd,tkc->tdc", dirs, light)  # per tile: sum of L dOmega d, per channel
    normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    c = normals @ centre.T
    above = (c >= reach).astype(np.float64)
    e = sum(normals[:, d : d + 1] * (above @ moment[:, d, :]) for d in range(3))
    for i, rows in _crossed(c, reach):
        cos = normals[rows] @ dirs[i].T
        e[rows] += np.maximum(cos, 0.0, out=cos) @ light[i]
    return e


def tile_transfer(n, normals, tile=8):
    """(M, 6 (N/t)^2) float32: the irradiance at each unit normal of each t x t tile of a cube of
    face size n lit by L = 1 / sqrt(dOmega), the radiance of a unit Haar-weighted value (haar.py).
    A change that is constant over tiles in that weighting is then its tile values times this,
    the same sum as over_cube's, precomputed."""
    t = math.gcd(n, tile)
    dirs, centre, reach = _geometry(n, t)
    weight = _tiles(np.sqrt(cubemap.solid_angles(n))[None, ..., None].repeat(6, axis=0), t)[..., 0]
    normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    c = normals @ centre.T
    out = np.where(c >= reach, normals @ np.einsum("tkd,tk->td", dirs, weight).T, 0.0).astype(np.float32)
    for i, rows in _crossed(c, reach):
        cos = normals[rows] @ dirs[i].T
        out[rows, i] = np.maximum(cos, 0.0, out=cos) @ weight[i]
    return out
