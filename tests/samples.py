"""Synthetic inputs for tests: random directions, a sun world, other layouts resampled from a
lat-long image, and the brute-force GGX prefilter (test-only, so it does not ship in the
extension; the specular benchmark uses the same truth)."""
import math

import numpy as np

from basis_lighting.addon.core.image import cubemap, layouts, sphere


def random_directions(n, seed=0):
    d = np.random.default_rng(seed).normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def sun_world(height=256, sun=(0.4, 0.2, 0.89), radius_deg=1.0, power=1.0):
    """An equirect image that is black but for a small bright disk: radiance of one sun."""
    dirs, w = sphere.equirect_grid(height, 2 * height)
    s = np.asarray(sun) / np.linalg.norm(sun)
    inside = dirs @ s > math.cos(math.radians(radius_deg))
    img = np.zeros((height, 2 * height, 3), np.float32)
    img[inside] = power / w[inside].sum()
    return img


def from_equirect(rgb, layout, size):
    """Resamples an equirect image into `layout`: crosses of size x size faces (energy-exact, as
    the Haar cube), disks of size x size pixels (bilinear lookup at each pixel's direction)."""
    if layout in cubemap.CROSSES:
        across, down, _ = cubemap.CROSSES[layout]
        dirs, weights = layouts.grid(layout, down * size, across * size)
        face, row, col = cubemap.texel_of(dirs, size)  # each cross pixel is a texel centre
        out = cubemap.from_equirect(rgb, size)[face, row, col].astype(np.float32)
    else:
        dirs, weights = layouts.grid(layout, size, size)
        out = sample_equirect(rgb, dirs)
    out[weights == 0] = 0.0
    return out


def sample_equirect(rgb, dirs):
    """Bilinear radiance of an equirect image (top row first) in world directions (..., 3)."""
    height, width = rgb.shape[:2]
    u = 0.5 - np.arctan2(dirs[..., 1], dirs[..., 0]) / (2.0 * np.pi)
    v = 0.5 + np.arcsin(np.clip(dirs[..., 2], -1.0, 1.0)) / np.pi
    x, y = u * width - 0.5, (1.0 - v) * height - 0.5
    x0, y0 = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    col = lambda c: c % width  # longitude wraps
    row = lambda r: np.clip(r, 0, height - 1)
    top = rgb[row(y0), col(x0)] * (1 - fx) + rgb[row(y0), col(x0 + 1)] * fx
    bottom = rgb[row(y0 + 1), col(x0)] * (1 - fx) + rgb[row(y0 + 1), col(x0 + 1)] * fx
    return (top * (1 - fy) + bottom * fy).astype(np.float32)


def ggx_reference(rgb, r, roughness, chunk=1 << 16):
    """At unit directions r: the sum over every pixel of the lat-long image of L dOmega D(h)
    (r.l)+ divided by the sum of the weights, D the GGX distribution (alpha = roughness^2) of the
    half vector h = (r + l) / |r + l|, with n = v = r."""
    dirs, omega = sphere.equirect_grid(*rgb.shape[:2])  # float32 below: chunk sums good to 1e-6
    dirs, omega, rgb = (a.astype(np.float32) for a in (dirs.reshape(-1, 3), omega.reshape(-1), rgb.reshape(-1, 3)))
    r, a2 = r.astype(np.float32), np.float32(roughness**4)
    total = np.zeros((len(r), 4))
    for s in range(0, len(dirs), chunk):
        cos = r @ dirs[s : s + chunk].T
        nh = (1 + cos) / np.sqrt(np.maximum(2 + 2 * cos, np.float32(1e-12)))  # r . h
        d = a2 / (np.float32(math.pi) * (nh * nh * (a2 - 1) + 1) ** 2)
        w = d * np.maximum(cos, 0) * omega[s : s + chunk]
        total += np.concatenate([w @ rgb[s : s + chunk], w.sum(1, keepdims=True)], axis=1)
    return total[:, :3] / total[:, 3:]
