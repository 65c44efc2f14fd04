"""What the suite runs on which Blender line. CI runs every test on the current release; on the
other lines it skips the heavy ones (a render, bake or animation of 20 s or more, which the same
code runs on every line, each line's own calls being covered by the lighter tests beside it).
BASIS_LIGHTING_EVERY_TEST=1 runs them everywhere, as each issue's closing run does. A few run
on one or two older lines instead (heavy_on), where the current release's run would be the longest."""
import os

import bpy
import pytest

CURRENT = bpy.app.version >= (5, 3, 0)
EVERY_TEST = CURRENT or os.environ.get("BASIS_LIGHTING_EVERY_TEST") == "1"
heavy = pytest.mark.skipif(not EVERY_TEST, reason="the current release's (BASIS_LIGHTING_EVERY_TEST=1 runs it here)")


def heavy_on(*lines):
    """A heavy test CI runs on these older lines, each (major, minor), instead of the current release:
    it spreads the heavy tests' time over the lines' runs and shows the claim on those lines too."""
    here = tuple(bpy.app.version[:2]) in {tuple(line) for line in lines}
    names = " and ".join(f"{major}.{minor}" for major, minor in lines)
    return pytest.mark.skipif(not (here or os.environ.get("BASIS_LIGHTING_EVERY_TEST") == "1"),
                              reason=f"Blender {names}'s (BASIS_LIGHTING_EVERY_TEST=1 runs it here)")
