"""The rays of a transfer bake. Each vertex casts the same D cosine-distributed directions about
its normal (Fibonacci points on the unit disk lifted to the hemisphere, Malley's method), turned
about the normal by a per-vertex golden-ratio angle so that neighbouring vertices do not share
one pattern's error (noise, not bands)."""
import math

import numpy as np

__all__ = ["GOLDEN", "disk", "frames", "directions", "chunks"]

GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
RAYS_PER_CHUNK = 1 << 20  # rays cast at once: memory stays bounded whatever the vertex count


def disk(count):
    """`count` evenly spread points (x, y, z) on the cosine-weighted hemisphere about +z."""
    k = np.arange(count) + 0.5
    r, theta = np.sqrt(k / count), 2.0 * math.pi * GOLDEN * np.arange(count)
    x, y = r * np.cos(theta), r * np.sin(theta)
    return np.stack([x, y, np.sqrt(np.maximum(0.0, 1.0 - x * x - y * y))], -1)


def frames(normals):
    """Orthonormal tangents (t, b) for unit normals (N, 3) (Duff et al. 2017: no branch on a pole)."""
    x, y, z = normals.T
    sign = np.where(z >= 0, 1.0, -1.0)
    a = -1.0 / (sign + z)
    c = x * y * a
    t = np.stack([1.0 + sign * x * x * a, sign * c, -sign * x], -1)
    b = np.stack([c, sign + y * y * a, -y], -1)
    return t, b


def directions(normals, first, count):
    """World directions of the vertices' rays: (N, count, 3) for unit normals (N, 3), the first
    vertex being vertex number `first` of the bake (its turn about the normal)."""
    local = disk(count)
    angle = 2.0 * math.pi * ((first + np.arange(len(normals))) * GOLDEN % 1.0)
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    x, y = c * local[:, 0] - s * local[:, 1], s * local[:, 0] + c * local[:, 1]
    t, b = frames(normals)
    return x[..., None] * t[:, None] + y[..., None] * b[:, None] + local[:, 2, None] * normals[:, None]


def chunks(vertex_count, count):
    """Vertex ranges (start, stop) of at most RAYS_PER_CHUNK rays each."""
    step = max(1, RAYS_PER_CHUNK // count)
    return [(s, min(s + step, vertex_count)) for s in range(0, vertex_count, step)]
