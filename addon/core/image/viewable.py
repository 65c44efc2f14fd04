"""Pictures people can read: a scene-linear map as the display bytes Blender's own view transform
gives it (its OpenColorIO config, applied by OpenImageIO), and a signed error as a diverging
colour map. Both are 8-bit sRGB RGB (H, W, 3), top row first, for PNGs and thumbnails.

The colour map runs blue - white - red: white at 0, and the colour at -t is the colour at +t with
red and blue swapped, so equal errors of either sign look equally strong. Each half darkens
monotonically towards its end (every channel moves one way), and errors beyond the range saturate.
"""
import math

import numpy as np

__all__ = ["VIEWS", "DISPLAY", "SCENE_LINEAR", "ViewError", "view", "diverging", "error_range", "range_text"]

VIEWS = ("AgX", "Standard")  # Blender's default view transform first
DISPLAY, SCENE_LINEAR = "sRGB", "scene_linear"  # the OCIO role: its colour space is named differently by line
# The saturated ends, as display sRGB: red (0.70, 0.09, 0.09) and, swapped, blue (0.09, 0.09, 0.70).
_END_KEPT, _END_LOST = 0.30, 0.91  # how much of white's own channel, and of the other two, the end removes


class ViewError(ValueError):
    """A view transform that cannot be applied (no OpenImageIO, no config, an unknown view)."""


def view(rgb, view="AgX", exposure=0.0, config=None):
    """Display bytes of scene-linear `rgb` under Blender's view transform `view` after `exposure`
    stops, from the OCIO config file `config` (Blender's colormanagement/config.ocio)."""
    from .image_io import oiio
    if oiio is None or config is None:
        raise ViewError(f"the view transform '{view}' needs OpenImageIO and Blender's colour config")
    scaled = np.ascontiguousarray(np.asarray(rgb, np.float32) * np.float32(2.0 ** exposure))
    out = oiio.ImageBufAlgo.ociodisplay(oiio.ImageBuf(scaled), DISPLAY, view, SCENE_LINEAR, colorconfig=config)
    if out.has_error:
        raise ViewError(f"view transform '{view}': {out.geterror()}")
    return _bytes(out.get_pixels(oiio.FLOAT)[..., :3])


def _bytes(display):
    return np.round(np.clip(np.nan_to_num(display), 0.0, 1.0) * 255.0).astype(np.uint8)


def diverging(error, limit):
    """Colour-mapped signed values (H, W) within +-limit (H, W, 3): blue below 0, red above."""
    t = np.clip(np.asarray(error, np.float64) / limit, -1.0, 1.0)
    a = np.abs(t)
    own, other = 1.0 - _END_KEPT * a, 1.0 - _END_LOST * a  # the sign's channel, and the other two
    red = np.where(t >= 0, own, other)
    blue = np.where(t >= 0, other, own)
    return _bytes(np.stack([red, other, blue], -1))


def error_range(values):
    """A round symmetric range (1, 2 or 5 times a power of ten) holding 99 % of the signed `values`:
    a sun's few extreme pixels saturate rather than wash out the rest."""
    top = max(float(np.percentile(np.abs(values), 99.0)), 1e-4)
    power = 10.0 ** math.floor(math.log10(top))
    return next(step * power for step in (1.0, 2.0, 5.0, 10.0) if step * power >= top * (1 - 1e-9))


def range_text(limit):
    """The range as the panel and the image's name say it: '±5 %'."""
    return f"\u00b1{100 * limit:g} %"
