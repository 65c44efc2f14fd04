"""Environment images from and to files: OpenImageIO reads (linear float32 RGB, top row first),
OpenEXR writes.

EXR parts and layers are matched by channel name (R, G, B, or <layer>.R/G/B), so any channel
order works; the first part holding RGB (or grey) is used unless one is named. Integer formats
(8-bit PNG/JPEG, 16-bit TIFF) are taken as sRGB-encoded unless the file says it is linear.
"""
from dataclasses import dataclass, field
import functools
import json
import os
import struct
import tempfile
import zlib

import numpy as np

from .. import files
from . import pixels as px

__all__ = ["Image", "verify", "read", "write_exr", "png", "bytes_rgba8"]

# Only batch conversion and EXR export need these; the extension registers without them (a
# Blender build whose Python lacks them still previews and projects worlds).
try:
    import OpenImageIO as oiio
except ImportError:
    oiio = None
try:
    import OpenEXR
except ImportError:
    OpenEXR = None


def _need(module, name):
    if module is None:
        raise px.ImageError(f"the Python module {name} is not installed in this Python ({name} reads and "
                            f"writes image files here: pip install {name.lower()})")

_LINEAR = ("linear", "lin_", "scene_linear", "raw", "non-color", "acescg", "aces2065")


@dataclass
class Image:
    rgb: np.ndarray  # float32 (H, W, 3), linear, top row first
    part: str  # the EXR part / layer read ("" when the file has one)
    encoding: str  # "float", "half", "uint8 sRGB", ...
    notes: list = field(default_factory=list)


def _rgb_channels(names, layer):
    """Channel indices of R, G, B (or a lone grey channel) for a layer prefix, or None."""
    prefix = f"{layer}." if layer else ""
    lookup = {n[len(prefix):]: i for i, n in enumerate(names) if n.startswith(prefix) and "." not in n[len(prefix):]}
    for keys in (("R", "G", "B"), ("r", "g", "b"), ("Y",), ("y",)):
        if all(k in lookup for k in keys):
            return [lookup[k] for k in keys]
    return None


def _layers(spec):
    """(part/layer label, channel indices) of every readable layer in one subimage."""
    name = spec.getattribute("name") or ""
    names = list(spec.channelnames)
    prefixes = [""] + sorted({n.rsplit(".", 1)[0] for n in names if "." in n})
    for prefix in prefixes:
        channels = _rgb_channels(names, prefix)
        if channels is not None:
            yield ".".join(p for p in (name, prefix) if p), channels


def _choose(inp, path, wanted):
    """(subimage, spec, label, channels) of the requested or first RGB layer."""
    seen, found, subimage = [], [], 0
    while inp.seek_subimage(subimage, 0):
        spec = inp.spec()
        found += spec.channelnames
        for label, channels in _layers(spec):
            seen.append(label or f"part {subimage}")
            if wanted is None or wanted in (label, label.split(".")[-1], str(subimage)):
                return subimage, spec, label, channels
        subimage += 1
    if wanted is None:
        raise px.ImageError(f"no R, G, B (or grey Y) channels; it has {', '.join(found)}")
    raise px.ImageError(f"no part or layer named {wanted!r}; found: {', '.join(seen) or 'none'}")


def _encoding(spec):
    """(description, is integer, is sRGB-encoded)."""
    base = str(spec.format)
    if base in ("float", "half", "double"):
        return base, False, False
    space = (spec.getattribute("oiio:ColorSpace") or "").lower()
    linear = any(space.startswith(t) for t in _LINEAR)
    return f"{base} {'linear' if linear else 'sRGB'}", True, not linear


def _strips(inp, subimage, spec, channels, strip_bytes=64 << 20):
    """Reads the chosen channels into one float32 (H, W, 3 or 1) array: whole when small (the
    decoder's fastest path), else strip by strip so it never holds a second full-size copy."""
    lo, hi = min(channels), max(channels) + 1
    pick = [c - lo for c in channels]
    pick = slice(None) if pick == list(range(hi - lo)) else pick  # in order: no gather copy
    rows = max(32, strip_bytes // (spec.width * (hi - lo) * 4))
    if rows >= spec.height:
        data = inp.read_image(subimage, 0, lo, hi, oiio.FLOAT)
        _check(inp, data)
        return np.ascontiguousarray(np.asarray(data).reshape(spec.height, spec.width, hi - lo)[..., pick])
    out = np.empty((spec.height, spec.width, len(channels)), np.float32)
    for y in range(spec.y, spec.y + spec.height, rows):
        stop = min(y + rows, spec.y + spec.height)
        strip = inp.read_scanlines(subimage, 0, y, stop, 0, lo, hi, oiio.FLOAT)
        _check(inp, strip)
        out[y - spec.y : stop - spec.y] = np.asarray(strip).reshape(stop - y, spec.width, hi - lo)[..., pick]
    return out


def _error_text(geterror, default):
    """OpenImageIO's message; it can quote the file's own broken bytes, which are not UTF-8."""
    try:
        return geterror() or default
    except UnicodeDecodeError as err:
        return err.object.decode("utf-8", "replace") or default


def _check(inp, data):
    if data is None or inp.has_error:
        raise px.ImageError(f"truncated or corrupt ({_error_text(inp.geterror, 'read failed')})")


def _open(path):
    """An open oiio.ImageInput, or a px.ImageError naming why the file cannot be one."""
    _need(oiio, "OpenImageIO")
    if not os.path.isfile(path):
        raise px.ImageError("file not found")
    if os.path.getsize(path) == 0:
        raise px.ImageError("the file is empty (0 bytes)")
    inp = oiio.ImageInput.open(path)
    if inp is None:
        raise px.ImageError(f"not a readable image ({_error_text(oiio.geterror, 'unknown format')})")
    return inp


_decodes = set()  # (path, size, mtime) of files verify() decoded whole


@functools.cache
def _readers():
    """File name extensions OpenImageIO has a reader for ("exr", "hdr", ...)."""
    listing = oiio.get_string_attribute("extension_list")  # "openexr:exr,sxr,mxr;tiff:tif,tiff;..."
    return {ext for entry in listing.split(";") for ext in entry.partition(":")[2].split(",")}


def verify(path):
    """Decodes every pixel of the file's first image, strip by strip, and raises px.ImageError if
    it is truncated or corrupt. Blender 4.2's own loader hangs on some truncated EXRs, so a file
    is checked here before Blender touches it. Formats OpenImageIO cannot read are left to
    Blender, and without OpenImageIO nothing is checked."""
    if oiio is None or os.path.splitext(path)[1][1:].lower() not in _readers():
        return
    stat = os.stat(path) if os.path.isfile(path) else None
    key = stat and (path, stat.st_size, stat.st_mtime_ns)
    if key in _decodes:  # this version of the file was decoded whole before: not even opened
        return
    inp = _open(path)  # names a missing, empty or unreadable file
    try:
        spec = inp.spec()
        rows = max(32, (64 << 20) // (spec.width * spec.nchannels * 4))
        for y in range(spec.y, spec.y + spec.height, rows):
            _check(inp, inp.read_scanlines(0, 0, y, min(y + rows, spec.y + spec.height), 0, 0, spec.nchannels,
                                           oiio.FLOAT))
        _decodes.add(key)
    finally:
        inp.close()


def read(path, part=None):
    """The image at `path` as an Image; a px.ImageError names what is wrong with the file.
    NaN/Inf and negative pixels are repaired in place, with a note."""
    inp = _open(path)
    try:
        subimage, spec, label, channels = _choose(inp, path, part)
        rgb = _strips(inp, subimage, spec, channels)
    finally:
        inp.close()
    encoding, integer, srgb = _encoding(spec)
    name = os.path.basename(path)
    notes = [f"{name} is {encoding}: highlights clip at 1.0, so suns are far too dim"] if integer else []
    if srgb:
        rgb = px.srgb_to_linear(rgb)
    if len(channels) == 1:
        rgb = np.repeat(rgb, 3, axis=2)
    rgb, repairs = px.sanitize(rgb, name, in_place=True)
    return Image(rgb, label, encoding, notes + repairs)


def write_exr(path, rgb, metadata):
    """Writes float32 RGB (top row first) as a ZIP-compressed EXR, atomically, with `metadata`
    (a dict) as a JSON string attribute "basis_lighting" in its header."""
    _need(OpenEXR, "OpenEXR")
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage,
              "basis_lighting": json.dumps(metadata, sort_keys=True)}
    with files.replacing(path) as tmp, OpenEXR.File(header, {"RGB": np.ascontiguousarray(rgb, np.float32)}) as f:
        f.write(tmp)


def png(rgba):
    """An 8-bit RGBA image (H, W, 4) uint8, top row first, as PNG file bytes (zlib, no filter):
    glTF's EXT_lights_image_based images, written without an image library."""
    height, width, _ = rgba.shape
    pixels = np.ascontiguousarray(rgba, np.uint8).reshape(height, -1)
    rows = np.concatenate([np.zeros((height, 1), np.uint8), pixels], 1)  # filter type 0 before each row

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    header = struct.pack(">IIBBBBB", width, height, 8, 6, 0, 0, 0)  # 8 bits, RGBA, deflate, no interlace
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(rows.tobytes(), 9)) + \
        chunk(b"IEND", b"")


def bytes_rgba8(data, name):
    """The raw 8-bit RGBA (H, W, 4) uint8, top row first, of an image file's bytes (a PNG inside a
    glTF): no colour conversion, since RGBD's bytes are not sRGB; a px.ImageError names `name`."""
    _need(oiio, "OpenImageIO")
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "image")
        with open(path, "wb") as f:
            f.write(data)
        config = oiio.ImageSpec()
        config.attribute("oiio:UnassociatedAlpha", 1)  # RGBD's alpha is a scale: keep the stored bytes
        inp = oiio.ImageInput.open(path, config)
        if inp is None:
            raise px.ImageError(f"{name}: not a readable image ({_error_text(oiio.geterror, 'unknown format')})")
        try:
            spec = inp.spec()
            pixels = inp.read_image(0, 0, 0, spec.nchannels, oiio.UINT8)
            _check(inp, pixels)
        finally:
            inp.close()
    pixels = pixels.reshape(spec.height, spec.width, spec.nchannels)
    opaque = np.full(pixels.shape[:2] + (1,), 255, np.uint8)
    rgb = np.repeat(pixels[..., :1], 3, -1) if spec.nchannels < 3 else pixels[..., :3]
    return np.concatenate([rgb, pixels[..., -1:] if spec.nchannels in (2, 4) else opaque], -1)
