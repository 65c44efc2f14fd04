"""The dense truth a shadowed model is measured against at the baked vertices: the world as a few
thousand texel lights (reference.coarse: each block's energy at its energy-weighted direction, so
a sun stays a sun), each cast as a shadow ray from every vertex that faces it,

    B_v = sum over lights t of Phi_t V_v(d_t) max(0, n_v . d_t) / pi,

with no basis in between. Shadows from a sun are as sharp as its block (about 4.5 degrees at
2048 lights); an unoccluded vertex gets the brute-force irradiance / pi."""
import math

import numpy as np

from ..model import reference
from . import rays

__all__ = ["LIGHTS", "lights", "shadowed"]

LIGHTS = 2048


def lights(pixels, layout, image_from_world=None, strength=1.0, budget=LIGHTS):
    """(world directions (K, 3), power Phi = radiance x solid angle x strength (K, 3)) of the image
    merged into about `budget` lights; lights without energy are dropped."""
    dirs, values, weights = reference.coarse(pixels, layout, budget)
    dirs, power = dirs.reshape(-1, 3), (values[..., :3] * weights[..., None]).reshape(-1, 3) * strength
    if image_from_world is not None:
        dirs = dirs @ np.asarray(image_from_world)
    keep = power.max(axis=1) > 0
    return dirs[keep], power[keep]


def shadowed(points, normals, occluded, dirs, power, offset=1e-4):
    """B (N, 3) at vertices (points, unit normals) with `occluded(origins, directions)` as the bake's.
    Generator: yields the fraction done after each chunk of rays, returns B."""
    points, normals = np.asarray(points, np.float64), np.asarray(normals, np.float64)
    out = np.zeros((len(points), 3))
    spans = rays.chunks(len(points), max(1, len(dirs) // 2))  # about half the lights face a vertex
    for done, (s, e) in enumerate(spans, 1):
        cos = normals[s:e] @ dirs.T
        v, t = np.nonzero(cos > 0)
        hit = np.asarray(occluded(points[s:e][v] + offset * normals[s:e][v], dirs[t]))
        seen = np.zeros_like(cos)
        seen[v, t] = np.where(hit, 0.0, cos[v, t])
        out[s:e] = seen @ power / math.pi
        yield done / len(spans)
    return out
