"""The SH basis against closed forms and exact quadrature (no Blender needed)."""
from fractions import Fraction
import math

import numpy as np
import pytest

from basis_lighting.addon.core.basis import irradiance, sh
from tests.samples import random_directions
from tests.tolerances import FLOAT64


# DESIGN.md's constants (0.282095, ...) carry 6 significant digits.
SIX_DIGITS = 2e-6
# The Legendre recurrence's rounding grows slowly with l: 1e-9 relative still holds at 128 bands.
RECURRENCE_128 = 1e-9


def quadrature(bands):
    """Gauss-Legendre in z times uniform phi: exact for products of two band-limited functions."""
    z, wz = np.polynomial.legendre.leggauss(bands + 1)
    k = 2 * bands + 1
    phi = 2 * math.pi * np.arange(k) / k
    s = np.sqrt(1 - z**2)[:, None]
    d = np.stack(np.broadcast_arrays(s * np.cos(phi), s * np.sin(phi), z[:, None]), -1).reshape(-1, 3)
    return d, np.repeat(wz * 2 * math.pi / k, k)


@pytest.mark.parametrize("bands", [1, 2, 3, 9, 17, 64])
def test_orthonormal(bands):
    # The quadrature is exact, so the Gram matrix may differ from I by rounding only; the
    # recurrence's rounding grows slowly with l, hence 1e-9 even at 64 bands.
    d, w = quadrature(bands)
    y = sh.evaluate(d, bands)
    rows = np.arange(bands * bands)
    if bands > 17:  # a full 4096^2 Gram matrix costs 140 GFLOP; 400 rows incl. the top band do
        rows = np.union1d(np.random.default_rng(0).choice(rows, 400, replace=False), rows[-2 * bands + 1 :])
    gram = (y[:, rows] * w[:, None]).T @ y
    assert np.abs(gram - np.eye(bands * bands)[rows]).max() < RECURRENCE_128


def test_matches_closed_forms_of_documented_convention():
    d = random_directions(500)
    x, y, z = d.T
    expected = np.stack([
        np.full_like(x, 0.282095),
        0.488603 * y, 0.488603 * z, 0.488603 * x,
        1.092548 * x * y, 1.092548 * y * z, 0.315392 * (3 * z * z - 1), 1.092548 * x * z,
        0.546274 * (x * x - y * y)], 1)
    np.testing.assert_allclose(sh.evaluate(d, 3), expected, atol=SIX_DIGITS)


def test_high_bands_finite_and_bounded():
    # |Y_lm| <= sqrt((2l+1)/4pi) for every l, m (addition theorem); no overflow at 128 bands.
    d = np.concatenate([random_directions(200), [[0, 0, 1], [0, 0, -1], [1, 0, 0]]])
    y = sh.evaluate(d, 128)
    l, _ = sh.degrees(128)
    assert np.isfinite(y).all()
    assert (np.abs(y) <= np.sqrt((2 * l + 1) / (4 * math.pi)) * (1 + 1e-9)).all()
    # Addition theorem: sum_m Y_lm(d)^2 = (2l+1)/4pi exactly, band by band.
    per_band = np.bincount(l, weights=y[0] ** 2)
    np.testing.assert_allclose(per_band, (2 * np.arange(128) + 1) / (4 * math.pi), rtol=RECURRENCE_128)


def lambert_closed_form(l):
    """A_l with exact integer factorials (Ramamoorthi and Hanrahan 2001, eq. 8)."""
    if l == 0:
        return math.pi
    if l == 1:
        return 2 * math.pi / 3
    if l % 2:
        return 0.0
    ratio = Fraction(math.factorial(l), 2**l * math.factorial(l // 2) ** 2)
    return 2 * math.pi * (-1) ** (l // 2 - 1) / ((l + 2) * (l - 1)) * float(ratio)


def test_lambert_against_closed_form():
    a = irradiance.lambert(40)
    np.testing.assert_allclose(a, [lambert_closed_form(l) for l in range(40)], rtol=FLOAT64)
    np.testing.assert_allclose(a[[2, 4, 6]], [math.pi / 4, -math.pi / 24, math.pi / 64], rtol=FLOAT64)
    assert np.isfinite(irradiance.lambert(1024)).all()


def clamped_cosine_series(x, bands):
    """E for a unit-power directional light, truncated to `bands`, by the addition theorem."""
    c = [lambert_closed_form(l) * (2 * l + 1) / (4 * math.pi) for l in range(bands)]
    return np.polynomial.legendre.legval(x, c)


@pytest.mark.parametrize("bands", [2, 3, 5, 9])
def test_directional_light(bands):
    # A delta light of unit power in direction s has radiance coefficients Y_lm(s); its exact
    # irradiance is max(0, n.s). Truncation leaves a known error: the Legendre tail of the
    # clamped cosine. The code must reproduce the truncated series to rounding (1e-12) and so
    # stay within the truncation error of the analytic irradiance.
    s = np.array([0.3, -0.5, 0.81])
    s /= np.linalg.norm(s)
    normals = random_directions(4000, seed=1)
    e = irradiance.evaluate(sh.evaluate(s[None], bands).T.repeat(3, 1), normals)[:, 0]
    cos = normals @ s
    np.testing.assert_allclose(e, clamped_cosine_series(cos, bands), atol=FLOAT64)
    x = np.linspace(-1, 1, 20001)
    truncation = np.abs(clamped_cosine_series(x, bands) - np.maximum(x, 0)).max()
    assert np.abs(e - np.maximum(cos, 0)).max() <= truncation + 1e-12
    # The worst error sits at the terminator's kink: 3.4 % of the peak at 9 bands, 9.4 % at 3.
    assert truncation < {2: 0.26, 3: 0.094, 5: 0.059, 9: 0.034}[bands]
