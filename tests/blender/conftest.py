import pytest


@pytest.fixture(scope="session")
def extension(tmp_path_factory):
    """Builds the zip with Blender's extension tool, then installs and enables it."""
    from tests.blender import scene
    yield scene.install_extension(str(tmp_path_factory.mktemp("build")))
    # Blender 4.2 and 4.5 crash or hang on exit while Python classes or handlers are registered.
    scene.disable_extension()


def pytest_collection_modifyitems(items):
    from tests.blender import lines
    for item in items:
        if item.get_closest_marker("heavy"):
            item.add_marker(lines.spread(item))
