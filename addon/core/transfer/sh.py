"""SH transfer vectors from the visibility of a bake's rays, and the relight L . T.

T_v,i = integral of V(w) max(0, n.w) / pi Y_i(w) dw, estimated from D cosine-distributed rays
(each ray then weighs 1/D) with the unshadowed integral A_l Y_i(n) / pi, known exactly, as a
control variate scaled by the visible fraction f:

    T = (1/D) sum_visible Y(w) + f (A_l Y(n) / pi - (1/D) sum_all Y(w))

so an unoccluded vertex gets the exact Lambert kernel (the unshadowed preview), a vertex that
sees nothing gets exactly 0, and what lies between keeps the plain estimate's mean.

Relit values are clamped at 0 (the preview's unshadowed SH is not: it is the contract's E)."""
import math

import numpy as np

from ..basis import irradiance, sh
from . import rays

__all__ = ["unshadowed", "from_visibility", "bake", "bounce", "relight"]

_DIRECTIONS = 1 << 14  # evaluated at once: SH values stay in cache-sized blocks at any band count (measured)


def unshadowed(normals, bands):
    """The transfer of an unoccluded vertex: A_l Y_i(n) / pi, (N, n*n)."""
    l, _ = sh.degrees(bands)
    return sh.evaluate(normals, bands) * (irradiance.lambert(bands)[l] / math.pi)


def from_visibility(normals, dirs, visible, bands):
    """T (N, n*n) from each vertex's ray directions (N, D, 3) and their visibility (N, D)."""
    n_vertices, count = visible.shape
    per = max(1, _DIRECTIONS // count)
    seen, every = np.empty((n_vertices, sh.count(bands))), np.empty((n_vertices, sh.count(bands)))
    for s in range(0, n_vertices, per):
        y = sh.evaluate(dirs[s : s + per].reshape(-1, 3), bands).reshape(-1, count, sh.count(bands))
        seen[s : s + per] = np.einsum("vd,vdi->vi", visible[s : s + per].astype(np.float64), y) / count
        every[s : s + per] = y.mean(axis=1)
    fraction = visible.mean(axis=1, keepdims=True)
    return seen + fraction * (unshadowed(normals, bands) - every)


def bake(points, normals, occluded, bands, count=256, offset=1e-4):
    """Transfer vectors (N, n*n) float32 of vertices at `points` (N, 3) with unit `normals`,
    `count` rays each; `occluded(origins, directions)` tells which rays meet the scene. Rays leave
    `offset` along the normal, off the vertex's own faces. A vertex with a zero normal (no face,
    or only degenerate ones) gets 0. Generator: yields the fraction done after each chunk and
    returns the transfer, so a caller may spread it over its own event loop."""
    points, normals = np.asarray(points, np.float64), np.asarray(normals, np.float64)
    length = np.linalg.norm(normals, axis=1)
    usable = length > 1e-12
    unit = np.where(usable[:, None], normals / np.where(usable, length, 1.0)[:, None], (0.0, 0.0, 1.0))
    out = np.zeros((len(points), sh.count(bands)), np.float32)
    spans = rays.chunks(len(points), count)
    for done, (s, e) in enumerate(spans, 1):
        n = unit[s:e]
        dirs = rays.directions(n, s, count)
        origins = np.broadcast_to((points[s:e] + offset * n)[:, None], dirs.shape)
        hit = np.asarray(occluded(origins.reshape(-1, 3), dirs.reshape(-1, 3))).reshape(e - s, count)
        out[s:e] = from_visibility(n, dirs, ~hit, bands) * usable[s:e, None]
        yield done / len(spans)
    return out


def bounce(points, normals, hits, direct, albedo, count=256, offset=1e-4):
    """One interreflected bounce (Sloan et al. 2002): the light a vertex gets from the surfaces its
    rays hit, each a diffuse reflector of `albedo` (per occluder vertex) lit by its own direct
    transfer `direct` (per occluder vertex, n*n): with cosine-distributed rays,
    T1_v = (1/D) sum over rays that hit of albedo_q T0_q, q the occluder vertex nearest the hit.
    `hits(origins, directions)` gives (hit, q). Generator as bake(); returns T1 (N, n*n) float32."""
    points, normals = np.asarray(points, np.float64), np.asarray(normals, np.float64)
    usable = np.linalg.norm(normals, axis=1) > 1e-12
    unit = np.where(usable[:, None], normals, (0.0, 0.0, 1.0))
    reflected = (np.asarray(albedo, np.float64)[:, None] * direct).astype(np.float32)
    out = np.zeros((len(points), direct.shape[1]), np.float32)
    spans = rays.chunks(len(points), count)
    for done, (s, e) in enumerate(spans, 1):
        dirs = rays.directions(unit[s:e], s, count)
        origins = np.broadcast_to((points[s:e] + offset * unit[s:e])[:, None], dirs.shape)
        hit, which = hits(origins.reshape(-1, 3), dirs.reshape(-1, 3))
        seen = np.where(hit, which, 0).reshape(e - s, count)
        weight = hit.reshape(e - s, count) / np.float32(count)
        per = max(1, _DIRECTIONS // count)  # reflected[seen] of a few vertices at a time
        for a in range(0, e - s, per):
            out[s + a : s + a + per] = np.einsum("vd,vdi->vi", weight[a : a + per], reflected[seen[a : a + per]])
        out[s:e] *= usable[s:e, None]
        yield done / len(spans)
    return out


def relight(transfer, coeffs):
    """Shadowed outgoing radiance per unit albedo, max(0, L . T): (N, 3) from transfer (N, n*n)
    and radiance coefficients (m*m, 3). Bands present in only one of them count as zero. A
    truncated L . T rings below zero in deep shadow (a contact, a crease), where 0 is nearer the
    truth than any negative light."""
    k = min(transfer.shape[1], len(coeffs))
    return np.maximum(transfer[:, :k] @ np.asarray(coeffs[:k], np.float32), 0.0)
