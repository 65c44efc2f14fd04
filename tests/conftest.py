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


_status = {}


def pytest_sessionfinish(session, exitstatus):
    _status["exit"] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """Once pytest has reported, a process that imported bpy leaves at once with pytest's status:
    bpy's own C++ exit handlers crash after a glTF export on 4.2 (a plain script with one
    export_scene.gltf exits 139) and can deadlock on 4.5 (its delayed-file-close thread), which
    would fail or hang a suite whose every test passed (DESIGN.md)."""
    if "bpy" in sys.modules and "exit" in _status:
        sys.stdout.flush(), sys.stderr.flush()
        os._exit(_status["exit"])
