"""The smallest model for a shadowed scene, measured at the baked vertices against the dense
reference (transfer.reference), not on the sphere of normals.

choose(): SH band counts n up to the bake's, each the first n*n coefficients of one projection
against the same transfer's first n*n terms (a bake at N bands holds every smaller one: the
estimate of each coefficient does not depend on how many follow it).

choose_basis(): SH band counts and Haar term counts k on one visibility bake, the cheapest in
stored lighting numbers (3 n^2 for SH, 4 k for Haar: an index and RGB per term) that meets the
tolerance; SH wins a tie (it rotates exactly)."""
import math
from dataclasses import dataclass

import numpy as np

from ..basis import haar, sh
from ..model import metrics
from . import haar as haar_transfer
from .sh import relight

__all__ = ["HAAR_TERMS", "Choice", "BasisChoice", "choose", "haar_shadowed", "choose_basis"]

HAAR_TERMS = (8, 16, 32, 64, 128, 256, 512, 1024)


@dataclass
class Choice:
    bands: int
    met: bool
    tolerance: float
    errors: dict  # bands: metrics.errors() of the shadowed diffuse at the vertices


@dataclass
class BasisChoice:
    method: str  # "SH" or "HAAR"
    size: int  # bands or terms
    met: bool
    tolerance: float
    errors: dict  # "SH 3", "HAAR 64": metrics.errors() of the shadowed diffuse at the vertices
    why: str


def choose(transfer, coeffs, truth, tolerance):
    """The smallest band count whose shadowed diffuse meets `tolerance` (relative RMS, nothing
    negative) against `truth` (N, 3); if none does, the most accurate."""
    top = sh.bands_of(min(transfer.shape[1], len(coeffs)))
    errors = {n: metrics.errors(relight(transfer[:, : n * n], coeffs[: n * n]), truth) for n in range(1, top + 1)}
    met = [n for n, e in errors.items() if metrics.meets(e, tolerance)]
    best = min(met) if met else min(errors, key=lambda n: errors[n]["rel_rms"])
    return Choice(best, bool(met), tolerance, errors)


def _numbers(method, size):
    return 3 * size * size if method == "SH" else 4 * size


def _label(method, size):
    return f"{method} {size}"


def haar_shadowed(terms, normals, index, rgb):
    """Haar's shadowed diffuse at the vertices (unit `normals`) of a bake's Terms under the kept
    lighting terms (on the bake's faces), its unshadowed part the brute-force integral of them."""
    open_ = haar.irradiance_of(index, rgb, terms.n, normals) / math.pi * np.any(normals != 0, axis=1, keepdims=True)
    return haar_transfer.relight(terms.at(index, terms.n), rgb, open_)


def choose_basis(sh_transfer, sh_coeffs, packed, n, normals, haar_coeffs, truth, tolerance, rule="IRRADIANCE"):
    """The cheapest of SH (transfer (N, m*m) and radiance coefficients) and Haar (packed terms on
    faces of size n at vertices with `normals`, and the world's full Haar coefficients (6 n^2, 3),
    kept by `rule`) whose shadowed diffuse meets `tolerance` against `truth`; if none does, the
    most accurate."""
    errors = {_label("SH", b): e for b, e in choose(sh_transfer, sh_coeffs, truth, tolerance).errors.items()}
    terms = haar_transfer.Terms(packed, n)
    for k in HAAR_TERMS:
        errors[_label("HAAR", k)] = metrics.errors(haar_shadowed(terms, normals, *haar.select(haar_coeffs, k, rule)),
                                                   truth)
    options = [(m, int(s)) for m, s in (key.split() for key in errors)]
    met = [o for o in options if metrics.meets(errors[_label(*o)], tolerance)]
    cost = lambda o: (_numbers(*o), o[0] != "SH")
    best = min(met, key=cost) if met else min(options, key=lambda o: errors[_label(*o)]["rel_rms"])
    return BasisChoice(best[0], best[1], bool(met), tolerance, errors, _why(best, met, errors, tolerance))


def _why(best, met, errors, tolerance):
    said = lambda o: (f"{o[0]} {o[1]} {'bands' if o[0] == 'SH' else 'terms'} ({_numbers(*o)} numbers, "
                      f"{100 * errors[_label(*o)]['rel_rms']:.2f} % RMS)")
    if not met:
        return f"nothing met {100 * tolerance:g} % at the baked vertices; the most accurate is {said(best)}"
    other = [o for o in met if o[0] != best[0]]
    rival = f"; the cheapest {other[0][0]} that does is {said(min(other, key=lambda o: _numbers(*o)))}" if other \
        else f"; no {'Haar' if best[0] == 'SH' else 'SH'} model tried meets it"
    return f"{said(best)} meets {100 * tolerance:g} % at the baked vertices{rival}"
