"""Diffuse irradiance from radiance: the SH route (Lambert A_l) and the brute-force integral."""
import math

import numpy as np

from .. import progress as pg
from . import sh

__all__ = ["lambert", "convolve", "evaluate", "brute_force"]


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
