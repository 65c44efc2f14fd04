"""Directions, pixel solid angles and normal sets on the unit sphere, in Blender's world axes (Z up).

Equirectangular (as Cycles): u = 0.5 - atan2(y, x) / 2pi, v = 0.5 + asin(z) / pi.
Mirror ball (as Cycles): the ball's normal at disk point (x, z) = (2u-1, 2v-1) is
(x, -sqrt(1 - x^2 - z^2), z); the view ray (0, 1, 0) reflects off it. The map is equal-area:
4 sr per unit of disk area. Angular map (Debevec's light probe): the disk point at radius r
shows the direction at angle pi*r from the centre direction; it is placed like the mirror ball
(centre -Y, image right +X, image up +Z), so probe axes (x, y, z) are world (x, -z, y).
Image rows are top first, so row r sits at v = 1 - (r + 0.5) / H.
"""
import math

import numpy as np

__all__ = ["equirect_rows", "equirect_phi", "equirect_grid", "equirect_pixel", "mirrorball_direction",
           "angular_direction", "mirrorball_grid", "angular_grid", "fibonacci"]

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


def equirect_pixel(d, height, width):
    """(row, column) of the pixel holding unit direction d (..., 3), rows top first."""
    d = np.asarray(d, dtype=np.float64)
    u = 0.5 - np.arctan2(d[..., 1], d[..., 0]) / (2.0 * math.pi)
    v = 0.5 + np.arcsin(np.clip(d[..., 2], -1.0, 1.0)) / math.pi
    return (np.minimum(((1.0 - v) * height).astype(int), height - 1), (u * width).astype(int) % width)


def mirrorball_direction(x, z):
    """World direction shown at mirror-ball disk point (x, z), |(x, z)| <= 1."""
    c = np.sqrt(np.clip(1.0 - x * x - z * z, 0.0, None))
    return np.stack([2.0 * c * x, 1.0 - 2.0 * c * c, 2.0 * c * z], axis=-1)


def angular_direction(x, z):
    """World direction shown at angular-map disk point (x, z), |(x, z)| <= 1."""
    r = np.hypot(x, z)
    s = np.sin(math.pi * r) / np.maximum(r, 1e-30)
    return np.stack([s * x, -np.cos(math.pi * r), s * z], axis=-1)


def _mirrorball_density(r):
    return np.full_like(r, 4.0)  # equal-area: 4pi over the unit disk's area pi


def _angular_density(r):
    """Solid angle per unit disk area: sin(theta) dtheta dphi / (r dr dphi), theta = pi r."""
    return math.pi * np.where(r > 1e-12, np.sin(math.pi * r) / np.maximum(r, 1e-30), math.pi)


def _disk_grid(height, width, direction, density, subsamples):
    """Pixel directions (at the centre, pulled onto the disk) and solid angles, averaging the
    density over subsamples so rim pixels count only their part inside the disk."""
    weights = np.zeros((height, width))
    for i in range(subsamples):
        z = 1.0 - 2.0 * (np.arange(height)[:, None] + (i + 0.5) / subsamples) / height  # top row first
        for j in range(subsamples):
            x = -1.0 + 2.0 * (np.arange(width)[None, :] + (j + 0.5) / subsamples) / width
            r = np.hypot(x, z)
            weights += np.where(r <= 1.0, density(r), 0.0)
    weights *= 4.0 * math.pi / weights.sum()  # the rim's subsampling error, spread: constants stay exact
    x = -1.0 + (2.0 * np.arange(width) + 1.0) / width
    z = 1.0 - (2.0 * np.arange(height) + 1.0) / height
    r = np.maximum(np.hypot(x[None, :], z[:, None]), 1.0)  # rim centres just outside map to the edge
    return direction(*np.broadcast_arrays(x[None, :] / r, z[:, None] / r)), weights


def mirrorball_grid(height, width, subsamples=4):
    """Unit directions (H, W, 3) and solid angles (H, W) of a mirror-ball image; they sum to 4pi
    and pixels outside the disk get weight 0."""
    return _disk_grid(height, width, mirrorball_direction, _mirrorball_density, subsamples)


def angular_grid(height, width, subsamples=4):
    """Unit directions (H, W, 3) and solid angles (H, W) of an angular-map image."""
    return _disk_grid(height, width, angular_direction, _angular_density, subsamples)


def fibonacci(n):
    """n near-uniform unit directions (equal area each): the normal set for error metrics."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = i * math.pi * (3.0 - math.sqrt(5.0))
    s = np.sqrt(1.0 - z * z)
    return np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=-1)
