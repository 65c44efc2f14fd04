"""The projection settings, each defined once: name, label, default, limits or choices, and
description. The operator, the panel's scene settings, the preferences and the batch's options
are all built from this table, so they cannot drift apart.
"""
from dataclasses import dataclass

__all__ = ["Setting", "SETTINGS", "DEFAULTS", "HAAR_DEFAULT_TERMS", "check"]

# Irradiance rule: 0.2-0.8 % RMS on all eight bundled HDRIs (tests/core/test_haar.py).
HAAR_DEFAULT_TERMS = 128
FACE_SIZES = (16, 32, 64, 128, 256)


@dataclass(frozen=True)
class Setting:
    name: str  # the operator property, scene setting and preference; `--name` on the command line
    label: str
    default: object
    description: str
    low: float = None  # inclusive limits of a number
    high: float = None
    items: tuple = ()  # (value, label, description) of a choice

    @property
    def values(self):
        return tuple(value for value, _, _ in self.items)


SETTINGS = {s.name: s for s in (
    Setting("method", "Method", "SH", "Basis the world's lighting is projected onto", items=(
        ("SH", "Spherical Harmonics", "Real SH of any band count: smooth, rotates exactly"),
        ("HAAR", "Haar Wavelets", "The k most important Haar terms of a cube map: local detail"),
        ("AUTO", "Auto", "The cheapest SH or Haar model that meets the tolerance"))),
    # 64 bands are 4,096 coefficients, each a node with three drivers in the preview group.
    Setting("bands", "Bands", 3, "SH bands n (n*n coefficients; 3 = the classic 9)", 1, 64),
    Setting("window", "Window", "NONE", "Per-band window against ringing near suns", items=(
        ("NONE", "None", "Plain truncation: the most accurate, but rings (goes negative) near suns"),
        ("HANN", "Hann", "Hann window over the band count: smooth, loses detail"),
        ("LANCZOS", "Lanczos", "Lanczos (sinc) window over the band count"),
        ("AUTO", "Auto", "The weakest window that keeps irradiance non-negative everywhere"))),
    Setting("terms", "Terms", HAAR_DEFAULT_TERMS, "Haar terms k to keep", 1, 6 * FACE_SIZES[-1] ** 2),
    Setting("face_size", "Face Size", 64, "Haar cube map face size",
            items=tuple((n, str(n), f"6 x {n} x {n} cube map") for n in FACE_SIZES)),
    Setting("rule", "Rule", "IRRADIANCE", "How Haar terms are ranked", items=(
        ("IRRADIANCE", "Irradiance", "Rank terms by their share of diffuse irradiance (survives suns)"),
        ("AREA", "Area", "Rank by magnitude times support area (Ng et al. 2003)"),
        ("MAGNITUDE", "Magnitude", "Rank by magnitude: keeps a sun's fine details, drops the mean"))),
    Setting("auto", "Auto Size", False, "Pick the smallest model of the method that meets the tolerance"),
    # Below 1e-4 the tolerance is finer than the error estimate itself resolves.
    Setting("tolerance", "Tolerance", 0.01, "Largest relative RMS irradiance error allowed (0.01 = 1 %), "
            "and with Specular the largest specular error SH may have where it serves; negative values are never "
            "allowed", 1e-4, 1.0),
    Setting("specular", "Specular", False, "Also prefilter the world for the preview's Specular output "
            "(glossy reflections): SH where it meets the tolerance, prefiltered maps below"),
    Setting("min_roughness", "Min Roughness", 0.0, "Lowest roughness the Specular output serves; with Auto "
            "Size, SH grows until its specular meets the tolerance down to it", 0.0, 1.0),
)}
DEFAULTS = {name: s.default for name, s in SETTINGS.items()}


def check(name, value):
    """`value` if it is allowed for setting `name`, else a ValueError saying what is."""
    s = SETTINGS[name]
    if s.items and value not in s.values:
        raise ValueError(f"{name} must be one of {', '.join(map(str, s.values))}, got {value!r}")
    if s.low is not None and not s.low <= value <= s.high:
        raise ValueError(f"{name} must be between {s.low:g} and {s.high:g}, got {value:g}")
    return value
