"""Projection of radiance onto SH: a fast separable path for equirect images, a general one for samples.

The image is taken as piecewise-constant radiance and each pixel's basis integral is exact:
analytic in phi (sinc factors), Gauss-Legendre in theta. So a 1x1 image is a constant world and
no row-centre sampling error remains. The equirect path costs H*W*(2n-1) + H*n^2: each pixel row
is summed against cos/sin(m phi) first, then the row sums against the row's Legendre integrals.
Rows go in chunks, so extra memory is bounded by the chunk size whatever the image size. Within a
row the sums run in float32 (BLAS), across rows in float64: 4k images stay within 1e-6 of a
float64 reference.
"""
from concurrent.futures import ThreadPoolExecutor
import functools
import math

import numpy as np

from .. import progress as pg
from ..image import layouts, sphere
from . import sh

__all__ = ["INTERLEAVED_MAX_BANDS", "CHUNK_BYTES", "project_equirect", "project_samples", "project"]

# Measured at 1k and 4k (bench/projection.py): up to this band count one GEMM on the interleaved
# RGB rows is memory-bound and fastest, best with large chunks; above it the 3x wasted flops of
# that layout cost more than de-interleaving rows, which is fastest on cache-sized chunks. The
# OpenBLAS of numpy 2 runs that GEMM about twice as fast, which moved the crossover at 4k from
# 5 bands (numpy 1.26: Blender 4.2 to 5.0) to 11 (numpy 2: 5.1 and later).
INTERLEAVED_MAX_BANDS = 5 if int(np.__version__.split(".")[0]) < 2 else 11
CHUNK_BYTES = 24 << 20


def _trig_table(width, bands, dtype):
    """(W, 2n-1): column integrals of cos(m phi), m = 0..n-1, then sin(m phi), m = 1..n-1.

    Integral over a column of width d = 2pi/W centred on phi_c: d * sinc(m/W) * cos(m phi_c).
    """
    m = np.arange(bands)
    angle = np.multiply.outer(sphere.equirect_phi(width), m)
    exact = np.sinc(m / width) * (2.0 * math.pi / width)
    table = np.concatenate([np.cos(angle) * exact, np.sin(angle[:, 1:]) * exact[1:]], axis=1)
    return table.astype(dtype)


@functools.lru_cache(maxsize=16)  # batches and model searches reuse one image size; <= 8 MB each
def _row_batch(start, stop, height, bands):
    table = _row_integrals(np.arange(start, stop), height, bands)
    table.flags.writeable = False
    return table


def _row_integrals(rows, height, bands):
    """(len(rows), n*n): integral of legendre(cos theta) sin theta over each pixel row."""
    points = 3 + -(-2 * bands // height)  # enough for a row spanning many oscillations
    x, w = np.polynomial.legendre.leggauss(points)
    half = math.pi / (2.0 * height)
    theta = (2.0 * np.asarray(rows)[:, None] + 1.0) * half + half * x
    values = sh.legendre(np.cos(theta), bands)
    return np.einsum("rqi,rq->ri", values, half * w * np.sin(theta))


@functools.lru_cache(maxsize=8)
def _kernel_tables(width, channels, bands, dtype, interleaved):
    """The trig tables of one kernel: interleaved (block-diagonal) or planar (folded)."""
    table = _trig_table(width, bands, dtype)
    if interleaved:
        k = table.shape[1]
        block = np.zeros((width, channels, 3, k), dtype)
        for c in range(3):
            block[:, c, c, :] = table
        return (block.reshape(width * channels, 3 * k),)
    # Columns c and c + W/2 differ by pi in phi: cos/sin(m phi) flip sign for odd m only,
    # so even m see the sum of the two halves and odd m their difference.
    half = table[: width // 2]
    m = np.concatenate([np.arange(bands), np.arange(1, bands)])
    even, odd = np.flatnonzero(m % 2 == 0), np.flatnonzero(m % 2 == 1)
    return even, odd, np.ascontiguousarray(half[:, even]), np.ascontiguousarray(half[:, odd])


class _RowSums:
    """Sums pixel rows against the trig table: (h, W, C) blocks -> (h, 3, 2n-1) float64."""

    def __init__(self, width, channels, bands, dtype, pool):
        self.bands, self.width, self.pool = bands, width, pool
        self.interleaved = bool(bands <= INTERLEAVED_MAX_BANDS or width % 2)
        tables = _kernel_tables(width, channels, bands, np.dtype(dtype), self.interleaved)
        if self.interleaved:
            (self.table,) = tables
        else:
            self.even, self.odd, self.table_even, self.table_odd = tables

    def __call__(self, block):
        h = block.shape[0]
        flat = block.reshape(h, -1)
        if self.interleaved:
            return (flat @ self.table).reshape(h, 3, -1)
        half, cut = self.width // 2, flat.shape[1] // 2
        folded = np.empty((2, h, 3, half), flat.dtype)

        def fold(start):  # de-interleave in worker threads; the GEMMs below thread inside BLAS
            x = flat[start : start + 32]
            for out, part in zip(folded[:, start : start + 32], (x[:, :cut] + x[:, cut:], x[:, :cut] - x[:, cut:])):
                out[...] = part.reshape(len(x), half, -1)[..., :3].transpose(0, 2, 1)

        list(self.pool.map(fold, range(0, h, 32)))
        out = np.empty((3 * h, 2 * self.bands - 1))
        out[:, self.even] = folded[0].reshape(3 * h, half) @ self.table_even
        out[:, self.odd] = folded[1].reshape(3 * h, half) @ self.table_odd
        return out.reshape(h, 3, -1)


def project_equirect(pixels, bands, progress=None):
    """SH coefficients (n*n, 3) of an equirect radiance image (H, W, C>=3), float64."""
    height, width, channels = pixels.shape
    if channels < 3:
        raise ValueError(f"need at least 3 colour channels, got {channels}")
    dtype = np.float64 if pixels.dtype == np.float64 else np.float32
    rows = max(1, CHUNK_BYTES // (width * channels * np.dtype(dtype).itemsize))
    with ThreadPoolExecutor(max_workers=2) as pool:
        row_sums = _RowSums(width, channels, bands, dtype, pool)
        parts = []
        for start in range(0, height, rows):
            parts.append(row_sums(np.asarray(pixels[start : start + rows], dtype=dtype)))
            pg.report(progress, (start + rows) / height)
        sums = np.concatenate(parts)

    _, m = sh.degrees(bands)
    column = np.where(m >= 0, m, bands - 1 - m)  # which trig sum each coefficient uses
    out = np.zeros((sh.count(bands), 3))
    step = max(1, (1 << 20) // sh.count(bands))  # Legendre rows per batch: bounded memory
    for start in range(0, height, step):
        stop = min(start + step, height)
        weights = _row_batch(start, stop, height, bands)
        for k in range(2 * bands - 1):
            same = column == k
            out[same] += weights[:, same].T @ sums[start:stop, :, k]
    return out


def project_samples(directions, values, weights, bands, chunk=1 << 16, progress=None):
    """SH coefficients (n*n, 3) of radiance samples: sum of value * Y(direction) * weight, float64."""
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    v = np.asarray(values, dtype=np.float64).reshape(len(d), -1)[:, :3]
    w = np.asarray(weights, dtype=np.float64).reshape(-1)
    out = np.zeros((sh.count(bands), 3))
    for start in range(0, len(d), chunk):
        sl = slice(start, start + chunk)
        out += sh.evaluate(d[sl], bands).T @ (v[sl] * w[sl, None])
        pg.report(progress, (start + chunk) / len(d))
    return out


def project(pixels, layout, bands, progress=None):
    """SH coefficients of a radiance image in any supported layout."""
    if layout == "EQUIRECTANGULAR":
        return project_equirect(pixels, bands, progress)
    dirs, weights = layouts.grid(layout, *pixels.shape[:2])
    keep = weights > 0
    return project_samples(dirs[keep], pixels[keep], weights[keep], bands, progress=progress)
