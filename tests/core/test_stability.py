"""Where the methods fail: ringing, high bands, HDR extremes, rotation (no Blender)."""
import math

import numpy as np
import pytest

from basis_lighting.addon.core.basis import irradiance, projection, rotation, sh, window
from basis_lighting.addon.core.image import sphere
from basis_lighting.addon.core.model import fit, metrics
from tests.samples import random_directions, sun_world


# 12 decades of radiance in float32 rows, summed in float64 across rows: 1e-6 relative.
HDR_FLOAT32_ROWS = 1e-6
# A whole-pixel shift rotates exactly; float64 rows leave 1e-10 relative from the rotation's quadrature.
SHIFT_ROUNDING = 1e-10


def test_sh_ringing_with_a_sun_and_the_auto_window_cost():
    img = sun_world(height=256, radius_deg=1.0)
    dense = random_directions(50000, seed=3)  # for the minima
    normals = sphere.fibonacci(2048)  # for the RMS against brute force
    dirs, w = sphere.equirect_grid(*img.shape[:2])
    truth = irradiance.brute_force(dirs, img, w, normals)
    peak = truth.max()
    lows, costs = {}, {}
    for bands in (2, 3, 5):
        c = projection.project_equirect(img, bands)
        windowed = window.apply(c, window.auto(c)[0])
        lows[bands] = irradiance.evaluate(c, dense).min() / peak
        costs[bands] = (metrics.errors(irradiance.evaluate(windowed, normals), truth)["rel_rms"]
                        - metrics.errors(irradiance.evaluate(c, normals), truth)["rel_rms"])
        # The auto window never leaves negative irradiance (1e-4 of the peak: finite normal set).
        assert irradiance.evaluate(windowed, dense).min() >= -1e-4 * peak
        assert costs[bands] >= 0  # positivity is paid for in accuracy
    # Against the analytic delta-light minima (test_sh_basis: -25 %, -3.96 %, -3.13 % of the
    # peak); a 1 degree disk rounds the peak and the dips by well under 1 % of the peak.
    assert lows[2] == pytest.approx(-0.25, abs=0.01)
    assert lows[3] == pytest.approx(-0.0396, abs=0.005)
    assert lows[5] == pytest.approx(-0.0313, abs=0.005)
    # What positivity costs with a bare sun, measured: +14.8 % (2 bands), +37.8 % (3) and
    # +42.2 % (5) relative RMS, because sinc^4 has to cut to about 3.3 bands whatever the count.
    print("\nauto-window accuracy cost (relative RMS, added):", {b: round(v, 4) for b, v in costs.items()})
    assert costs[2] < 0.2 and costs[3] < 0.45 and costs[5] < 0.5


@pytest.mark.parametrize("bands", [64, 128])
def test_high_band_projection_of_a_band_limited_function(bands):
    # A sparse random band-limited world up to the top band, sampled at pixel centres of a
    # 2048-row image; taking it as piecewise constant leaves the midpoint error
    # l^2 (pi/H)^2 / 24 per coefficient, at most 1.6e-3 at l = 127.
    rng = np.random.default_rng(bands)
    l, m = sh.degrees(bands)
    live = np.concatenate([[0], rng.choice(np.arange(1, bands * bands), 40, replace=False), [bands * bands - 1]])
    c = np.zeros((bands * bands, 3))
    c[live] = rng.normal(size=(len(live), 3))
    height, width = 2048, 4096
    z = np.cos(math.pi * (np.arange(height) + 0.5) / height)
    phi = math.pi - 2 * math.pi * (np.arange(width) + 0.5) / width
    p, t = sh.legendre(z, bands)[:, live], sh.trig(phi, bands)[:, live]
    img = np.stack([(p * c[live, k]) @ t.T for k in range(3)], -1).astype(np.float32)
    got = projection.project_equirect(img, bands)
    assert np.isfinite(got).all()
    bound = (l[live].max() ** 2) * (math.pi / height) ** 2 / 24
    err = np.abs(got[live] - c[live]).max() / np.abs(c[live]).max()
    assert err < 2 * bound + 1e-5, (err, bound)
    others = np.setdiff1d(np.arange(bands * bands), live)
    assert np.abs(got[others]).max() < 1e-3 * np.abs(c[live]).max()


def test_no_overflow_at_the_largest_band_count(forest):
    c = projection.project_equirect(forest, 128)
    assert np.isfinite(c).all() and np.isfinite(irradiance.evaluate(c, random_directions(100))).all()


def test_hdr_extremes_keep_float32_precision():
    # Radiance from 1e-6 to 1e6 in one image (12 decades): float32 rows, float64 across rows.
    rng = np.random.default_rng(5)
    img = (10.0 ** rng.uniform(-6, 6, size=(512, 1024, 3))).astype(np.float32)
    for bands in (3, 9):
        ref = projection.project_equirect(img.astype(np.float64), bands)
        assert np.linalg.norm(projection.project_equirect(img, bands) - ref) < HDR_FLOAT32_ROWS * np.linalg.norm(ref)


def test_black_world():
    result = fit.project_sh(np.zeros((64, 128, 3), np.float32), bands=3, window_kind="AUTO")
    assert (result.coeffs == 0).all()
    assert result.errors == {"rel_rms": 0.0, "max_rel": 0.0, "min_rel": 0.0}


def test_sh_rotation_equals_reprojecting_the_rotated_image(forest):
    # Turning the world about Z by whole pixels is an exact column shift of the equirect image,
    # so rotating the coefficients must match projecting the shifted image to rounding.
    width = forest.shape[1]
    shift = 37
    angle = 2 * math.pi * shift / width
    # Rolling by +shift columns moves azimuth phi to phi - angle: the new world at d is the
    # old one at Rz(angle) d.
    m = rotation.euler_xyz([0.0, 0.0, angle])
    img = forest.astype(np.float64)  # float64 rows: no float32 summation-order noise
    for bands in (3, 9):
        rotated = rotation.rotate(projection.project_equirect(img, bands), m)
        reprojected = projection.project_equirect(np.roll(img, shift, axis=1), bands)
        assert np.linalg.norm(rotated - reprojected) < SHIFT_ROUNDING * np.linalg.norm(reprojected)


def test_sh_error_stays_flat_as_the_world_turns(forest):
    errs = [fit.project_sh(forest, bands=3, image_from_world=rotation.euler_xyz([0.0, 0.3, a])).errors["rel_rms"]
            for a in np.radians(np.arange(0, 360, 45))]
    # The model turns exactly; only the fixed set of 512 error normals sees it differently.
    assert max(errs) - min(errs) < 0.05 * np.mean(errs)
