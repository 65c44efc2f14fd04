"""Prefiltered specular environment maps (the seed's environment maps, Miller and Hoffman 1984):
the radiance convolved with the GGX lobe, with the split-sum assumption n = v = r (Karis 2013), at
a ladder of roughness levels, as the cube-map mip chain that glTF's EXT_lights_image_based,
Filament and Babylon.js sample by roughness.

Level k of a chain of N has face size size / 2^k and perceptual roughness k / (N - 1), so the
levels map evenly onto roughness 0 to 1 as EXT_lights_image_based asks; GGX's alpha is its
square. Level 0 is the radiance itself. Every other level is, at each texel centre r, the sum over
a source cube's texels l of L(l) dOmega D(h) max(0, r.l), h halfway between r and l, divided by
the sum of the weights alone (the usual n.l-weighted prefilter, normalised so that a constant
world stays that constant). The lobe's tails are long (at roughness 1/3, 4 % of its half vectors
lie beyond 30 degrees, i.e. 60 degrees between r and l), so the sum runs over the whole sphere.

On SH the same lobe is a zonal kernel, so by Funk-Hecke its prefilter scales band l by
f_l = integral of K(c) P_l(c) dc / integral of K(c) dc (f_0 = 1; at roughness 1 GGX's D is
constant and f_l = A_l / pi, Lambert's). The preview's shader evaluates each f_l as a
polynomial in roughness over the range it serves.

A sun is too small for any map: at roughness 0.1 the lobe is about a degree wide, a 128-face
mirror texel 0.7 degree, and no mix of a mirror's texel box with a blurred map is that lobe. So
the preview takes a compact sun out of its maps and adds it as EEVEE does a sun light: GGX's own
reflection of a point light at its direction, alpha widened by the sun's own size (find_sun,
sun_reflected). SH, smooth already, keeps it.
"""
import functools
import math
from dataclasses import dataclass

import numpy as np

from .. import progress as pg
from ..image import cubemap
from ..image.pixels import LUMINANCE
from . import sh

__all__ = ["LOWEST", "SOURCE_MAX", "FINE_SOURCE", "FINE_BELOW", "HOT", "FACTOR_ERROR", "ladder", "lobe", "band_factors",
           "factor_polynomials", "polynomial_factors", "sh_radiance", "Sun", "find_sun", "sun_reflected",
           "hottest", "without_sun", "convolve", "level", "chain"]

LOWEST = 16  # face size of the last level, roughness 1 (EXT_lights_image_based: "say, 16x16")
SOURCE_MAX = 16  # face size of the coarse cube the blurred levels sum, besides the HOT pixels
# Below roughness 1/3 a lobe is narrower than a 16-face texel: at 1/6 the 16-face sum is 9.8 % off
# brute force (forest), a 32-face one 1.6-1.8 % (forest, studio), a 64-face one 0.2-0.5 %.
FINE_SOURCE, FINE_BELOW = 64, 1 / 3
HOT = 4096  # the image's most energetic pixels, summed where they are (suns, lamps)
# The factor polynomials' largest error: degree 8 on roughness 0.3..1 for 33 bands, whose
# specular then moves 0.17 % at most on the bundled HDRIs (linear steps of 1/16: up to 2 %).
FACTOR_ERROR = 2e-4
# A sun: the pixels above SUN_CONTRAST x the median luminance within SUN_REACH of the brightest,
# when their RMS radius is at most SUN_RADIUS_MAX. On the bundled HDRIs the suns and lamps of city,
# interior, night, sunrise and sunset measure 0.23-0.50 degree; forest's canopy-broken sun (1.18),
# studio's softbox (1.46) and courtyard's sky (1.10) are shapes the maps keep.
SUN_CONTRAST, SUN_REACH, SUN_RADIUS_MAX = 50.0, math.radians(3.0), math.radians(0.75)
# alpha'^2 = alpha^2 + SUN_WIDEN radius^2, GGX through a sun of that size. A sphere's glint against
# the sum over the sun's own pixels, the five suns: 2.8-5.9 % at roughness 0.1 (0 gives 5.0-10.0, 0.5
# 1.7-11.7), 0.2-0.6 % at 0.2, 9-52 % at 0.05. Near a sun the maps' mix is 118-244 % off at 0.1.
SUN_WIDEN = 0.25
_NODES = 1 << 14  # midpoint rule over the angle r.l: the narrowest lobe served (0.05 rad) gets 300


def ladder(size, lowest=LOWEST):
    """[(face size, perceptual roughness)] of a chain whose level 0 has faces of `size`, down to
    faces of `lowest` (16 for EXT_lights_image_based; 1 for cmgen's KTX, a full mip chain)."""
    cubemap.check_face_size(size)
    sizes = [size >> k for k in range(max(1, int(math.log2(max(size // lowest, 1))) + 1))]
    return [(s, k / max(len(sizes) - 1, 1)) for k, s in enumerate(sizes)]


def lobe(c, roughness):
    """The prefilter's weight at cos(r.l) = c, up to a constant: GGX D(h) max(0, c), where
    cos^2 of h's angle to r is (1 + c) / 2. Overwrites c (float32 arrays of millions)."""
    a2 = max(roughness, 1e-4) ** 4  # alpha = roughness^2
    q = c * np.float32(0.5 * (a2 - 1.0))
    q += np.float32(0.5 * (a2 + 1.0))
    q *= q
    np.maximum(c, 0.0, out=c)
    c /= q
    return c


@functools.lru_cache(maxsize=8)
def _quadrature(bands):
    """Midpoint nodes over the angle r.l (the lobe is zero beyond 90 degrees): cos, and the
    Legendre polynomials times sin (nodes, bands)."""
    theta = (np.arange(_NODES) + 0.5) * (0.5 * math.pi / _NODES)
    c = np.cos(theta)
    return c, np.polynomial.legendre.legvander(c, bands - 1) * np.sin(theta)[:, None]


def band_factors(roughness, bands):
    """The lobe's SH factors f_l at each roughness (..., bands) (f_l L_lm is the prefilter of SH
    radiance L_lm); a mirror, roughness 0, keeps every band."""
    r = np.atleast_1d(np.asarray(roughness, np.float64))
    c, p = _quadrature(int(bands))
    f = np.stack([lobe(c.copy(), v) for v in r.ravel()]) @ p
    f = np.where(r.reshape(-1, 1) > 0.0, f / f[:, :1], 1.0)
    return f.reshape(np.shape(roughness) + (int(bands),))


def _window(roughness, low):
    """Roughness in [low, 1] as x in [-1, 1], the polynomials' variable (clamped like the shader's)."""
    if low >= 1.0:
        return np.zeros(np.shape(roughness))
    return np.clip((2.0 * np.asarray(roughness, np.float64) - low - 1.0) / (1.0 - low), -1.0, 1.0)


def factor_polynomials(bands, low, max_degree=12):
    """Power-series coefficients (bands, d + 1), lowest first, of each f_l in x = _window(r, low)
    for roughness r in [low, 1]: of the least degree d whose error stays within FACTOR_ERROR."""
    if low >= 1.0:
        return band_factors(1.0, bands)[:, None]
    x = np.cos(np.pi * (np.arange(64) + 0.5) / 64)  # Chebyshev nodes: a near-minimax fit
    r = low + (x + 1.0) * (1.0 - low) / 2.0
    f = band_factors(r, bands)
    fine = np.linspace(-1.0, 1.0, 129)
    exact = band_factors(low + (fine + 1.0) * (1.0 - low) / 2.0, bands)
    for degree in range(2, max_degree + 1):
        cheb = np.polynomial.chebyshev.chebfit(x, f, degree)
        if np.abs(np.polynomial.chebyshev.chebval(fine, cheb).T - exact).max() <= FACTOR_ERROR:
            break
    return np.stack([np.polynomial.chebyshev.cheb2poly(c) for c in cheb.T])


def polynomial_factors(polys, roughness, low):
    """The factors (bands,) the preview's shader computes at `roughness` from factor_polynomials."""
    return np.polynomial.polynomial.polyval(_window(roughness, low), polys.T)


def sh_radiance(coeffs, directions, factors):
    """Prefiltered radiance (N, 3) at unit directions of SH radiance coefficients (n*n, 3) with
    per-band factors (n,), or each direction's own (N, n)."""
    bands = sh.bands_of(len(coeffs))
    l, _ = sh.degrees(bands)
    return (sh.evaluate(directions, bands) * np.asarray(factors)[..., l]) @ np.asarray(coeffs)


@dataclass(frozen=True)
class Sun:
    direction: np.ndarray  # (3,) unit, the axes of the image's directions
    energy: np.ndarray  # (3,) the sum of L dOmega over its pixels
    radius: float  # the RMS angle of its pixels from the direction, radians, luminance-weighted
    pixels: np.ndarray  # flat indices of its pixels


def find_sun(rgb, dirs, weights):
    """The image's compact sun or lamp (Sun), or None: pixels of directions (H, W, 3) and solid
    angles (H, W)."""
    y = rgb.reshape(-1, 3) @ LUMINANCE
    d = dirs.reshape(-1, 3)
    peak = int(np.argmax(y))
    pixels = np.flatnonzero((y > SUN_CONTRAST * np.median(y)) & (d @ d[peak] > math.cos(SUN_REACH)))
    if len(pixels) == 0:
        return None
    w = weights.reshape(-1)[pixels]
    yw = y[pixels] * w
    centre = yw @ d[pixels]
    centre /= np.linalg.norm(centre)
    radius = math.sqrt(float(yw @ np.arccos(np.clip(d[pixels] @ centre, -1.0, 1.0)) ** 2 / yw.sum()))
    if radius > SUN_RADIUS_MAX:
        return None
    return Sun(centre, (rgb.reshape(-1, 3)[pixels] * w[:, None]).sum(0), radius, pixels)


def sun_reflected(sun, normals, views, roughness):
    """What a GGX surface of Fresnel 1 reflects of the sun towards unit `views` (N, 3, surface to
    eye) at unit `normals` (N, 3): E D(h) G1(n.l) G1(n.v) / (4 n.v), the sun as a point light at
    its direction with alpha widened by its size, as EEVEE draws a sun light (Smith's G1)."""
    a2 = np.asarray(roughness, np.float64) ** 4 + SUN_WIDEN * sun.radius**2
    h = views + sun.direction
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    nh = np.einsum("ij,ij->i", normals, h)
    nl = np.maximum(normals @ sun.direction, 0.0)
    nv = np.maximum(np.einsum("ij,ij->i", normals, views), 1e-3)
    g1 = lambda x: 2.0 * x / (x + np.sqrt(a2 + (1.0 - a2) * x * x))
    d = a2 / (math.pi * (nh * nh * (a2 - 1.0) + 1.0) ** 2)
    return (d * g1(nl) * g1(nv) / (4.0 * nv))[:, None] * sun.energy


def hottest(rgb, dirs, weights, count=None, keep=None):
    """The image's `count` most energetic pixels, which the blurred levels sum where they are (a
    sun or a lamp keeps its exact place instead of spreading over a coarse texel): (the image
    without them, an image that is 1 where they were, and (their directions (K, 3), L dOmega
    (K, 3), dOmega (K,), flat pixel indices (K,))), for pixels of directions (H, W, 3) and solid
    angles (H, W); the flat indices `keep` (a sun's) are among them."""
    count = HOT if count is None else count
    energy = rgb.reshape(-1, 3) * weights.reshape(-1, 1)
    rank = energy @ LUMINANCE
    if keep is not None:  # all of them, however many a large image's sun has
        rank[keep], count = np.inf, max(count, len(keep))
    top = np.argpartition(-rank, count)[:count] if count < len(energy) else np.arange(len(energy))
    cool, where = rgb.reshape(-1, 3).copy(), np.zeros((len(energy), 3), np.float32)
    cool[top], where[top] = 0.0, 1.0
    hot = (dirs.reshape(-1, 3)[top], energy[top], weights.reshape(-1)[top], top)
    return cool.reshape(rgb.shape), where.reshape(rgb.shape), hot


def without_sun(hot, sun):
    """The hot pixels with the sun's dark: they keep their solid angle, so the weights still
    partition the sphere."""
    if sun is None:
        return hot
    energy = np.where(np.isin(hot[3], sun.pixels)[:, None], 0.0, hot[1])
    return hot[:1] + (energy,) + hot[2:]


def convolve(sources, directions, roughness, hot, chunk=256, progress=None):
    """The prefiltered radiance (N, 3) at unit `directions` (N, 3) at `roughness` > 0: the sum
    over a source cube ({face size M: (radiance cube (6, M, M, 3) without the hot pixels, the
    fraction (6, M, M) of each texel they leave)}: FINE_SOURCE below FINE_BELOW where there is
    one, else SOURCE_MAX) and over the hot pixels themselves. The weights partition the sphere,
    so a constant world stays exactly constant."""
    cube, left = sources.get(FINE_SOURCE if roughness < FINE_BELOW else SOURCE_MAX, sources[SOURCE_MAX])
    m = cube.shape[1]
    omega = np.tile(cubemap.solid_angles(m).reshape(-1), 6) * left.reshape(-1)
    light = np.concatenate([np.concatenate([cube.reshape(-1, 3) * omega[:, None], omega[:, None]], axis=1),
                            np.concatenate([hot[1], hot[2][:, None]], axis=1)]).astype(np.float32)
    src = np.concatenate([cubemap.directions(m).reshape(-1, 3), hot[0]]).astype(np.float32)
    out_dirs = np.asarray(directions, np.float32).reshape(-1, 3)
    out = np.empty((len(out_dirs), 4))
    for s in range(0, len(out_dirs), chunk):
        out[s : s + chunk] = lobe(out_dirs[s : s + chunk] @ src.T, roughness) @ light
        pg.report(progress, (s + chunk) / len(out_dirs))
    return out[:, :3] / out[:, 3:]


def level(sources, size, roughness, hot, progress=None):
    """The prefiltered cube (6, size, size, 3) at `roughness` (convolve at its texel centres)."""
    return convolve(sources, cubemap.directions(size), roughness, hot, progress=progress).reshape(6, size, size, 3)


def chain(top, sources, hot, lowest=LOWEST, progress=None):
    """The mip chain [(roughness, cube (6, s, s, 3))] whose level 0 is the cube `top`, down to faces
    of `lowest`; the blurred levels sum the `sources` and the `hot` pixels (level, hottest)."""
    steps = ladder(top.shape[1], lowest)
    levels = [(0.0, top)]
    for k, (size, roughness) in enumerate(steps[1:], 1):
        part = pg.span(progress, (k - 1) / (len(steps) - 1), k / (len(steps) - 1))
        levels.append((roughness, level(sources, size, roughness, hot, progress=part)))
    return levels
