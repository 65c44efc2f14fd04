"""What each engine computes from our export files, written from its own documented convention
(its shader's constants and signs), independently of the exporters; and the engines' own
loaders, run by node from tests/consumers."""
import json
import math
import os
import shutil
import subprocess

import numpy as np
import pytest

from tests.data import ROOT

CONSUMERS = os.path.join(ROOT, "tests", "consumers")


def node(script, *args, stdin=None):
    if shutil.which("node") is None or not os.path.isdir(os.path.join(CONSUMERS, "node_modules")):
        pytest.fail("the consumer tests need node and their npm packages: run `make test` (npm ci in tests/consumers)")
    run = subprocess.run(["node", script, *args], cwd=CONSUMERS, input=stdin, capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0, run.stderr[-3000:]
    return json.loads(run.stdout.strip().splitlines()[-1])


def sh9_terms(d):
    """The nine polynomials Babylon.js and Filament evaluate (their shaders' trigonometric terms)."""
    x, y, z = d.T
    return np.stack([np.ones_like(x), y, z, x, x * y, y * z, 3 * z * z - 1, x * z, x * x - y * y], -1)


def babylon_irradiance(doc, d):
    """Babylon.js: SphericalHarmonics.FromArray(irradianceCoefficients), its SH3ylmBasisConstants
    (Condon-Shortley signs) times the trigonometric terms, in the glTF axes."""
    light = doc["extensions"]["EXT_lights_image_based"]["lights"][0]
    c = np.asarray(light["irradianceCoefficients"]) * light["intensity"]
    k = [math.sqrt(1 / (4 * math.pi)), -math.sqrt(3 / (4 * math.pi)), math.sqrt(3 / (4 * math.pi)),
         -math.sqrt(3 / (4 * math.pi)), math.sqrt(15 / (4 * math.pi)), -math.sqrt(15 / (4 * math.pi)),
         math.sqrt(5 / (16 * math.pi)), -math.sqrt(15 / (4 * math.pi)), math.sqrt(15 / (16 * math.pi))]
    return (sh9_terms(d) * k) @ c


def threejs_irradiance(doc, d):
    """three.js SphericalHarmonics3.getIrradianceAt (Ramamoorthi-Hanrahan's constants)."""
    c = np.reshape(doc["object"]["sh"], (9, 3))
    x, y, z = d.T[..., None]
    return (0.886227 * c[0] + 2 * 0.511664 * (c[1] * y + c[2] * z + c[3] * x)
            + 2 * 0.429043 * (c[4] * x * y + c[5] * y * z + c[7] * x * z)
            + c[6] * (0.743125 * z * z - 0.247708) + 0.429043 * c[8] * (x * x - y * y))


def filament_irradiance(text, d):
    """Filament's Irradiance_SphericalHarmonics (pre-scaled coefficients) gives E / pi."""
    c = np.array([[float(v) for v in line.split(";")[0].strip("( )").split(",")] for line in text.splitlines()])
    return math.pi * sh9_terms(d) @ c
