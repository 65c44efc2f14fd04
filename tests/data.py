"""Test data and the package under test, shared by core and Blender tests; no bpy import."""
import glob
import hashlib
import importlib.machinery
import importlib.util
import os
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGE = "basis_lighting"


def extension_package():
    """The repository as the package `basis_lighting`, as Blender names the extension, without
    running its Blender entry point (__init__.py imports bpy): tests import the core as
    `basis_lighting.addon.core...`, with its relative imports exactly as installed."""
    if PACKAGE not in sys.modules:
        spec = importlib.machinery.ModuleSpec(PACKAGE, None, is_package=True)
        spec.submodule_search_locations = [ROOT]
        sys.modules[PACKAGE] = importlib.util.module_from_spec(spec)
    return sys.modules[PACKAGE]


def bundled_hdris():
    """{name: path} of the eight studio HDRIs in the bpy wheel (CC0, Poly Haven), found in its
    data folder on sys.path without importing bpy."""
    pattern = os.path.join("bpy", "*", "datafiles", "studiolights", "world")
    folders = [f for entry in sys.path for f in glob.glob(os.path.join(entry, pattern))]
    if not folders:
        pytest.fail("the bpy wheel is not installed: its bundled HDRIs are the test data")
    return {os.path.basename(p)[:-4]: p for p in sorted(glob.glob(os.path.join(folders[0], "*.exr")))}


def blender_ocio_config():
    """The bpy wheel's OpenColorIO config (its view transforms), found as bundled_hdris() finds them."""
    pattern = os.path.join("bpy", "*", "datafiles", "colormanagement", "config.ocio")
    found = [f for entry in sys.path for f in glob.glob(os.path.join(entry, pattern))]
    if not found:
        pytest.fail("the bpy wheel is not installed: its colour config gives the view transforms")
    return found[0]


def file_id(path):
    """The first 12 hex digits of a file's SHA-256."""
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()[:12]


def measured_on(path, table):
    """table[file_id(path)]: a number measured on Blender's bundled HDRIs holds for that very
    file, and the lines ship different ones (4.2's eight differ from those of 4.5 and later)."""
    key = file_id(path)
    if key not in table:
        pytest.fail(f"no expectation was measured on {os.path.basename(path)} (sha256 {key}...)")
    return table[key]


def read_exr(path):
    """(H, W, 3) float32 pixels of an EXR, top row first, read by OpenImageIO itself."""
    import OpenImageIO as oiio
    return np.asarray(oiio.ImageBuf(path).get_pixels(oiio.FLOAT))[..., :3].copy()


def write_image(path, pixels, fmt="float"):
    """Writes (H, W, C) pixels, top row first, with OpenImageIO, in the file type its name says;
    returns the path as a string."""
    import OpenImageIO as oiio
    path, pixels = str(path), np.ascontiguousarray(pixels)
    out = oiio.ImageOutput.create(path)
    assert out, oiio.geterror()
    out.open(path, oiio.ImageSpec(pixels.shape[1], pixels.shape[0], pixels.shape[2], fmt))
    out.write_image(pixels)
    out.close()
    return path
