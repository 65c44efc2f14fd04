"""The environment BRDF of the split-sum approximation (Karis 2013, "Real Shading in Unreal Engine
4"): specular image-based light = the prefiltered radiance along the reflection (specular.py) x
(F0 * A + B), where A and B integrate the GGX microfacet BRDF with Schlick's Fresnel over the
hemisphere for a view at cos theta_v = n.v and a perceptual roughness r (GGX alpha = r^2):

    A = E[(1 - Fc) w],  B = E[Fc w],  Fc = (1 - v.h)^5,  w = G2(v, l) (v.h) / ((n.h) (n.v))

over half vectors h drawn from D(h) (n.h), l the reflection of v about h. G2 is Smith's
height-correlated masking-shadowing 1 / (1 + Lambda(v) + Lambda(l)), the one Cycles' GGX uses.
table() tabulates (A, B) by that quadrature, for a shader to read as a small image. Not Karis'
analytic fit for mobile: measured against this integral it is off by up to 0.44 in A (rough,
grazing), and 0.15 at n.v = 0.5."""
import functools

import numpy as np

__all__ = ["SIZE", "LOWEST_NV", "smith_lambda", "integrate", "table", "lookup"]

SIZE = 32  # table() samples n.v and roughness at this many points each, ends included
LOWEST_NV = 1.0 / 32  # and n.v from here (at 0 the view lies in the surface: no reflection to sample)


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
    """(A, B) at each pair of n.v and roughness (broadcast), by GGX importance sampling of the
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
    return np.mean((1.0 - fc) * weight, -1), np.mean(fc * weight, -1)


@functools.lru_cache(maxsize=2)
def table(size=SIZE, samples=4096):
    """(A, B), each (size, size): rows roughness from 0 to 1, columns n.v from LOWEST_NV to 1
    (kept: 3.5 s on 2 cores at the defaults; treat them as read-only)."""
    return integrate(np.linspace(LOWEST_NV, 1.0, size)[None, :], np.linspace(0.0, 1.0, size)[:, None], samples)


def lookup(tables, n_v, roughness):
    """(A, B) from table() at n.v and roughness, bilinear between its samples."""
    size = tables[0].shape[0]
    x = np.clip((np.asarray(n_v, np.float64) - LOWEST_NV) / (1 - LOWEST_NV), 0, 1) * (size - 1)
    y = np.clip(np.asarray(roughness, np.float64), 0, 1) * (size - 1)
    x0, y0 = np.minimum(x.astype(int), size - 2), np.minimum(y.astype(int), size - 2)
    fx, fy = x - x0, y - y0

    def bilinear(t):
        return ((1 - fy) * ((1 - fx) * t[y0, x0] + fx * t[y0, x0 + 1])
                + fy * ((1 - fx) * t[y0 + 1, x0] + fx * t[y0 + 1, x0 + 1]))
    return bilinear(tables[0]), bilinear(tables[1])
