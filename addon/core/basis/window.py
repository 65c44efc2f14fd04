"""Per-band windows against SH ringing. A window scales band l by w_l; w_0 = 1 keeps the mean."""
import math

import numpy as np

from ..image import sphere
from . import irradiance, sh

__all__ = ["WINDOWS", "weights", "sinc4", "apply", "auto"]

WINDOWS = ("NONE", "HANN", "LANCZOS", "AUTO")


def _sinc(x):
    return np.sinc(x)  # numpy's sinc is sin(pi x) / (pi x)


def weights(kind, bands):
    """Fixed windows over the model's own band count: Hann and Lanczos reach zero at l = bands."""
    l = np.arange(bands)
    if kind == "NONE":
        return np.ones(bands)
    if kind == "HANN":
        return 0.5 * (1.0 + np.cos(math.pi * l / bands))
    if kind == "LANCZOS":
        return _sinc(l / bands)
    raise ValueError(f"unknown window {kind!r}; expected one of {', '.join(WINDOWS)}")


def sinc4(bands, t):
    """Filament's sinc^4 window with cutoff 1/t: t = 0 is no window, t = 1 keeps only the mean."""
    x = np.arange(bands) * t
    return np.where(x < 1.0, _sinc(x) ** 4, 0.0)


def apply(coeffs, band_weights):
    l, _ = sh.degrees(sh.bands_of(len(coeffs)))
    return coeffs * np.asarray(band_weights)[l, None]


def auto(coeffs, iterations=30):
    """The weakest sinc^4 window whose irradiance is non-negative everywhere: (weights, t).

    Bisects t, the inverse cutoff, checking the minimum over a dense normal set (at least
    16 n^2 points, several per ringing lobe). t = 0 (no window) when the model is already non-negative.
    """
    bands = sh.bands_of(len(coeffs))
    normals = sphere.fibonacci(min(max(16384, 16 * bands * bands), 32768))
    l, _ = sh.degrees(bands)
    live = (l <= 1) | (l % 2 == 0)  # odd l > 1 add nothing to irradiance
    basis = sh.evaluate(normals, bands)[:, live].astype(np.float32)
    e = irradiance.convolve(coeffs)[live]

    def lowest(t):
        return (basis @ (e * sinc4(bands, t)[l[live], None]).astype(np.float32)).min()

    if lowest(0.0) >= 0.0:
        return np.ones(bands), 0.0
    if lowest(1.0) < 0.0:
        raise ValueError("mean radiance is negative: no window can make irradiance non-negative")
    lo, hi = 0.0, 1.0  # lowest(lo) < 0 <= lowest(hi)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if lowest(mid) >= 0.0 else (mid, hi)
    return sinc4(bands, hi), hi
