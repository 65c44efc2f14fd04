"""Irradiance error metrics over a set of equal-area normals."""
import numpy as np

from ..image.pixels import LUMINANCE

__all__ = ["NEGATIVE", "errors", "meets"]

# A min_rel below this counts as negative irradiance: the estimate's rounding stays above it.
NEGATIVE = -1e-4


def errors(e, e_ref):
    """Relative RMS (all channels), maximum relative error (luminance) and most negative value.

    max_rel divides by the true luminance floored at 1e-3 of its mean, so black regions of the
    sphere do not turn a tiny absolute error into an infinite relative one. min_rel is the most
    negative reconstructed irradiance over the true peak: 0 when nothing goes negative.
    """
    e, e_ref = np.asarray(e, dtype=np.float64), np.asarray(e_ref, dtype=np.float64)
    scale = np.sqrt(np.mean(e_ref**2))
    if scale == 0.0:
        return {"rel_rms": 0.0 if not e.any() else float("inf"), "max_rel": 0.0, "min_rel": 0.0}
    y, y_ref = e @ LUMINANCE, e_ref @ LUMINANCE
    floor = np.maximum(y_ref, 1e-3 * y_ref.mean())
    return {
        "rel_rms": float(np.sqrt(np.mean((e - e_ref) ** 2)) / scale),
        "max_rel": float(np.max(np.abs(y - y_ref) / floor)),
        "min_rel": float(min(e.min(), 0.0) / e_ref.max()),
    }


def meets(e, tolerance):
    """Whether errors() meet a relative RMS tolerance with nothing negative."""
    return e["rel_rms"] <= tolerance and e["min_rel"] >= NEGATIVE
