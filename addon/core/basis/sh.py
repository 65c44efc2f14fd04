"""Real orthonormal spherical harmonics, the single source of truth for the coefficient layout.

Convention (DESIGN.md): real basis without the Condon-Shortley phase, index i = l(l+1)+m, so
Y_1,-1 ~ y, Y_1,0 ~ z, Y_1,1 ~ x. A model of n bands has n*n coefficients.
"""
import math

import numpy as np

__all__ = ["SQRT2", "count", "bands_of", "index", "degrees", "legendre", "trig", "evaluate"]

SQRT2 = math.sqrt(2.0)


def count(bands):
    return bands * bands


def bands_of(n_coeffs):
    bands = math.isqrt(n_coeffs)
    if bands * bands != n_coeffs or bands < 1:
        raise ValueError(f"{n_coeffs} is not a square number of SH coefficients")
    return bands


def index(l, m):
    return l * (l + 1) + m


def degrees(bands):
    """(l, m) of every coefficient, in storage order."""
    l = np.repeat(np.arange(bands), 2 * np.arange(bands) + 1)
    m = np.arange(count(bands)) - l * (l + 1)
    return l, m


def legendre(z, bands):
    """Orthonormal associated Legendre values sqrt(2)^[m!=0] * Pbar_l^|m|(z), shape (len(z), n*n).

    Pbar includes the sin(theta)^m factor and the full normalisation, so that
    Y_lm = legendre[:, i] * (cos(m phi) if m >= 0 else sin(|m| phi)). Computed with the stable
    normalised three-term recurrence: no factorials, so no overflow at high bands.
    """
    z = np.asarray(z, dtype=np.float64)
    s = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    out = np.empty((count(bands),) + z.shape)  # coefficient-major: contiguous writes
    pmm = np.full_like(z, 1.0 / math.sqrt(4.0 * math.pi))
    for m in range(bands):
        if m > 0:
            pmm = pmm * (math.sqrt((2 * m + 1) / (2.0 * m)) * s)
        scale = SQRT2 if m else 1.0
        p_prev, p = np.zeros_like(z), pmm
        for l in range(m, bands):
            if l > m:
                a = math.sqrt((4.0 * l * l - 1.0) / (l * l - m * m))
                b = math.sqrt(((l - 1.0) ** 2 - m * m) / (4.0 * (l - 1.0) ** 2 - 1.0))
                p_prev, p = p, a * (z * p - b * p_prev)
            out[index(l, m)] = scale * p
            if m:
                out[index(l, -m)] = out[index(l, m)]
    return np.moveaxis(out, 0, -1)


def trig(phi, bands):
    """cos(m phi) for m >= 0 and sin(|m| phi) for m < 0, per coefficient: shape (len(phi), n*n)."""
    _, m = degrees(bands)
    angle = np.multiply.outer(np.asarray(phi, dtype=np.float64), np.arange(bands))
    column = np.where(m >= 0, m, bands - m)  # into [cos(0..), sin(0..)]: 2 * bands trig calls, not n * n
    return np.concatenate([np.cos(angle), np.sin(angle)], axis=-1)[..., column]


def evaluate(directions, bands):
    """Y_i at unit directions (N, 3) -> (N, n*n)."""
    d = np.asarray(directions, dtype=np.float64)
    phi = np.arctan2(d[..., 1], d[..., 0])
    return legendre(d[..., 2], bands) * trig(phi, bands)
