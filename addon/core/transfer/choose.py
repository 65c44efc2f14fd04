"""The smallest SH model for a shadowed scene: each band count n up to the bake's, its lighting
(the first n*n coefficients of one projection) against the same transfer's first n*n terms, at
the baked vertices against the dense reference (transfer.reference), not on the sphere of
normals. A bake at N bands holds every smaller one: the estimate of each coefficient does not
depend on how many follow it."""
from dataclasses import dataclass

from ..basis import sh
from ..model import metrics
from .sh import relight

__all__ = ["Choice", "choose"]


@dataclass
class Choice:
    bands: int
    met: bool
    tolerance: float
    errors: dict  # bands: metrics.errors() of the shadowed diffuse at the vertices


def choose(transfer, coeffs, truth, tolerance):
    """The smallest band count whose shadowed diffuse meets `tolerance` (relative RMS, nothing
    negative) against `truth` (N, 3); if none does, the most accurate."""
    top = sh.bands_of(min(transfer.shape[1], len(coeffs)))
    errors = {n: metrics.errors(relight(transfer[:, : n * n], coeffs[: n * n]), truth) for n in range(1, top + 1)}
    met = [n for n, e in errors.items() if metrics.meets(e, tolerance)]
    best = min(met) if met else min(errors, key=lambda n: errors[n]["rel_rms"])
    return Choice(best, bool(met), tolerance, errors)
