"""Radiance images as the core takes them: float32 (H, W, 3), finite and non-negative.

Bad pixels are repaired rather than fatal, and every repair is described in a note so the user
hears about it: NaN/Inf become 0 (black), negative values are clamped to 0. A clamp that changes
less than MINOR of the image's energy (the compression noise of most real HDRIs) is a Minor
note: worth an Info line, not a Warning.
"""
import numpy as np

__all__ = ["LUMINANCE", "MINOR", "ImageError", "Minor", "srgb_to_linear", "as_rgb", "sanitize"]

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])  # Rec. 709 weights of linear RGB
MINOR = 1e-3  # of the image's energy (sum of its values): a smaller repair is a Minor note


class Minor(str):
    """A note about a repair too small to change the lighting."""


class ImageError(ValueError):
    """An image that cannot be used as lighting; the message names the problem."""


def srgb_to_linear(v):
    v = np.asarray(v, dtype=np.float32)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4).astype(np.float32)


def as_rgb(pixels, name="image"):
    """(H, W, C) or (H, W) array -> float32 (H, W, 3) view or copy; alpha and extras dropped."""
    a = np.asarray(pixels)
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3 or a.shape[0] < 1 or a.shape[1] < 1 or a.shape[2] < 1:
        raise ImageError(f"{name}: expected an (height, width, channels) image, got shape {a.shape}")
    if not np.issubdtype(a.dtype, np.floating):
        raise ImageError(f"{name}: expected linear float pixels, got {a.dtype}")
    if a.shape[2] < 3:  # grey (or grey + alpha): the first channel lights all three
        a = np.repeat(a[..., :1], 3, axis=2)
    return a[..., :3].astype(np.float32, copy=False)


def _pixels_with(mask):
    """Pixels with any channel set in a (h, W, 3) mask (ORs of planes: any(axis=2) is slow)."""
    return int(np.count_nonzero(mask[..., 0] | mask[..., 1] | mask[..., 2]))


def sanitize(pixels, name="image", in_place=False):
    """Returns (float32 (H, W, 3) pixels safe to project, list of notes about repairs).

    Rows are checked in chunks and the image is copied only if something needs repair (never
    with in_place, where the caller's array is repaired), so a clean 16k image costs no copy.
    """
    rgb = as_rgb(pixels, name)
    owned = in_place or not np.may_share_memory(rgb, pixels)
    nonfinite = negative = 0
    removed = 0.0  # the sum of the negative values clamped
    step = max(1, (4 << 20) // (rgb.shape[1] * 3))
    for start in range(0, rgb.shape[0], step):
        block = rgb[start : start + step]
        bad, below = ~np.isfinite(block), block < 0
        if not (np.count_nonzero(bad) or np.count_nonzero(below)):  # counting beats any() on bools
            continue
        if not owned:  # rows before this one were clean: one copy, then repair in it
            rgb, owned = rgb.copy(), True
            block = rgb[start : start + step]
        nonfinite += _pixels_with(bad)
        negative += _pixels_with(below)
        block[bad] = 0.0
        removed -= float(block[below].sum(dtype=np.float64))
        np.maximum(block, 0.0, out=block)
    notes = []
    if nonfinite:
        notes.append(f"{name}: {nonfinite} pixels had NaN/Inf values; treated as black")
    if negative:
        share = removed / max(removed + float(rgb.sum(dtype=np.float64)), 1e-30)
        note = f"{name}: {negative} pixels were negative; clamped to 0 ({100 * share:.2g} % of the energy)"
        notes.append(Minor(note) if share < MINOR else note)
    if rgb.shape[0] * rgb.shape[1] == 1:
        notes.append(f"{name}: a 1x1 image is a constant world; only its mean is meaningful")
    return rgb, notes
