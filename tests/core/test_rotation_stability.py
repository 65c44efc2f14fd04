"""Popping under rotation: the world turns about Z in 0.25 degree steps over 20 degrees.

Irradiance is compared at normals that turn with the world, so the true value never changes and
any step-to-step change is the model's. SH rotates its coefficients exactly; Haar re-selects
its terms on a resampled cube at every step.
"""
import numpy as np
import pytest

from basis_lighting.addon.core.basis import haar, irradiance, projection, rotation
from basis_lighting.addon.core.image import cubemap, pixels, sphere
from tests.data import read_exr

STEPS = np.radians(np.arange(0.0, 20.0 + 1e-9, 0.25))
FACE = 32


def worst_step(series):
    e = np.asarray(series)
    return float(max(np.sqrt(np.mean((b - a) ** 2)) / np.sqrt(np.mean(a**2)) for a, b in zip(e, e[1:])))


@pytest.fixture(scope="module")
def popping(hdris):
    img, _ = pixels.sanitize(read_exr(hdris["sunrise"]))  # a sun: where Haar pops most
    normals = sphere.fibonacci(256)
    series = {}
    sh = {b: projection.project_equirect(img, b) for b in (3, 5)}
    for angle in STEPS:
        m = rotation.euler_xyz([0.0, 0.0, angle])
        turned = normals @ m  # world normals that see the same image directions
        c = haar.analyse(cubemap.from_equirect(img, FACE, m))
        series.setdefault("all terms", []).append(haar.irradiance_of(np.arange(len(c)), c, FACE, turned))
        for rule in haar.RULES:
            for k in (32, 128):
                e = haar.irradiance_of(*haar.select(c, k, rule), FACE, turned)
                series.setdefault((rule, k), []).append(e)
        for bands, coeffs in sh.items():
            series.setdefault(("SH", bands), []).append(irradiance.evaluate(rotation.rotate(coeffs, m), turned))
    result = {key: worst_step(s) for key, s in series.items()}
    print("\nworst step-to-step irradiance change (relative RMS):")
    for key, value in result.items():
        print(f"  {key}: {100 * value:.3f} %")
    return result


def test_sh_does_not_pop(popping):
    assert popping[("SH", 3)] < 1e-9 and popping[("SH", 5)] < 1e-9  # exact rotation


# The irradiance rule's popping at 32 terms over the floor, as measured per sunrise.exr: 1.36 %
# over 0.70 % on the file of 4.5 and later, 1.31 % over 0.655 % on 4.2's.
IRRADIANCE_32_OVER_FLOOR = {"6a1180126e4d": 2.0, "b97206217e29": 2.05}


def test_haar_default_rule_pops_within_bound(popping, hdris):
    # Measured on sunrise at 6 x 32^2: the sun's energy moves between 2.8 degree texels as the
    # world turns, so even keeping every term pops 0.70 % per step (1.20 % when each source
    # piece went wholly to one texel; now it is shared by area). The irradiance rule adds little
    # at 128 terms (0.70 %) and 1.36 % at 32, where magnitude ranking pops 13.8 %.
    from tests.data import measured_on
    floor = popping["all terms"]
    assert 0.004 < floor < 0.01
    assert popping[("IRRADIANCE", 32)] < measured_on(hdris["sunrise"], IRRADIANCE_32_OVER_FLOOR) * floor
    assert popping[("IRRADIANCE", 128)] < 1.1 * floor
    assert popping[("MAGNITUDE", 32)] > 3 * popping[("IRRADIANCE", 32)]
