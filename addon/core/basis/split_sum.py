"""The environment BRDF of the split-sum approximation (Karis 2013, "Real Shading in Unreal Engine
4"): specular image-based light = the prefiltered radiance along the reflection (specular.py) x
(F0 * A + B), where A and B integrate the GGX microfacet BRDF with Schlick's Fresnel over the
hemisphere for a view at cos theta_v = n.v and a perceptual roughness r (GGX alpha = r^2):

    A = E[(1 - Fc) w],  B = E[Fc w],  Fc = (1 - v.h)^5,  w = G2(v, l) (v.h) / ((n.h) (n.v))

over half vectors h drawn from D(h) (n.h), l the reflection of v about h. G2 is Smith's
height-correlated masking-shadowing 1 / (1 + Lambda(v) + Lambda(l)), the one Cycles' GGX uses.
table() tabulates (A, B) by that quadrature, for a shader to read as a small image. Not Karis'
analytic fit for mobile: measured against this integral it is off by up to 0.44 in A (rough,
grazing), and 0.15 at n.v = 0.5.

The same samples give the radiance lobe's matched roughness M: the prefilter (specular.py) assumes
n = v = r, but seen at grazing the BRDF's lobe over light directions is wider than that. M is the
roughness whose prefilter lobe has the BRDF lobe's mean cosine to its mean direction, E[l] under
the weights w: their band-1 SH moments agree (specular.band_factors). Measured on the bundled
forest, sunset and studio, a metal sphere's reflected radiance read at M along the dominant
direction is 5.6 / 5.4 / 21 % off the BRDF-weighted truth at roughness 0.8 against 13.6 / 11.0 /
32 % at the roughness itself, and no worse at 0.4."""
import functools

import numpy as np

from . import specular

__all__ = ["SIZE", "LOWEST_NV", "TEXELS", "smith_lambda", "integrate", "matched", "table", "lookup", "texture",
           "nearest"]

SIZE = 32  # table() samples n.v and roughness at this many points each, ends included
LOWEST_NV = 1.0 / 32  # and n.v from here (at 0 the view lies in the surface: no reflection to sample)
# texture()'s side: a shader reads it with Closest, since EEVEE mip-maps Linear images by the
# lookup's screen derivatives, and (n.v, roughness) change fast across a small sphere's pixels:
# Linear on the 32^2 table put a 32-px preview 3.6 % off its own model, Closest on this 0.04 %
TEXELS = 128


def smith_lambda(cos_theta, alpha):
    """Smith's Lambda for GGX at a direction cos_theta off the normal."""
    c2 = np.clip(cos_theta, 1e-7, 1.0) ** 2
    return 0.5 * (np.sqrt(1.0 + alpha * alpha * (1.0 - c2) / c2) - 1.0)


def _hammersley(count):
    """The Hammersley points (k + 0.5) / count and k's bits reversed, as fractions."""
    k = np.arange(count, dtype=np.uint32)
    bits = (k << np.uint32(16)) | (k >> np.uint32(16))
    for shift, mask in ((1, 0x55555555), (2, 0x33333333), (4, 0x0F0F0F0F), (8, 0x00FF00FF)):
        shift, mask = np.uint32(shift), np.uint32(mask)
        bits = ((bits & mask) << shift) | ((bits >> shift) & mask)
    return (k + 0.5) / count, bits.astype(np.float64) / 2.0 ** 32


def integrate(n_v, roughness, samples=1024):
    """(A, B, M) at each pair of n.v and roughness (broadcast), by GGX importance sampling of the
    half vector over `samples` Hammersley points."""
    n_v, roughness = np.broadcast_arrays(np.asarray(n_v, np.float64), np.asarray(roughness, np.float64))
    alpha = np.maximum(roughness, 1e-3)[..., None] ** 2
    u, w = _hammersley(samples)
    cos_h = np.sqrt((1.0 - u) / (1.0 + (alpha * alpha - 1.0) * u))  # D(h) (n.h) sampled
    sin_h, phi = np.sqrt(1.0 - cos_h * cos_h), 2.0 * np.pi * w
    nv = np.clip(n_v, 1e-4, 1.0)[..., None]
    v = np.stack([np.sqrt(1.0 - nv * nv), np.zeros_like(nv), nv], -1)
    h = np.stack([sin_h * np.cos(phi), sin_h * np.sin(phi), cos_h], -1)
    v_h = np.sum(v * h, -1)
    n_l = 2.0 * v_h * cos_h - nv  # l = 2 (v.h) h - v, its z
    g2 = 1.0 / (1.0 + smith_lambda(nv, alpha) + smith_lambda(n_l, alpha))
    weight = np.where(n_l > 0, g2 * v_h / (cos_h * nv), 0.0)
    fc = (1.0 - v_h) ** 5
    l = 2.0 * v_h[..., None] * h - v
    mean = np.sum(weight[..., None] * l, -2) / np.maximum(np.sum(weight, -1), 1e-12)[..., None]
    return np.mean((1.0 - fc) * weight, -1), np.mean(fc * weight, -1), matched(np.linalg.norm(mean, axis=-1))


@functools.lru_cache(maxsize=1)
def _mean_cosines(steps=513):
    """Roughness 0..1 and its prefilter lobe's mean cosine (band 1's factor), which falls from 1."""
    r = np.linspace(0.0, 1.0, steps)
    return r, specular.band_factors(r, 2)[:, 1]


def matched(mean_cosine):
    """The perceptual roughness whose prefilter lobe has this mean cosine to its axis (1 beyond)."""
    r, f1 = _mean_cosines()
    return np.interp(mean_cosine, f1[::-1], r[::-1])


@functools.lru_cache(maxsize=2)
def table(size=SIZE, samples=4096):
    """(A, B, M), each (size, size): rows roughness from 0 to 1, columns n.v from LOWEST_NV to 1
    (kept: 0.7 s on 2 cores at the defaults, a row at a time to stay in cache; read-only)."""
    n_v = np.linspace(LOWEST_NV, 1.0, size)[None, :]
    rows = [integrate(n_v, np.full((1, 1), r), samples) for r in np.linspace(0.0, 1.0, size)]
    return tuple(np.concatenate(part) for part in zip(*rows))


def lookup(tables, n_v, roughness):
    """(A, B, M) from table() at n.v and roughness, bilinear between its samples."""
    size = tables[0].shape[0]
    x = np.clip((np.asarray(n_v, np.float64) - LOWEST_NV) / (1 - LOWEST_NV), 0, 1) * (size - 1)
    y = np.clip(np.asarray(roughness, np.float64), 0, 1) * (size - 1)
    x0, y0 = np.minimum(x.astype(int), size - 2), np.minimum(y.astype(int), size - 2)
    fx, fy = x - x0, y - y0

    def bilinear(t):
        return ((1 - fy) * ((1 - fx) * t[y0, x0] + fx * t[y0, x0 + 1])
                + fy * ((1 - fx) * t[y0 + 1, x0] + fx * t[y0 + 1, x0 + 1]))
    return tuple(bilinear(t) for t in tables)


def _centres(texels):
    """n.v (columns) and roughness (rows) at the centres of a texture's texels."""
    t = (np.arange(texels) + 0.5) / texels
    return LOWEST_NV + t * (1 - LOWEST_NV), t


@functools.lru_cache(maxsize=2)
def texture(texels=TEXELS):
    """(A, B, M) at the centres of texels x texels (rows roughness 0 to 1, columns n.v from
    LOWEST_NV to 1): the table's bilinear lookup, for a shader to read nearest (texels, texels, 3;
    kept: read-only)."""
    n_v, roughness = _centres(texels)
    return np.stack(lookup(table(), n_v[None, :], roughness[:, None]), -1)


def nearest(pixels, n_v, roughness):
    """(A, B, M) from texture() at n.v and roughness, as a Closest lookup reads it."""
    texels = pixels.shape[0]
    x = np.clip((np.asarray(n_v, np.float64) - LOWEST_NV) / (1 - LOWEST_NV) * texels, 0, texels - 1).astype(int)
    y = np.clip(np.asarray(roughness, np.float64) * texels, 0, texels - 1).astype(int)
    return tuple(np.moveaxis(pixels[y, x], -1, 0))
