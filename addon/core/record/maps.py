"""Lat-long pictures of a stored model, rebuilt from its coefficients alone: the radiance the
basis "sees", its irradiance, and the irradiance error against a brute-force integral.

Maps are float32 (H, W, 3), top row first, in the world axes of the equirect convention.
"""
import numpy as np

from ..basis import haar, irradiance, sh
from ..image import cubemap, sphere, viewable
from ..image import pixels as px
from ..model import reference
from . import storage

__all__ = ["KINDS", "irradiance_at", "radiance", "irradiance_map", "truth", "error_map", "pictures", "for_display"]


def irradiance_at(group, normals):
    """Irradiance (N, 3) of a stored group (either method) at unit normals."""
    if group is not None and group.get("method") == "HAAR":
        n, index, rgb = storage.haar_terms(group)
        return haar.irradiance_of(index, rgb, n, normals)
    return irradiance.evaluate(storage.sh_coefficients(group), normals)


def _directions(height):
    dirs, _ = sphere.equirect_grid(height, 2 * height)
    return dirs


def radiance(group, height=64):
    """The model's radiance: the SH series, or the kept Haar terms' cube map, at pixel centres."""
    dirs = _directions(height)
    if group.get("method") == "HAAR":
        n, index, rgb = storage.haar_terms(group)
        face, row, col = cubemap.texel_of(dirs, n)
        out = haar.synthesise(index, rgb, n)[face, row, col]
    else:
        coeffs = storage.sh_coefficients(group)
        out = (sh.evaluate(dirs.reshape(-1, 3), sh.bands_of(len(coeffs))) @ coeffs).reshape(dirs.shape)
    return out.astype(np.float32)


def irradiance_map(group, height=64):
    """The model's irradiance E(n) with n the pixel's direction."""
    dirs = _directions(height)
    return irradiance_at(group, dirs.reshape(-1, 3)).reshape(dirs.shape).astype(np.float32)


def truth(rgb, layout, height=64, image_from_world=None, strength=1.0):
    """Brute-force irradiance of the source image at the map's pixel directions."""
    normals = _directions(height).reshape(-1, 3)
    _, e = reference.reference(px.sanitize(rgb)[0], layout, image_from_world, normals)
    return (strength * e).reshape(height, 2 * height, 3).astype(np.float32)


def error_map(model, reference):
    """Signed irradiance error relative to the true luminance (floored as metrics.errors does)."""
    y = reference @ px.LUMINANCE
    floor = np.maximum(y, 1e-3 * y.mean())[..., None]
    return ((model - reference) / floor).astype(np.float32)


KINDS = ("radiance", "irradiance", "error")


def pictures(group, rgb, layout, height=64, image_from_world=None, strength=1.0):
    """{kind: map} for KINDS; the error is against the source image `rgb` (as the world shows it:
    image_from_world and strength as for the projection)."""
    model = irradiance_map(group, height)
    return {"radiance": radiance(group, height), "irradiance": model,
            "error": error_map(model, truth(rgb, layout, height, image_from_world, strength))}


def for_display(made, view="AgX", exposure=0.0, config=None):
    """({kind: (H, W, 3) uint8}, the error's range or None) of pictures(): radiance and irradiance
    as `view` shows them after `exposure` stops (viewable.view, Blender's OCIO `config`), the
    error's luminance (the signed relative error of brightness) through the diverging colour map."""
    out, limit = {}, None
    for kind, rgb in made.items():
        if kind == "error":
            signed = rgb @ px.LUMINANCE
            limit = viewable.error_range(signed)
            out[kind] = viewable.diverging(signed, limit)
        else:
            out[kind] = viewable.view(rgb, view, exposure, config)
    return out, limit
