"""What a projection gives back: the fitted model of either method with its error estimate and
timings, and the candidates an automatic choice weighed."""
from dataclasses import dataclass, field

import numpy as np

__all__ = ["SHResult", "HaarResult", "Candidate", "Choice"]


@dataclass
class SHResult:
    coeffs: np.ndarray  # (n*n, 3) radiance coefficients in world axes, strength applied
    bands: int
    window: str
    window_weights: np.ndarray
    errors: dict
    timings: dict
    notes: list = field(default_factory=list)
    specular: object = None  # glossy.Glossy of the preview's specular, when asked for
    method = "SH"


@dataclass
class HaarResult:
    index: np.ndarray  # (k,) kept coefficient indices, face * N^2 + row * N + column
    rgb: np.ndarray  # (k, 3) their values, world axes, strength applied
    face_size: int
    rule: str
    errors: dict
    timings: dict
    notes: list = field(default_factory=list)
    specular: object = None
    method = "HAAR"


@dataclass
class Candidate:
    method: str
    size: int  # bands, or Haar terms
    window: str
    cost: int
    errors: dict
    meets: bool


@dataclass
class Choice:
    result: object  # SHResult or HaarResult of the chosen model
    chosen: Candidate
    candidates: list
    met: bool  # False: nothing met the tolerance and `chosen` is the most accurate found
