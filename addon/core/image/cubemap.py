"""Cube maps in Blender's axes: face order, texel directions, exact solid angles, resampling.

Faces in storage order, each seen from the centre with its texel (row i, column j) at face
coordinates a = -1 + (2j+1)/N (left to right), b = 1 - (2i+1)/N (top to bottom), direction
forward + a * right + b * up, normalised:

    face   forward   right   up
    0 +X   +X        -Y      +Z
    1 -X   -X        +Y      +Z
    2 +Y   +Y        +X      +Z
    3 -Y   -Y        -X      +Z
    4 +Z   +Z        +Y      +X
    5 -Z   -Z        -Y      +X

Cross layouts put the faces on a grid of N x N cells as seen from inside, Z up, so that
neighbouring cells share edges (cells marked * are the face turned 180 degrees):

    horizontal (4 x 3)         vertical (3 x 4)
         +Z*                        +Z*
    +Y   +X   -Y   -X          +Y   +X   -Y
         -Z                         -Z
                                    -X*
"""
import math

import numpy as np

from .. import progress as pg
from . import sphere

__all__ = ["FACES", "CROSSES", "check_face_size", "directions", "solid_angles", "texel_of", "from_grid",
           "from_equirect", "cross_grid"]

FACES = np.array([  # forward, right, up
    [[1, 0, 0], [0, -1, 0], [0, 0, 1]],
    [[-1, 0, 0], [0, 1, 0], [0, 0, 1]],
    [[0, 1, 0], [1, 0, 0], [0, 0, 1]],
    [[0, -1, 0], [-1, 0, 0], [0, 0, 1]],
    [[0, 0, 1], [0, 1, 0], [1, 0, 0]],
    [[0, 0, -1], [0, -1, 0], [1, 0, 0]],
], dtype=np.float64)


CROSSES = {  # layout: (cells across, cells down, {(cell row, cell column): (face, turned)})
    "HORIZONTAL_CROSS": (4, 3, {(0, 1): (4, True), (1, 0): (2, False), (1, 1): (0, False),
                                (1, 2): (3, False), (1, 3): (1, False), (2, 1): (5, False)}),
    "VERTICAL_CROSS": (3, 4, {(0, 1): (4, True), (1, 0): (2, False), (1, 1): (0, False),
                              (1, 2): (3, False), (2, 1): (5, False), (3, 1): (1, True)}),
}


def check_face_size(n):
    if n < 1 or n & (n - 1):
        raise ValueError(f"face_size must be a power of two, got {n}")


def _centres(n):
    return -1.0 + (2.0 * np.arange(n) + 1.0) / n


def directions(n):
    """Unit directions of every texel, (6, N, N, 3)."""
    a = _centres(n)[None, :]
    b = -_centres(n)[:, None]
    d = (FACES[:, None, None, 0] + a[None, ..., None] * FACES[:, None, None, 1]
         + b[None, ..., None] * FACES[:, None, None, 2])
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def solid_angles(n):
    """Exact texel solid angles (N, N), the same on every face; they sum to 4pi over six faces."""
    edges = np.linspace(-1.0, 1.0, n + 1)
    x, y = np.meshgrid(edges, edges)
    corner = np.arctan2(x * y, np.sqrt(x * x + y * y + 1.0))
    return corner[1:, 1:] - corner[1:, :-1] - corner[:-1, 1:] + corner[:-1, :-1]


def texel_of(d, n):
    """(face, row, column) of the texel holding each unit direction (..., 3)."""
    axis = np.argmax(np.abs(d), axis=-1)
    sign = np.take_along_axis(d, axis[..., None], -1)[..., 0] < 0
    face = 2 * axis + sign
    basis = FACES[face]  # (..., 3, 3): forward, right, up
    depth = np.einsum("...k,...k->...", d, basis[..., 0, :])
    a = np.einsum("...k,...k->...", d, basis[..., 1, :]) / depth
    b = np.einsum("...k,...k->...", d, basis[..., 2, :]) / depth
    col = np.clip(((a + 1.0) * 0.5 * n).astype(np.int64), 0, n - 1)
    row = np.clip(((1.0 - b) * 0.5 * n).astype(np.int64), 0, n - 1)
    return face, row, col


def _steps(dirs):
    """Per pixel of a direction grid (H, W, 3): the step to the next column and to the next row,
    each the smaller of its one-sided differences, so a jump (a cross's cell border, a disk's
    rim) does not pass for a pixel's size."""
    def along(axis):
        diff = np.diff(dirs, axis=axis)
        pad = [(0, 0)] * 3
        before, after = list(pad), list(pad)
        before[axis], after[axis] = (1, 0), (0, 1)
        back, ahead = np.pad(diff, before, mode="edge"), np.pad(diff, after, mode="edge")
        smaller = np.linalg.norm(back, axis=-1) <= np.linalg.norm(ahead, axis=-1)
        return np.where(smaller[..., None], back, ahead)
    return along(1), along(0)


def from_grid(rgb, grid_dirs, grid_weights, n, per_texel=4, chunk=1 << 20):
    """Cube map (6, N, N, 3) of an image given per pixel as directions (in the cube's axes) and
    solid angles: each texel's energy over its solid angle.

    Energy is conserved exactly, so a one-pixel sun keeps all of it. Each pixel's footprint
    (from its neighbours' directions) is split into pieces about 1/per_texel of a texel and
    shared between the texels it overlaps (_splat_pieces), whatever the two resolutions.
    """
    check_face_size(n)
    keep = np.reshape(grid_weights, -1) > 0
    dirs = np.reshape(grid_dirs, (-1, 3))[keep]
    steps = [np.reshape(t, (-1, 3))[keep] for t in _steps(np.asarray(grid_dirs, dtype=np.float64))]
    values = np.reshape(rgb, (-1, np.shape(rgb)[-1]))[keep, :3]
    weights = np.reshape(grid_weights, -1)[keep]
    spacing = np.median(np.linalg.norm(steps[0], axis=-1)) if len(dirs) else 0.0
    split = max(1, math.ceil(per_texel * spacing / ((math.pi / 2) / n)))
    offsets = (np.arange(split) + 0.5) / split - 0.5
    out = np.zeros((6 * n * n, 3))
    for start in range(0, len(dirs), max(1, chunk // (split * split))):
        sl = slice(start, start + max(1, chunk // (split * split)))
        d, t1, t2 = dirs[sl], steps[0][sl] / split, steps[1][sl] / split
        for oi in offsets:
            for oj in offsets:
                piece = d + oj * split * t1 + oi * split * t2
                piece /= np.linalg.norm(piece, axis=-1, keepdims=True)
                _splat_pieces(out, values[sl], piece, t1, t2, weights[sl] / split**2, n)
    return out.reshape(6, n, n, 3) / solid_angles(n)[None, ..., None]


def _parts(lo, hi):
    """A span [lo, hi] (in texels, under one texel wide) cut at its texel boundary: the centres
    of its two parts and the first part's share."""
    cut = np.floor(lo) + 1.0
    end = np.minimum(hi, cut)
    return (0.5 * (lo + end), 0.5 * (cut + np.maximum(hi, cut))), np.clip((end - lo) / np.maximum(hi - lo, 1e-12), 0, 1)


def _splat_plan(dirs, step1, step2, weights, n):
    """Where each small piece's weight goes: (texel, weight) arrays of shape (4, P).

    A piece is the parallelogram dirs +- step1/2 +- step2/2. Its bounding box in face
    coordinates is cut at texel boundaries into at most 2 x 2 parts (pieces are smaller than a
    texel), each going to the texel under its centre, so texel coverage follows the true
    outlines instead of jumping by whole pieces. Parts beyond the face's edge go to the
    neighbouring face's texel there.
    """
    d, t1, t2 = (np.reshape(x, (-1, 3)) for x in (dirs, step1, step2))
    axis = np.argmax(np.abs(d), axis=-1)
    face = 2 * axis + (np.take_along_axis(d, axis[:, None], -1)[:, 0] < 0)
    forward, right, up = np.moveaxis(FACES[face], 1, 0)
    dot = lambda x, y: np.einsum("ik,ik->i", x, y)
    depth = dot(d, forward)
    span = lambda axis_, c: 0.5 * sum(np.abs(dot(t, axis_) - c * dot(t, forward)) for t in (t1, t2)) / depth
    a, b = dot(d, right) / depth, dot(d, up) / depth
    ea, eb = span(right, a) * 0.5 * n, span(up, b) * 0.5 * n  # half extents, in texels
    col, row = (a + 1.0) * 0.5 * n, (1.0 - b) * 0.5 * n
    cols, fx = _parts(col - ea, col + ea)
    rows, fy = _parts(row - eb, row + eb)
    weights = np.reshape(weights, -1).astype(np.float64)
    texels, shares = [], []
    for mv, wy in zip(rows, (fy, 1 - fy)):
        for mu, wx in zip(cols, (fx, 1 - fx)):
            flat = (face * n + np.clip(mv, 0, n - 1).astype(np.int64)) * n + np.clip(mu, 0, n - 1).astype(np.int64)
            off = ((mu < 0) | (mu >= n) | (mv < 0) | (mv >= n)) & (wx * wy > 0)
            if off.any():  # on the neighbouring face: find the texel by direction
                pa, pb = mu[off] * 2.0 / n - 1.0, 1.0 - mv[off] * 2.0 / n
                there = forward[off] + pa[:, None] * right[off] + pb[:, None] * up[off]
                f2, r2, c2 = texel_of(there, n)
                flat[off] = (f2 * n + r2) * n + c2
            texels.append(flat)
            shares.append(wx * wy * weights)
    return np.stack(texels), np.stack(shares)


def _splat(out, values, texel, weight, pixel=None):
    """Adds values (P, 3) times weight (k, P) to the texels texel (k, P) of out (6 N^2, 3); with
    `pixel`, values[pixel] (gathered per channel plane, which is several times faster)."""
    planes = np.ascontiguousarray(np.reshape(values, (-1, 3)).T, dtype=np.float64)
    for plane, column in zip(planes, out.T):
        v = plane if pixel is None else plane[pixel]
        column += np.bincount(texel.ravel(), weights=(weight * v).ravel(), minlength=len(out))


def _splat_pieces(out, rgb, dirs, step1, step2, weights, n):
    """Adds each small piece's energy to the texels its footprint overlaps, by area (_splat_plan)."""
    _splat(out, rgb, *_splat_plan(dirs, step1, step2, weights, n))


def _equirect_rows(height, width, n, split, image_from_world, rows):
    """For lat-long rows `rows` of the image split `split` times per axis: the pieces' directions
    and steps (in world axes, M^T w), their solid angles and their source pixel indices."""
    z, band = sphere.equirect_rows(height * split)
    phi = sphere.equirect_phi(width * split)
    d_theta, d_phi = math.pi / (height * split), 2.0 * math.pi / (width * split)
    cos_phi, sin_phi = np.cos(phi), np.sin(phi)
    s, c = np.sqrt(1.0 - z[rows] ** 2)[:, None], z[rows, None]
    frame = [np.stack(np.broadcast_arrays(*v), -1) for v in (  # direction and its two steps
        (s * cos_phi, s * sin_phi, c), (c * cos_phi * d_theta, c * sin_phi * d_theta, -s * d_theta),
        (-s * sin_phi * d_phi, s * cos_phi * d_phi, 0.0 * c))]
    if image_from_world is not None:
        frame = [v @ np.asarray(image_from_world) for v in frame]  # world vectors M^T w, as rows
    weights = np.broadcast_to(band[rows, None] * d_phi, frame[0].shape[:2])
    pixel = (np.arange(height * split)[rows, None] // split) * width + np.arange(width * split)[None, :] // split
    return frame, weights, pixel


PLAN_PIECES = 1 << 22  # the most pieces whose plan is kept (about 80 MB): a 2k lat-long at 64^2 faces
_plans = {}  # (height, width, n, split, M) -> (texel, pixel, weight) of every part with a share


def _equirect_plan(height, width, n, split, image_from_world, progress):
    """Where every pixel's energy goes, for images of this size and turn: computed once, then
    a projection only gathers and sums (the geometry is most of the cost)."""
    turn = None if image_from_world is None else tuple(np.round(np.asarray(image_from_world, float).ravel(), 12))
    key = (height, width, n, split, turn)
    if key not in _plans:
        parts, step = [], max(1, (1 << 20) // (width * split))
        for start in range(0, height * split, step):
            frame, weights, pixel = _equirect_rows(height, width, n, split, image_from_world,
                                                   slice(start, start + step))
            texel, weight = _splat_plan(*frame, weights, n)
            keep = weight > 0  # most pieces lie in one texel: three of their four parts are empty
            source = np.broadcast_to(pixel.ravel(), texel.shape)
            parts.append((texel[keep], source[keep].astype(np.intp), weight[keep]))
            pg.report(progress, (start + step) / (height * split))
        while len(_plans) >= 2:
            _plans.pop(next(iter(_plans)))
        _plans[key] = tuple(np.concatenate(column) for column in zip(*parts))
    return _plans[key]


def from_equirect(rgb, n, image_from_world=None, per_texel=4, chunk=1 << 20, progress=None):
    """Cube map (6, N, N, 3), in world axes, of an equirect image: each texel's energy over its
    solid angle, so energy is conserved exactly (a one-pixel sun keeps all of it).

    image_from_world: M with image direction = M @ world direction (the Mapping rotation).
    Source pixels are split until about `per_texel` pieces span a texel and each piece is
    shared between the texels it overlaps (_splat_plan). Up to PLAN_PIECES pieces, where they
    go is kept for the next image of the same size and turn; larger images go in row chunks to
    bound memory.
    """
    check_face_size(n)
    height, width = rgb.shape[:2]
    split = max(1, math.ceil(per_texel * (math.pi / height) / ((math.pi / 2) / n)))
    out = np.zeros((6 * n * n, 3))
    values = np.reshape(rgb, (-1, np.shape(rgb)[-1]))[:, :3]
    if height * width * split * split <= PLAN_PIECES:
        texel, pixel, weight = _equirect_plan(height, width, n, split, image_from_world, progress)
        _splat(out, values, texel, weight, pixel)
    else:
        step = max(1, chunk // (width * split))
        for start in range(0, height * split, step):
            frame, weights, pixel = _equirect_rows(height, width, n, split, image_from_world,
                                                   slice(start, start + step))
            _splat_pieces(out, values[pixel.ravel()], *frame, weights, n)
            pg.report(progress, (start + step) / (height * split))
    return out.reshape(6, n, n, 3) / solid_angles(n)[None, ..., None]


def _cells(layout, n):
    """(cells across, cells down) and per face: image row and column slices, 180-degree turn."""
    across, down, cells = CROSSES[layout]
    return across, down, {face: (slice(r * n, (r + 1) * n), slice(c * n, (c + 1) * n), turned)
                          for (r, c), (face, turned) in cells.items()}


def _turn(a, turned):
    return a[::-1, ::-1] if turned else a


def cross_grid(layout, height, width):
    """Texel directions (H, W, 3) and exact solid angles (H, W) of a cross image; empty cells
    get weight 0."""
    across, down, cells = _cells(layout, width // CROSSES[layout][0])
    n = width // across
    if n < 1 or width != across * n or height != down * n:
        raise ValueError(f"a {layout.lower().replace('_', ' ')} needs width:height {across}:{down} "
                         f"in whole cells, got {width}x{height}")
    dirs = np.zeros((height, width, 3))
    dirs[..., 2] = 1.0
    weights = np.zeros((height, width))
    face_dirs, texel = directions(n), solid_angles(n)
    for face, (rows, cols, turned) in cells.items():
        dirs[rows, cols] = _turn(face_dirs[face], turned)
        weights[rows, cols] = _turn(texel, turned)
    return dirs, weights
