"""Windows, error metrics and the projection pipeline against brute-force irradiance (no Blender)."""
import math

import numpy as np
import pytest

from basis_lighting.addon.core.basis import irradiance, window
from basis_lighting.addon.core.image import pixels, sphere
from basis_lighting.addon.core.model import fit, metrics
from tests.data import read_exr
from tests.samples import random_directions, sun_world
from tests.tolerances import FLOAT32_VALUE


# Rotating coefficients vs projecting rotated samples: both exact, float32 pixels leave 1e-5 of the peak.
EXACT_ROTATION = 1e-5


@pytest.mark.parametrize("bands", [2, 3, 5, 9, 17])
def test_auto_window_never_negative(bands):
    from basis_lighting.addon.core.basis import projection
    c = projection.project_equirect(sun_world(), bands)
    unwindowed = irradiance.evaluate(c, random_directions(20000, seed=9))
    assert unwindowed.min() < 0  # ringing to remove (DESIGN: -3.7 % at 3 bands)
    weights, t = window.auto(c)
    e = irradiance.evaluate(window.apply(c, weights), random_directions(100000, seed=7))
    # Checked on normals the window search never saw: at most 1e-4 of the light's peak
    # irradiance below zero (the search sees a finite normal set through a float32 basis).
    assert e.min() >= -1e-4 * unwindowed.max()
    # Least cost: a 10 % weaker window rings again.
    assert irradiance.evaluate(window.apply(c, window.sinc4(bands, 0.9 * t)),
                               random_directions(100000, seed=7)).min() < 0


def test_auto_window_keeps_already_positive_models():
    c = np.zeros((9, 3))
    c[0] = 1.0
    weights, t = window.auto(c)
    assert t == 0.0 and (weights == 1).all()


@pytest.mark.parametrize("kind", ["HANN", "LANCZOS"])
def test_fixed_windows_keep_the_mean_and_shrink(kind):
    w = window.weights(kind, 7)
    assert w[0] == 1 and (np.diff(w) < 0).all() and w[-1] > 0


def test_metrics_on_known_errors():
    ref = np.ones((1000, 3))
    e = ref * 1.02
    e[0] = -0.5
    err = metrics.errors(e, ref)
    assert err["min_rel"] == pytest.approx(-0.5)
    assert err["max_rel"] == pytest.approx(1.5)
    assert err["rel_rms"] == pytest.approx(math.sqrt((999 * 0.02**2 + 1.5**2) / 1000), rel=1e-12)


def test_error_estimate_matches_full_resolution_brute_force(forest):
    # The pipeline coarsens the image before the brute-force integral; irradiance is smooth, so
    # that changes the error estimate by little. Compared here with a full-resolution integral.
    result = fit.project_sh(forest, bands=3)
    dirs, w = sphere.equirect_grid(*forest.shape[:2])
    normals = sphere.fibonacci(512)
    full = metrics.errors(irradiance.evaluate(result.coeffs, normals),
                          irradiance.brute_force(dirs, forest, w, normals))
    assert result.errors["rel_rms"] == pytest.approx(full["rel_rms"], rel=0.05)
    # DESIGN.md measured 2.5 % for forest at 3 bands.
    assert 0.015 < result.errors["rel_rms"] < 0.035


def test_pipeline_rotation_equals_projecting_rotated_directions(forest):
    from basis_lighting.addon.core.basis import projection, rotation
    m = rotation.euler_xyz([0.2, 0.0, math.pi / 2])
    result = fit.project_sh(forest, bands=3, image_from_world=m, strength=2.0)
    # Independent route: world direction d sees image direction m d, so a pixel at image
    # direction w contributes at world direction m^T w.
    dirs, w = sphere.equirect_grid(*forest.shape[:2])
    direct = projection.project_samples(dirs.reshape(-1, 3) @ m, forest, w, 3) * 2.0
    np.testing.assert_allclose(result.coeffs, direct, rtol=0, atol=EXACT_ROTATION * np.abs(direct).max())


def test_sanitize_reports_and_repairs():
    img = np.ones((4, 8, 4), np.float32)
    img[0, 0, 0] = np.nan
    img[1, 1, 2] = np.inf
    img[2, 2, 1] = -3
    rgb, notes = pixels.sanitize(img, "bad.exr")
    assert rgb.shape == (4, 8, 3) and np.isfinite(rgb).all() and rgb.min() >= 0
    assert any("2 pixels had NaN/Inf" in n for n in notes)
    negative = next(n for n in notes if "1 pixels were negative" in n)
    assert not isinstance(negative, pixels.Minor)  # 3 of 93: 3 % of the energy is a real change
    with pytest.raises(pixels.ImageError, match="linear float"):
        pixels.sanitize(np.zeros((4, 8, 3), np.uint8))
    _, notes = pixels.sanitize(np.ones((1, 1, 3), np.float32))
    assert any("1x1" in n for n in notes)


def test_a_clamp_below_a_thousandth_of_the_energy_is_minor():
    # Compression noise: slightly negative pixels. 0.05 of 96 is 0.05 % of the energy; 0.2 is 0.21 %.
    for value, minor in ((-0.05, True), (-0.2, False)):
        img = np.ones((4, 8, 3), np.float32)
        img[0, 0, 0] = value
        (note,) = pixels.sanitize(img, "noisy.exr")[1]
        assert isinstance(note, pixels.Minor) is minor, note
        assert f"({100 * -value / (95 - value):.2g} % of the energy)" in note


def test_one_pixel_world_is_constant():
    c = fit.project_sh(np.full((1, 1, 3), 2.0, np.float32), bands=3).coeffs
    np.testing.assert_allclose(irradiance.evaluate(c, random_directions(50)), 2 * math.pi, rtol=FLOAT32_VALUE)


# Relative RMS irradiance error of plain SH against the brute force over every pixel, at 512
# equal-area normals, per bundled file. Those of 4.5 and later reproduce DESIGN.md's table.
DESIGN_ERRORS = {
    "3bcafdda4f2d": {3: 0.0142, 9: 0.0013}, "a164f20b86bc": {3: 0.0142, 9: 0.0013},  # sunset: 4.5+, 4.2
    "bdf2298244af": {3: 0.0245, 9: 0.0031}, "63ad3243d0f9": {3: 0.0245, 9: 0.0031},  # forest
    "c36c7fd390b2": {3: 0.0876, 9: 0.0132}, "e501dd8a1172": {3: 0.0750, 9: 0.0112},  # studio
    "6a1180126e4d": {3: 0.0659, 9: 0.0129}, "b97206217e29": {3: 0.0674, 9: 0.0133},  # sunrise
}


@pytest.mark.parametrize("name", ["sunset", "forest", "studio", "sunrise"])
@pytest.mark.parametrize("bands", [3, 9])
def test_error_estimates_match_design_measurements(hdris, name, bands):
    # The projection's own estimate runs on the image merged into 16k blocks, within 0.01 points
    # of the full brute force (README); 0.03 points covers that and the rounding of the table.
    from tests.data import measured_on, read_exr
    errors = fit.project_sh(read_exr(hdris[name]), bands=bands).errors
    assert errors["rel_rms"] == pytest.approx(measured_on(hdris[name], DESIGN_ERRORS)[bands], abs=3e-4)
    if (name, bands) == ("sunrise", 3):
        assert errors["min_rel"] < 0  # "goes negative"


def test_the_bundled_hdris_need_only_minor_repairs(hdris):
    # Some hold a few hundred slightly negative pixels (forest: 826): Info lines, not Warnings.
    notes = {name: pixels.sanitize(read_exr(path), name)[1] for name, path in hdris.items()}
    assert notes["forest"]
    assert all(isinstance(n, pixels.Minor) for found in notes.values() for n in found), notes
