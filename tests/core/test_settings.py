"""The projection settings are defined once, and their choices are what the core supports."""
import pytest

from basis_lighting.addon.core.basis import haar, window
from basis_lighting.addon.core.image import cubemap
from basis_lighting.addon.core.model import fit, settings
from basis_lighting.addon.core.model.settings import DEFAULTS, SETTINGS


def test_choices_are_what_the_core_implements():
    assert set(SETTINGS["rule"].values) == set(haar.RULES)
    assert set(SETTINGS["window"].values) == set(window.WINDOWS)
    for n in SETTINGS["face_size"].values:
        cubemap.check_face_size(n)  # a power of two: the Haar transform halves each face
    assert SETTINGS["terms"].high == 6 * max(SETTINGS["face_size"].values) ** 2  # every term of the largest cube


def test_defaults_are_allowed():
    for name, value in DEFAULTS.items():
        assert settings.check(name, value) == value


@pytest.mark.parametrize("name, value, message", [
    ("bands", 0, "bands must be between 1 and 64, got 0"),
    ("bands", 65, "bands must be between 1 and 64, got 65"),
    ("tolerance", 2.0, "tolerance must be between 0.0001 and 1, got 2"),
    ("face_size", 48, "face_size must be one of 16, 32, 64, 128, 256, got 48"),
    ("method", "PCA", "method must be one of SH, HAAR, AUTO, got 'PCA'"),
])
def test_out_of_range_is_named(name, value, message):
    with pytest.raises(ValueError, match=f"^{message}$"):
        settings.check(name, value)


def test_the_core_applies_the_same_limits(forest):
    with pytest.raises(ValueError, match="bands must be between 1 and 64, got 65"):
        fit.project_sh(forest, bands=65)
    with pytest.raises(ValueError, match="face_size must be one of"):
        fit.project_haar(forest, face_size=512)
