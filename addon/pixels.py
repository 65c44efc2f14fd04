"""Radiance images as the core takes them: float32 (H, W, 3), finite and non-negative.

Bad pixels are repaired rather than fatal, and every repair is described in a note so the user
hears about it: NaN/Inf become 0 (black), negative values are clamped to 0.
"""
import numpy as np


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


def sanitize(pixels, name="image"):
    """Returns (float32 (H, W, 3) pixels safe to project, list of notes about repairs)."""
    rgb = as_rgb(pixels, name)
    notes = []
    bad = ~np.isfinite(rgb)
    if bad.any():
        rgb = np.where(bad, np.float32(0.0), rgb)
        notes.append(f"{name}: {int(bad.any(axis=2).sum())} pixels had NaN/Inf values; treated as black")
    negative = rgb < 0
    if negative.any():
        rgb = np.maximum(rgb, np.float32(0.0))
        notes.append(f"{name}: {int(negative.any(axis=2).sum())} pixels were negative; clamped to 0")
    if rgb.shape[0] * rgb.shape[1] == 1:
        notes.append(f"{name}: a 1x1 image is a constant world; only its mean is meaningful")
    return rgb, notes
