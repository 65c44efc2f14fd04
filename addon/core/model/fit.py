"""Fitting one model of a given size to a radiance image: SH of n bands, or the k most important
Haar terms of a world-axis cube map, each with its error estimate."""
import time

import numpy as np

from .. import progress as pg
from ..basis import haar, irradiance, projection, rotation, specular, window
from ..image import cubemap, layouts
from ..image import pixels as px
from . import settings
from .reference import estimate_errors
from .results import HaarResult, SHResult

__all__ = ["project_sh", "project_haar", "world_cube", "TOP_PER_TEXEL", "specular_source", "prefilter"]


def project_sh(pixels, layout="EQUIRECTANGULAR", bands=3, window_kind="NONE", strength=1.0,
               image_from_world=None, name="image", progress=None):
    """Projects a radiance image to an SH model of `bands` bands.

    image_from_world: the 3x3 matrix M with image direction = M @ world direction (the Mapping
    node's rotation); the coefficients are rotated exactly instead of resampling the image.
    """
    settings.check("bands", bands)
    t0 = time.perf_counter()
    rgb, notes = px.sanitize(pixels, name)
    t1 = time.perf_counter()
    coeffs = projection.project(rgb, layout, bands, pg.span(progress, 0.0, 0.6))
    t2 = time.perf_counter()
    if window_kind == "AUTO":
        band_weights, _ = window.auto(coeffs)
    else:
        band_weights = window.weights(window_kind, bands)
    coeffs = window.apply(coeffs, band_weights)
    # In image axes: the exact rotation and the scale leave the relative error as it is.
    errors = estimate_errors(rgb, layout, lambda n: irradiance.evaluate(coeffs, n),
                             progress=pg.span(progress, 0.6, 1.0))
    t3 = time.perf_counter()
    if image_from_world is not None and not np.allclose(image_from_world, np.eye(3)):
        coeffs = rotation.rotate(coeffs, image_from_world)
    timings = {"sanitize_s": t1 - t0, "project_s": t2 - t1, "estimate_s": t3 - t2,
               "total_s": time.perf_counter() - t0}
    return SHResult(coeffs * strength, bands, window_kind, band_weights, errors, timings, notes)


def world_cube(rgb, layout, face_size, image_from_world=None, progress=None, per_texel=4):
    """Cube map (6, N, N, 3) in world axes of an image in any layout (energy-exact resampling;
    per_texel: how finely a pixel's footprint is cut, cubemap.from_equirect)."""
    if layout == "EQUIRECTANGULAR":
        return cubemap.from_equirect(rgb, face_size, image_from_world, per_texel, progress=progress)
    dirs, weights = layouts.grid(layout, *rgb.shape[:2])
    if image_from_world is not None:
        dirs = dirs @ np.asarray(image_from_world)
    return cubemap.from_grid(rgb, dirs, weights, face_size, per_texel)


# A specular level 0 (a mirror's view) cuts footprints at 2 pieces per texel, not 4: as exact in
# energy, and a 1k lat-long's first 128^2 cube takes 0.46 s instead of 2.4 s (its resampling plan).
TOP_PER_TEXEL = 2


def project_haar(pixels, layout="EQUIRECTANGULAR", terms=settings.HAAR_DEFAULT_TERMS, face_size=64,
                 rule="IRRADIANCE", strength=1.0, image_from_world=None, name="image", progress=None):
    """Resamples the image into a world-axis cube map and keeps its `terms` most important Haar
    terms. Haar does not rotate exactly, so the Mapping rotation is applied while resampling."""
    settings.check("face_size", face_size)
    settings.check("terms", terms)
    t0 = time.perf_counter()
    rgb, notes = px.sanitize(pixels, name)
    cube = world_cube(rgb, layout, face_size, image_from_world, pg.span(progress, 0.0, 0.5))
    index, kept = haar.select(haar.analyse(cube), terms, rule)
    t1 = time.perf_counter()
    errors = estimate_errors(rgb, layout, lambda n: haar.irradiance_of(index, kept, face_size, n),
                             image_from_world, pg.span(progress, 0.5, 1.0))
    timings = {"project_s": t1 - t0, "estimate_s": time.perf_counter() - t1,
               "total_s": time.perf_counter() - t0}
    return HaarResult(index, kept * strength, face_size, rule, errors, timings, notes)


def specular_source(rgb, layout, image_from_world=None, fine=True):
    """(sources, hot, sun) that specular.convolve sums for a sanitized image, in world axes: cubes
    of the image without its hottest pixels, {face size: (cube, the fraction of each texel left)}
    of SOURCE_MAX and with `fine` FINE_SOURCE, those pixels where they are (its sun's among them),
    and its compact sun (specular.find_sun) or None."""
    dirs, weights = layouts.grid(layout, *rgb.shape[:2])
    if image_from_world is not None:
        dirs = dirs @ np.asarray(image_from_world)
    sun = specular.find_sun(rgb, dirs, weights)
    cool, where, hot = specular.hottest(rgb, dirs, weights, keep=None if sun is None else sun.pixels)
    sizes = (specular.SOURCE_MAX,) + ((specular.FINE_SOURCE,) if fine else ())
    return {size: _source(cool, where, layout, size, image_from_world) for size in sizes}, hot, sun


def _source(cool, where, layout, size, image_from_world):
    left = 1.0 - world_cube(where, layout, size, image_from_world)[..., 0]
    spread = world_cube(cool, layout, size, image_from_world)  # the cool energy over whole texels
    return np.divide(spread, left[..., None], out=np.zeros_like(spread), where=left[..., None] > 1e-9), left


def prefilter(pixels, layout="EQUIRECTANGULAR", size=128, strength=1.0, image_from_world=None, name="image",
              lowest=specular.LOWEST, progress=None):
    """The prefiltered specular mip chain [(roughness, cube (6, s, s, 3))] of a radiance image, in
    world axes, level 0 of face size `size` down to `lowest` (specular.py): level 0 is the
    energy-exact cube, the blurred levels sum a coarse cube of the image (and a fine one for a
    chain with levels below roughness 1/3: KTX's full chain has 1/7 and 2/7) and its hottest
    pixels where they are."""
    rgb, _ = px.sanitize(pixels, name)
    fine = any(0.0 < r < specular.FINE_BELOW for _, r in specular.ladder(size, lowest))
    source, hot, _ = specular_source(rgb, layout, image_from_world, fine)  # exports keep their sun
    top = world_cube(rgb, layout, size, image_from_world, pg.span(progress, 0.0, 0.2), TOP_PER_TEXEL)
    levels = specular.chain(top, source, hot, lowest, pg.span(progress, 0.2, 1.0))
    return [(roughness, cube * strength) for roughness, cube in levels]
