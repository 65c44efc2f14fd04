"""The preview's specular (its Specular output): from which roughness the stored SH model's
prefiltered radiance meets the tolerance, and below it the prefiltered lat-long maps the shader
samples by reflection direction, two neighbouring levels mixed by roughness as engines mix mips.

The maps' rungs are the export's ladder (0, 1/3, 2/3, 1) and one at 1/6. Between the mirror and
1/3 a linear mix is no GGX lobe: at 0.1 to 0.2 it keeps most of the mirror's sharp sun, a glint
too bright and too small (the DamagedHelmet under sunset, 56 % of its roughness texels below 1/3).
From the mirror to 1/6 the two mix by alpha = roughness^2, as a lobe widens from a mirror (the
shader and tests.blender.model do the same); above it linearly in roughness.

The SH model is judged against specular.convolve at CHECKS equal-area directions, at the lowest
roughness served and at every rung above it. A Haar model has no SH, so maps serve all. The maps
leave out a compact sun, which the shader adds as GGX reflects it (specular.sun_reflected)."""
from dataclasses import dataclass, replace

from .. import progress as pg
from ..basis import sh, specular
from ..image import cubemap, sphere
from ..image import pixels as px
from . import fit, metrics

__all__ = ["CHECKS", "PREVIEW_SIZE", "MAP_RUNGS", "rungs", "Glossy", "Checks", "reach", "map_levels", "glossy"]

CHECKS = 512
PREVIEW_SIZE = 128  # level 0's cube face: maps at roughness 0, 1/6, 1/3, 2/3, 1 of 512, 256, 256, 128, 64 x half
# [(face size, roughness)]: a map's image key is its place here, so the rung at 1/6 comes last and
# files saved before it keep their keys.
MAP_RUNGS = specular.ladder(PREVIEW_SIZE) + [(PREVIEW_SIZE // 2, 1 / 6)]


def rungs():
    """MAP_RUNGS in roughness order."""
    return sorted(MAP_RUNGS, key=lambda rung: rung[1])


@dataclass
class Glossy:
    min_roughness: float  # the lowest roughness the Specular output serves
    sh_from: float  # SH serves roughness >= sh_from; None: maps serve every roughness
    errors: list  # [(roughness, metrics.errors)] of the SH model's specular
    maps: list  # [(roughness, lat-long (2s, 4s, 3) in world axes, top row first)]
    sun: specular.Sun = None  # the sun the maps leave out (energy with strength), or None


class Checks:
    """The truth the SH specular is judged against, computed once for every candidate model."""

    def __init__(self, source, hot, min_roughness, strength=1.0):
        self.dirs = sphere.fibonacci(CHECKS)
        above = [r for _, r in rungs() if r > min_roughness]
        self.truth = [(r, strength * specular.convolve(source, self.dirs, r, hot))
                      for r in ([min_roughness] if min_roughness > 0 else []) + above]

    def errors(self, coeffs):
        bands = sh.bands_of(len(coeffs))
        return [(r, metrics.errors(specular.sh_radiance(coeffs, self.dirs, specular.band_factors(r, bands)), t))
                for r, t in self.truth]


def reach(errors, tolerance):
    """The least checked roughness from which every check meets the tolerance, or None."""
    found = None
    for roughness, e in reversed(errors):
        if not metrics.meets(e, tolerance):
            break
        found = roughness
    return found


def map_levels(min_roughness, sh_from):
    """The rungs [(face size, roughness)] that the maps need between min_roughness and sh_from."""
    levels = rungs()
    if sh_from is not None and sh_from <= min_roughness:
        return []
    first = max(k for k, (_, r) in enumerate(levels) if r <= min_roughness)
    last = len(levels) - 1 if sh_from is None else min(k for k, (_, r) in enumerate(levels) if r >= sh_from)
    return levels[first : last + 1]


def _lat_long(rgb, layout, size, roughness, source, cool_hot, sun, image_from_world, progress):
    """A map without the sun: `cool_hot` the hot pixels without it (specular.without_sun)."""
    dirs, _ = sphere.equirect_grid(2 * size, 4 * size)
    if roughness > 0:
        return specular.convolve(source, dirs, roughness, cool_hot, progress=progress).reshape(dirs.shape)
    if sun is not None:
        rgb = rgb.copy()
        rgb.reshape(-1, 3)[sun.pixels] = 0.0
    top = fit.world_cube(rgb, layout, size, image_from_world, progress, fit.TOP_PER_TEXEL)  # the radiance itself
    return top[cubemap.texel_of(dirs, size)]


def glossy(pixels, layout="EQUIRECTANGULAR", coeffs=None, tolerance=0.01, min_roughness=0.0, strength=1.0,
           image_from_world=None, name="image", prepared=None, progress=None):
    """The Glossy of a radiance image for an SH model's coefficients (world axes, strength
    applied), or for coeffs None (Haar): maps serve what SH does not. `prepared`: the
    (source, hot, sun, Checks) a model choice already made."""
    rgb, _ = px.sanitize(pixels, name)
    source, hot, sun, checks = prepared or (fit.specular_source(rgb, layout, image_from_world,
                                                                min_roughness < specular.FINE_BELOW) + (None,))
    errors = []
    if coeffs is not None:
        checks = checks or Checks(source, hot, min_roughness, strength)
        errors = checks.errors(coeffs)
    sh_from = reach(errors, tolerance)
    levels = map_levels(min_roughness, sh_from)
    cool_hot = specular.without_sun(hot, sun)
    maps = [(r, strength * _lat_long(rgb, layout, size, r, source, cool_hot, sun, image_from_world,
                                     pg.span(progress, k / len(levels), (k + 1) / len(levels))))
            for k, (size, r) in enumerate(levels)]
    kept = replace(sun, energy=strength * sun.energy) if maps and sun is not None else None
    return Glossy(min_roughness, sh_from, errors, maps, kept)
