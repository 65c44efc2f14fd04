"""Environment image layouts: names, detection from the aspect ratio, and pixel grids.

Every layout maps into Blender's world axes (Z up):

    latlong     u = 0.5 - atan2(y, x) / 2pi, v = 0.5 + asin(z) / pi, as Cycles: the centre
                column looks along +X, the left quarter along +Y.
    mirrorball  Blender's: centre -Y, image right +X, image up +Z, rim +Y.
    angular     Debevec's light probe (x right, y up, z toward the viewer at the centre,
                theta = pi r), placed like the mirror ball: probe (x, y, z) = world (x, -z, y).
    hcross      4x3 cube-map cross, vcross 3x4: faces as in cubemap.py's table.
"""

from . import cubemap, sphere

__all__ = ["NAMES", "LAYOUTS", "LayoutError", "detect", "grid"]

NAMES = {"latlong": "EQUIRECTANGULAR", "mirrorball": "MIRROR_BALL", "angular": "ANGULAR",
         "hcross": "HORIZONTAL_CROSS", "vcross": "VERTICAL_CROSS"}
LAYOUTS = tuple(NAMES.values())
_ASPECTS = {(2, 1): "EQUIRECTANGULAR", (1, 1): "MIRROR_BALL", (4, 3): "HORIZONTAL_CROSS", (3, 4): "VERTICAL_CROSS"}


class LayoutError(ValueError):
    """An image whose shape does not fit the requested (or any) layout."""


def _label(layout):
    return next(name for name, value in NAMES.items() if value == layout)


def square_note(name):
    """What a square image read as a mirror ball only because it is square must say."""
    return (f"{name} is square, so it was read as a mirror ball; Debevec's light probes (*_probe.hdr) are "
            "angular maps: pass --layout angular for those")


def detect(width, height, requested=None):
    """The layout of a width x height image: `requested` (a NAMES key or value) checked against
    the shape, or the one its aspect ratio implies (square means mirror ball, Blender's)."""
    if requested is None:
        if width * height == 1:  # one pixel is a constant world in any layout: take the exact one
            return "EQUIRECTANGULAR"
        for (a, b), layout in _ASPECTS.items():
            if width * b == height * a:
                return layout
        raise LayoutError(f"cannot tell the layout of a {width}x{height} image from its aspect ratio "
                          "(2:1 latlong, 1:1 mirror ball, 4:3 or 3:4 cross); pass --layout")
    layout = NAMES.get(requested, requested)
    if layout not in LAYOUTS:
        raise LayoutError(f"unknown layout {requested!r}; expected one of {', '.join(NAMES)}")
    if layout in ("MIRROR_BALL", "ANGULAR") and width != height:
        raise LayoutError(f"layout {_label(layout)} needs a square image, got {width}x{height}")
    if layout in cubemap.CROSSES:
        across, down, _ = cubemap.CROSSES[layout]
        if width % across or height % down or width // across != height // down:
            raise LayoutError(f"layout {_label(layout)} needs width:height {across}:{down} in whole cells, "
                              f"got {width}x{height}")
    return layout


def grid(layout, height, width):
    """Unit world directions (H, W, 3) and solid angles (H, W) of every pixel (top row first)."""
    if layout == "EQUIRECTANGULAR":
        return sphere.equirect_grid(height, width)
    if layout == "MIRROR_BALL":
        return sphere.mirrorball_grid(height, width)
    if layout == "ANGULAR":
        return sphere.angular_grid(height, width)
    if layout in cubemap.CROSSES:
        return cubemap.cross_grid(layout, height, width)
    raise LayoutError(f"unsupported layout {layout!r}; expected one of {', '.join(LAYOUTS)}")
