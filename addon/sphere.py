"""Directions, pixel solid angles and normal sets on the unit sphere, in Blender's world axes (Z up).

Equirectangular (as Cycles): u = 0.5 - atan2(y, x) / 2pi, v = 0.5 + asin(z) / pi.
Mirror ball (as Cycles): the ball's normal at disk point (x, z) = (2u-1, 2v-1) is
(x, -sqrt(1 - x^2 - z^2), z); the view ray (0, 1, 0) reflects off it. The map is equal-area:
4 sr per unit of disk area. Image rows are top first, so row r sits at v = 1 - (r + 0.5) / H.
"""
import math

import numpy as np

LAYOUTS = ("EQUIRECTANGULAR", "MIRROR_BALL")


def equirect_rows(height):
    """Per row: z of the row centre and the exact solid angle of one pixel divided by 2pi/W."""
    edges = math.pi / 2 - math.pi * np.arange(height + 1) / height
    band = np.sin(edges[:-1]) - np.sin(edges[1:])
    return np.cos(math.pi * (np.arange(height) + 0.5) / height), band


def equirect_phi(width):
    """Azimuth atan2(y, x) of each column centre."""
    return math.pi - 2.0 * math.pi * (np.arange(width) + 0.5) / width


def equirect_grid(height, width):
    """Unit directions (H, W, 3) and solid angles (H, W) of every pixel."""
    z, band = equirect_rows(height)
    phi = equirect_phi(width)
    s = np.sqrt(1.0 - z * z)[:, None]
    dirs = np.stack(np.broadcast_arrays(s * np.cos(phi), s * np.sin(phi), z[:, None]), axis=-1)
    return dirs, np.repeat(band[:, None] * (2.0 * math.pi / width), width, axis=1)


def _disk_to_direction(x, z):
    c = np.sqrt(np.clip(1.0 - x * x - z * z, 0.0, None))
    return np.stack([2.0 * c * x, 1.0 - 2.0 * c * c, 2.0 * c * z], axis=-1)


def mirrorball_grid(height, width, subsamples=4):
    """Unit directions (H, W, 3) and solid angles (H, W) of a mirror-ball image's pixels.

    Rim pixels are weighted by the fraction of their area inside the disk (subsampled), so the
    weights sum to 4pi; pixels outside the disk get weight 0.
    """
    def centres(n, k):  # k sub-sample centres per pixel, in disk coordinates [-1, 1]
        return -1.0 + (np.arange(n * k) + 0.5) * (2.0 / (n * k))

    xs = centres(width, subsamples).reshape(width, subsamples)
    zs = -centres(height, subsamples).reshape(height, subsamples)  # top row first
    inside = (xs[None, :, None, :] ** 2 + zs[:, None, :, None] ** 2) <= 1.0
    coverage = inside.mean(axis=(2, 3))
    x, z = xs.mean(axis=1)[None, :], zs.mean(axis=1)[:, None]
    r = np.maximum(np.hypot(x, z), 1.0)  # rim centres just outside the disk map to its edge
    dirs = _disk_to_direction(*np.broadcast_arrays(x / r, z / r))
    return dirs, coverage * (16.0 / (width * height))


def grid(layout, height, width):
    if layout == "EQUIRECTANGULAR":
        return equirect_grid(height, width)
    if layout == "MIRROR_BALL":
        return mirrorball_grid(height, width)
    raise ValueError(f"unsupported layout {layout!r}; expected one of {', '.join(LAYOUTS)}")


def fibonacci(n):
    """n near-uniform unit directions (equal area each): the normal set for error metrics."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = i * math.pi * (3.0 - math.sqrt(5.0))
    s = np.sqrt(1.0 - z * z)
    return np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=-1)
