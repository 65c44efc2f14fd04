"""The truth every error estimate is measured against: the image merged into a few thousand
pixels, and the brute-force irradiance of those at equal-area normals."""
import math

import numpy as np

from .. import progress as pg
from ..basis import irradiance
from ..image import layouts, sphere
from ..image.pixels import LUMINANCE
from . import metrics

__all__ = ["ESTIMATE_PIXELS", "ESTIMATE_NORMALS", "MIN_ROWS", "coarsen", "coarse", "reference", "estimate_errors"]

ESTIMATE_PIXELS = 1 << 14  # the image is coarsened to about this many pixels for the estimate
ESTIMATE_NORMALS = 512
MIN_ROWS = 64  # at least this many rows are integrated: a constant world then estimates to 6e-5 RMS


# Added to each pixel's luminance when weighting directions, so a black block still gets its
# geometric mean direction.
_TINY = 1e-12


def coarsen(directions, values, weights, factor):
    """Merges factor x factor pixel blocks: solid angles add, radiance averages, and the
    direction is the energy-weighted mean (luminance x solid angle), so a sun stays where it
    is instead of moving to its block's centre."""
    if factor <= 1:
        return directions, values, weights
    h, w = weights.shape
    ph, pw = -h % factor, -w % factor  # pad with zero-weight pixels to whole blocks
    pad = lambda a: np.pad(a, [(0, ph), (0, pw)] + [(0, 0)] * (a.ndim - 2))
    d, v, wt = pad(directions), pad(values), pad(weights)
    shape = ((h + ph) // factor, factor, (w + pw) // factor, factor)
    block_sum = lambda a: a.reshape(shape + a.shape[2:]).sum(axis=(1, 3))
    total = block_sum(wt)
    mean_v = block_sum(v * wt[..., None]) / np.where(total > 0, total, 1.0)[..., None]
    d = block_sum(d * ((v @ LUMINANCE + _TINY) * wt)[..., None])
    d /= np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-30)
    return d, mean_v, total


def coarse(rgb, layout, budget=ESTIMATE_PIXELS, progress=None):
    """(directions, radiance, solid angles) of the image merged into about `budget` pixels. A
    lat-long of fewer than MIN_ROWS rows is split into smaller pixels of the same radiance first:
    a plain-colour world is a 2x1 image, and two pixel-centre samples cannot integrate it."""
    height, width = rgb.shape[:2]
    if layout == "EQUIRECTANGULAR" and height < MIN_ROWS:
        k = -(-MIN_ROWS // height)
        rgb = np.repeat(np.repeat(rgb, k, axis=0), k, axis=1)
        height, width = rgb.shape[:2]
    factor = math.ceil(math.sqrt(height * width / budget))
    if layout != "EQUIRECTANGULAR":
        dirs, weights = layouts.grid(layout, height, width)
        return coarsen(dirs, rgb, weights, factor)
    return _coarse_equirect(rgb, factor, progress)


def _coarse_equirect(rgb, factor, progress=None):
    """coarsen() for an equirect image without its full-size direction grid: a pixel's solid
    angle depends on its row only and its direction is separable in rows and columns, so
    blocks sum columns in float32, then weighted rows. Rows go in chunks of whole blocks:
    memory stays bounded at any image size."""
    height, width = rgb.shape[:2]
    z, band = sphere.equirect_rows(height)
    phi = sphere.equirect_phi(width)
    cols = np.arange(0, width, factor)
    count = np.diff(np.append(cols, width))  # columns per block (the last may be short)
    cos, sin = np.cos(phi).astype(np.float32), np.sin(phi).astype(np.float32)
    luminance = LUMINANCE.astype(np.float32)
    parts, step = [], factor * max(1, (1 << 21) // (factor * width))
    for start in range(0, height, step):
        rows = np.arange(start, min(start + step, height))
        w = band[rows] * (2.0 * math.pi / width)
        heads = np.arange(0, len(rows), factor)
        energy = np.add.reduceat(np.add.reduceat(rgb[rows], cols, axis=1) * w[:, None, None], heads, axis=0)
        row_w = np.add.reduceat(w, heads)
        weights = row_w[:, None] * count[None, :]
        y = rgb[rows] @ luminance + np.float32(_TINY)  # energy weights for the direction
        row_sum = lambda a, k: np.add.reduceat(np.add.reduceat(a, cols, axis=1) * k[:, None], heads, axis=0)
        ws = w * np.sqrt(1.0 - z[rows] ** 2)
        d = np.stack([row_sum(y * cos, ws), row_sum(y * sin, ws), row_sum(y, w * z[rows])], -1)
        parts.append((d / np.linalg.norm(d, axis=-1, keepdims=True), energy / weights[..., None], weights))
        pg.report(progress, (start + step) / height)
    return tuple(np.concatenate(p) for p in zip(*parts))


def reference(rgb, layout, image_from_world=None, normals=None, budget=ESTIMATE_PIXELS, progress=None):
    """(normals, brute-force irradiance there) of the coarsened image, in world axes when
    image_from_world is given: the truth every error estimate is measured against. The normals
    default to ESTIMATE_NORMALS equal-area ones."""
    dirs, values, weights = coarse(rgb, layout, budget, pg.span(progress, 0.0, 0.5))
    if image_from_world is not None:
        dirs = dirs @ np.asarray(image_from_world)
    normals = sphere.fibonacci(ESTIMATE_NORMALS) if normals is None else normals
    return normals, irradiance.brute_force(dirs, values, weights, normals, progress=pg.span(progress, 0.5, 1.0))


def estimate_errors(rgb, layout, model, image_from_world=None, progress=None):
    """Irradiance error of model(normals) -> E against reference()."""
    normals, truth = reference(rgb, layout, image_from_world, progress=progress)
    return metrics.errors(model(normals), truth)
