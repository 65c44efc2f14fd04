"""Exact rotation of SH coefficients, so turning the world never re-projects the image."""
import math

import numpy as np

from . import sh

__all__ = ["euler_xyz", "rotate"]


def euler_xyz(angles):
    """Blender's XYZ Euler rotation matrix: X first, then Y, then Z (R = Rz Ry Rx)."""
    (cx, cy, cz), (sx, sy, sz) = np.cos(angles), np.sin(angles)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _quadrature(bands):
    """Points and weights integrating products of two band-limited functions exactly."""
    z, wz = np.polynomial.legendre.leggauss(bands)
    count = 2 * bands - 1
    phi = 2.0 * math.pi * np.arange(count) / count
    s = np.sqrt(1.0 - z * z)[:, None]
    points = np.stack(np.broadcast_arrays(s * np.cos(phi), s * np.sin(phi), z[:, None]), -1)
    weights = np.repeat(wz[:, None] * (2.0 * math.pi / count), count, axis=1)
    return points.reshape(-1, 3), weights.reshape(-1)


def rotate(coeffs, matrix, chunk=2048):
    """Coefficients of d -> f(matrix @ d) given those of f: (n*n, C) -> (n*n, C).

    Projects the rotated function back onto the basis with a quadrature that is exact for it
    (Gauss-Legendre in z, uniform in phi), so the result is exact to rounding at any band count.
    """
    bands = sh.bands_of(len(coeffs))
    points, weights = _quadrature(bands)
    rotated = points @ np.asarray(matrix, dtype=np.float64).T
    out = np.zeros(np.shape(coeffs))
    for s in range(0, len(points), chunk):
        values = sh.evaluate(rotated[s : s + chunk], bands) @ coeffs
        out += sh.evaluate(points[s : s + chunk], bands).T @ (values * weights[s : s + chunk, None])
    return out
