"""The suite's set-up: a fresh HOME for bpy, and the repository importable as `basis_lighting`.

tests/ has no __init__.py on purpose: pytest would otherwise walk up to the repository's own
__init__.py (the extension's Blender entry point, which imports bpy) and import it as a package."""
import os
import sys
import tempfile

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)  # `tests` is then a namespace package: tests.data, tests.blender.scene, ...

from tests.data import bundled_hdris, extension_package, read_exr  # noqa: E402

# bpy reads its user folders (extensions, config) from HOME when first imported: use a fresh one
# so tests install the extension as a user would, without touching the real user's Blender.
os.environ["HOME"] = tempfile.mkdtemp(prefix="basis-lighting-home-")
# Hypothesis' own files (.hypothesis/) go there too, not into the repository, which is the extension's zip.
os.environ.setdefault("HYPOTHESIS_STORAGE_DIRECTORY", os.path.join(os.environ["HOME"], ".hypothesis"))
extension_package()


@pytest.fixture(scope="session")
def hdris():
    return bundled_hdris()


@pytest.fixture(scope="session")
def forest(hdris):
    return read_exr(hdris["forest"])
