import os
import tempfile

import pytest

from tests.data import bundled_hdris, read_exr

# bpy reads its user folders (extensions, config) from HOME when first imported: use a fresh one
# so tests install the extension as a user would, without touching the real user's Blender.
os.environ["HOME"] = tempfile.mkdtemp(prefix="basis-lighting-home-")


@pytest.fixture(scope="session")
def hdris():
    return bundled_hdris()


@pytest.fixture(scope="session")
def forest(hdris):
    return read_exr(hdris["forest"])
