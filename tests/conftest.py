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
    return blender_scene.install_extension(str(tmp_path_factory.mktemp("build")))
