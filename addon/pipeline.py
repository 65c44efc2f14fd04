"""One projection job, bpy-free: radiance image in, stored SH model and its error estimate out."""
from dataclasses import dataclass, field
import math
import time

import numpy as np

from . import cubemap, haar, irradiance, layouts, metrics, pixels as px, progress as pg, projection, rotation, sphere, storage, window

ESTIMATE_PIXELS = 1 << 14  # the image is coarsened to about this many pixels for the estimate
ESTIMATE_NORMALS = 512


@dataclass
class SHResult:
    coeffs: np.ndarray  # (n*n, 3) radiance coefficients in world axes, strength applied
    bands: int
    window: str
    window_weights: np.ndarray
    errors: dict
    timings: dict
    notes: list = field(default_factory=list)


# Added to each pixel's luminance when weighting directions, so a black block still gets its
# geometric mean direction.
_TINY = 1e-12


def coarsen(directions, values, weights, factor):
    """Merges factor x factor pixel blocks: solid angles add, radiance averages, and the
    direction is the energy-weighted mean (luminance x solid angle), so a sun stays where it
    is instead of moving to its block's centre."""
    if factor <= 1:
        return directions, values, weights
    h, w = weights.shape
    ph, pw = -h % factor, -w % factor  # pad with zero-weight pixels to whole blocks
    pad = lambda a: np.pad(a, [(0, ph), (0, pw)] + [(0, 0)] * (a.ndim - 2))
    d, v, wt = pad(directions), pad(values), pad(weights)
    shape = ((h + ph) // factor, factor, (w + pw) // factor, factor)
    block_sum = lambda a: a.reshape(shape + a.shape[2:]).sum(axis=(1, 3))
    total = block_sum(wt)
    mean_v = block_sum(v * wt[..., None]) / np.where(total > 0, total, 1.0)[..., None]
    d = block_sum(d * ((v @ metrics.LUMINANCE + _TINY) * wt)[..., None])
    d /= np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-30)
    return d, mean_v, total


def coarse(rgb, layout, budget=ESTIMATE_PIXELS, progress=None):
    """(directions, radiance, solid angles) of the image merged into about `budget` pixels."""
    height, width = rgb.shape[:2]
    factor = math.ceil(math.sqrt(height * width / budget))
    if layout != "EQUIRECTANGULAR":
        dirs, weights = layouts.grid(layout, height, width)
        return coarsen(dirs, rgb, weights, factor)
    return _coarse_equirect(rgb, factor, progress)


def _coarse_equirect(rgb, factor, progress=None):
    """coarsen() for an equirect image without its full-size direction grid: a pixel's solid
    angle depends on its row only and its direction is separable in rows and columns, so
    blocks sum columns in float32, then weighted rows. Rows go in chunks of whole blocks:
    memory stays bounded at any image size."""
    height, width = rgb.shape[:2]
    z, band = sphere.equirect_rows(height)
    phi = sphere.equirect_phi(width)
    cols = np.arange(0, width, factor)
    count = np.diff(np.append(cols, width))  # columns per block (the last may be short)
    cos, sin = np.cos(phi).astype(np.float32), np.sin(phi).astype(np.float32)
    luminance = metrics.LUMINANCE.astype(np.float32)
    parts, step = [], factor * max(1, (1 << 21) // (factor * width))
    for start in range(0, height, step):
        rows = np.arange(start, min(start + step, height))
        w = band[rows] * (2.0 * math.pi / width)
        heads = np.arange(0, len(rows), factor)
        energy = np.add.reduceat(np.add.reduceat(rgb[rows], cols, axis=1) * w[:, None, None], heads, axis=0)
        row_w = np.add.reduceat(w, heads)
        weights = row_w[:, None] * count[None, :]
        y = rgb[rows] @ luminance + np.float32(_TINY)  # energy weights for the direction
        row_sum = lambda a, k: np.add.reduceat(np.add.reduceat(a, cols, axis=1) * k[:, None], heads, axis=0)
        ws = w * np.sqrt(1.0 - z[rows] ** 2)
        d = np.stack([row_sum(y * cos, ws), row_sum(y * sin, ws), row_sum(y, w * z[rows])], -1)
        parts.append((d / np.linalg.norm(d, axis=-1, keepdims=True), energy / weights[..., None], weights))
        pg.report(progress, (start + step) / height)
    return tuple(np.concatenate(p) for p in zip(*parts))


def reference(rgb, layout, image_from_world=None, normals=None, budget=ESTIMATE_PIXELS, progress=None):
    """(normals, brute-force irradiance there) of the coarsened image, in world axes when
    image_from_world is given: the truth every error estimate is measured against. The normals
    default to ESTIMATE_NORMALS equal-area ones."""
    dirs, values, weights = coarse(rgb, layout, budget, pg.span(progress, 0.0, 0.5))
    if image_from_world is not None:
        dirs = dirs @ np.asarray(image_from_world)
    normals = sphere.fibonacci(ESTIMATE_NORMALS) if normals is None else normals
    return normals, irradiance.brute_force(dirs, values, weights, normals, progress=pg.span(progress, 0.5, 1.0))


def estimate_errors(rgb, layout, model, image_from_world=None, progress=None):
    """Irradiance error of model(normals) -> E against reference()."""
    normals, truth = reference(rgb, layout, image_from_world, progress=progress)
    return metrics.errors(model(normals), truth)


def project_sh(pixels, layout="EQUIRECTANGULAR", bands=3, window_kind="NONE", strength=1.0,
               image_from_world=None, name="image", progress=None):
    """Projects a radiance image to an SH model of `bands` bands.

    image_from_world: the 3x3 matrix M with image direction = M @ world direction (the Mapping
    node's rotation); the coefficients are rotated exactly instead of resampling the image.
    """
    if not 1 <= bands <= 128:
        raise ValueError(f"bands must be between 1 and 128, got {bands}")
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


def world_cube(rgb, layout, face_size, image_from_world=None, progress=None):
    """Cube map (6, N, N, 3) in world axes of an image in any layout (energy-exact resampling)."""
    if layout == "EQUIRECTANGULAR":
        return cubemap.from_equirect(rgb, face_size, image_from_world, progress=progress)
    dirs, weights = layouts.grid(layout, *rgb.shape[:2])
    if image_from_world is not None:
        dirs = dirs @ np.asarray(image_from_world)
    return cubemap.from_grid(rgb, dirs, weights, face_size)


HAAR_DEFAULT_TERMS = 128  # irradiance rule: 0.2-0.8 % RMS on all eight bundled HDRIs (tests/test_haar.py)


@dataclass
class HaarResult:
    index: np.ndarray  # (k,) kept coefficient indices, face * N^2 + row * N + column
    rgb: np.ndarray  # (k, 3) their values, world axes, strength applied
    face_size: int
    rule: str
    errors: dict
    timings: dict
    notes: list = field(default_factory=list)


def project_haar(pixels, layout="EQUIRECTANGULAR", terms=HAAR_DEFAULT_TERMS, face_size=64,
                 rule="IRRADIANCE", strength=1.0, image_from_world=None, name="image", progress=None):
    """Resamples the image into a world-axis cube map and keeps its `terms` most important Haar
    terms. Haar does not rotate exactly, so the Mapping rotation is applied while resampling."""
    cubemap.check_face_size(face_size)
    if not 16 <= face_size <= 256:
        raise ValueError(f"face_size must be between 16 and 256, got {face_size}")
    if terms < 1:
        raise ValueError(f"terms must be at least 1, got {terms}")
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


def project_model(params, pixels, layout="EQUIRECTANGULAR", strength=1.0, image_from_world=None, name="image",
                  progress=None):
    """(result, stored group, model_choice.Choice or None) for the operator's parameters: method,
    bands, window, terms, face_size, rule, auto, tolerance (missing ones take the defaults)."""
    from . import model_choice  # it builds on this module
    p = dict(DEFAULTS, **params)
    face_size = int(p["face_size"])
    if p["auto"] or p["method"] == "AUTO":
        choice = model_choice.choose(pixels, layout, p["method"], p["tolerance"], strength, image_from_world,
                                     name, face_size=face_size, rule=p["rule"], progress=progress)
        make = storage.haar_group if choice.chosen.method == "HAAR" else storage.sh_group
        return choice.result, make(choice.result, source=name), choice
    if p["method"] == "HAAR":
        result = project_haar(pixels, layout, p["terms"], face_size, p["rule"], strength, image_from_world, name,
                              progress)
        return result, storage.haar_group(result, source=name), None
    if p["method"] != "SH":
        raise ValueError(f"unknown method {p['method']!r}; expected SH, HAAR or AUTO")
    result = project_sh(pixels, layout, p["bands"], p["window"], strength, image_from_world, name, progress)
    return result, storage.sh_group(result, source=name), None


DEFAULTS = {"method": "SH", "bands": 3, "window": "NONE", "terms": HAAR_DEFAULT_TERMS, "face_size": 64,
            "rule": "IRRADIANCE", "auto": False, "tolerance": 0.01}


def stored_irradiance(group, normals):
    """Irradiance (N, 3) of a stored property group (either method) at unit normals."""
    if group is not None and group.get("method") == "HAAR":
        n, index, rgb = storage.haar_terms(group)
        return haar.irradiance_of(index, rgb, n, normals)
    return irradiance.evaluate(storage.sh_coefficients(group), normals)
