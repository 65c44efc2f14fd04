"""The model a projection makes: the size asked for, or the smallest that meets a tolerance on
this world's own HDRI.

One projection at the largest candidate serves every SH candidate (a model of n bands is the
first n*n coefficients of a bigger one, and rotation keeps bands apart), one Haar analysis serves
every k, and one brute-force reference judges them all. Cost is what the model stores: 3 n^2
floats for SH, 4 k numbers for Haar (an index and RGB per term). With a specular preview down to a
minimum roughness, an SH candidate must also meet the tolerance there (glossy.Checks), and the
candidates go on to 33 bands (forest needs 16 at roughness 0.4, 28 at 0.3: docs/specular.md).
"""
import time

import numpy as np

from .. import progress as pg
from ..basis import haar, irradiance, projection, rotation, specular, window
from ..image import pixels as px
from . import fit, glossy, metrics, settings
from .reference import reference
from .results import Candidate, Choice, HaarResult, SHResult

__all__ = ["SH_BANDS", "SPECULAR_BANDS", "HAAR_TERMS", "choose", "project"]

# Band counts 4, 6, 8, ... add a band with A_l = 0 (odd l > 1): never worth their cost.
SH_BANDS = (1, 2, 3, 5, 7, 9, 11, 13, 15, 17)
SPECULAR_BANDS = SH_BANDS + (21, 25, 29, 33)  # specular needs every band, odd ones too
HAAR_TERMS = (8, 16, 32, 64, 128, 256, 512, 1024)


def _sh_candidates(rgb, layout, m, normals, truth, tolerance, sizes, checks, strength, progress):
    full = projection.project(rgb, layout, sizes[-1], pg.span(progress, 0.0, 0.5))
    if m is not None:
        full = rotation.rotate(full, m)
    for i, bands in enumerate(sizes):
        pg.report(progress, 0.5 + 0.5 * i / len(sizes))
        c = full[: bands * bands]
        weights, kind = np.ones(bands), "NONE"
        errors = metrics.errors(irradiance.evaluate(c, normals), truth)
        if errors["min_rel"] < metrics.NEGATIVE:  # rings below zero: only a window can make it acceptable
            weights, kind = window.auto(c)[0], "AUTO"
            errors = metrics.errors(irradiance.evaluate(window.apply(c, weights), normals), truth)
        meets = metrics.meets(errors, tolerance)
        if meets and checks is not None:  # its specular too, down to the minimum roughness
            meets = glossy.reach(checks.errors(window.apply(c, weights) * strength), tolerance) == checks.truth[0][0]
        yield (Candidate("SH", bands, kind, 3 * bands * bands, errors, meets), (window.apply(c, weights), weights))


def _haar_candidates(rgb, layout, m, normals, truth, tolerance, face_size, rule, progress):
    cube = fit.world_cube(rgb, layout, face_size, m, pg.span(progress, 0.0, 0.5))
    coeffs = haar.analyse(cube)
    for i, k in enumerate(HAAR_TERMS):
        pg.report(progress, 0.5 + 0.5 * i / len(HAAR_TERMS))
        index, kept = haar.select(coeffs, k, rule)
        errors = metrics.errors(haar.irradiance_of(index, kept, face_size, normals), truth)
        yield Candidate("HAAR", k, rule, 4 * k, errors, metrics.meets(errors, tolerance)), (index, kept)


def choose(pixels, layout="EQUIRECTANGULAR", method="AUTO", tolerance=0.01, strength=1.0,
           image_from_world=None, name="image", max_bands=17, face_size=64, rule="IRRADIANCE", specular=None,
           progress=None):
    """Picks the cheapest model of `method` (SH, HAAR or AUTO for both) whose irradiance error is
    at most `tolerance` relative RMS with no negative irradiance; else the most accurate one.
    specular: (source, hot, sun, Checks) of fit.specular_source and glossy.Checks, when SH models must
    also meet the tolerance for specular down to the Checks' first roughness."""
    t0 = time.perf_counter()
    rgb, notes = px.sanitize(pixels, name)
    normals, truth = reference(rgb, layout, image_from_world, progress=pg.span(progress, 0.0, 0.3))
    found = []
    sh_end = 0.65 if method == "AUTO" else 1.0
    if method in ("SH", "AUTO"):
        checks = specular[3] if specular else None
        sizes = list(SPECULAR_BANDS) if checks else [b for b in SH_BANDS if b <= max_bands]
        found += _sh_candidates(rgb, layout, image_from_world, normals, truth, tolerance, sizes, checks,
                                strength, pg.span(progress, 0.3, sh_end))
    if method in ("HAAR", "AUTO"):
        found += _haar_candidates(rgb, layout, image_from_world, normals, truth, tolerance, face_size, rule,
                                  pg.span(progress, 0.3 if method == "HAAR" else sh_end, 1.0))
    if not found:
        raise ValueError(f"unknown method {method!r}; expected SH, HAAR or AUTO")
    passing = [f for f in found if f[0].meets]
    chosen, model = (min(passing, key=lambda f: f[0].cost) if passing
                     else min(found, key=lambda f: (f[0].errors["rel_rms"], f[0].cost)))
    timings = {"total_s": time.perf_counter() - t0}
    if chosen.method == "SH":
        coeffs, weights = model
        result = SHResult(coeffs * strength, chosen.size, chosen.window, weights, chosen.errors, timings, notes)
    else:
        index, kept = model
        result = HaarResult(index, kept * strength, face_size, rule, chosen.errors, timings, notes)
    return Choice(result, chosen, [f[0] for f in found], bool(passing))


def project(params, pixels, layout="EQUIRECTANGULAR", strength=1.0, image_from_world=None, name="image",
            progress=None):
    """(result, Choice or None) for the operator's parameters (settings.SETTINGS; missing ones
    take their defaults): the model of the size asked for, or with `auto` or method AUTO the
    smallest that meets the tolerance; with `specular`, result.specular is its glossy.Glossy."""
    p = dict(settings.DEFAULTS, **params)
    face_size, low = int(p["face_size"]), settings.check("min_roughness", p["min_roughness"])
    prepared, model_end = None, 1.0
    if p["specular"]:
        model_end = 0.5
        rgb, _ = px.sanitize(pixels, name)
        source, hot, sun = fit.specular_source(rgb, layout, image_from_world, low < specular.FINE_BELOW)
        prepared = (source, hot, sun, glossy.Checks(source, hot, low, strength) if p["method"] != "HAAR" else None)
    part = pg.span(progress, 0.0, model_end)
    choice = None
    if p["auto"] or p["method"] == "AUTO":
        sizing = prepared if prepared and low > 0 else None
        choice = choose(pixels, layout, p["method"], p["tolerance"], strength, image_from_world, name,
                        face_size=face_size, rule=p["rule"], specular=sizing, progress=part)
        result = choice.result
    elif p["method"] == "HAAR":
        result = fit.project_haar(pixels, layout, p["terms"], face_size, p["rule"], strength, image_from_world,
                                  name, part)
    else:
        settings.check("method", p["method"])
        result = fit.project_sh(pixels, layout, p["bands"], p["window"], strength, image_from_world, name, part)
    if prepared:
        result.specular = glossy.glossy(pixels, layout, result.coeffs if result.method == "SH" else None,
                                        p["tolerance"], low, strength, image_from_world, name, prepared,
                                        pg.span(progress, model_end, 1.0))
    return result, choice
