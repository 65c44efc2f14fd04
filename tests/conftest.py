import hashlib
import os
import sys
import tempfile

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)
# bpy reads its user folders (extensions, config) from HOME when first imported: use a fresh one
# so tests install the extension as a user would, without touching the real user's Blender.
os.environ["HOME"] = tempfile.mkdtemp(prefix="basis-lighting-home-")


def bundled_hdris():
    """The eight studio HDRIs shipped inside the bpy wheel (CC0, Poly Haven)."""
    import bpy  # only its data files; no scene is touched
    folder = bpy.utils.system_resource("DATAFILES", path="studiolights/world")
    return {n[:-4]: os.path.join(folder, n) for n in sorted(os.listdir(folder)) if n.endswith(".exr")}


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
    import OpenImageIO as oiio
    return np.asarray(oiio.ImageBuf(path).get_pixels(oiio.FLOAT))[..., :3].copy()


@pytest.fixture(scope="session")
def hdris():
    return bundled_hdris()


@pytest.fixture(scope="session")
def forest(hdris):
    return read_exr(hdris["forest"])


@pytest.fixture(scope="session")
def extension(tmp_path_factory):
    """Builds the zip with Blender's extension tool, then installs and enables it."""
    import blender_scene
    yield blender_scene.install_extension(str(tmp_path_factory.mktemp("build")))
    # Blender 4.2 and 4.5 crash or hang on exit while Python classes or handlers are registered.
    blender_scene.disable_extension()
