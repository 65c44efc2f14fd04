"""What the suite runs on which Blender line. CI runs every test on the current release; on the
other lines it skips the heavy ones (a render, bake or animation of 20 s or more, which the same
code runs on every line, each line's own calls being covered by the lighter tests beside it).
BASIS_LIGHTING_EVERY_TEST=1 runs them everywhere, as each issue's closing run does."""
import os

import bpy
import pytest

CURRENT = bpy.app.version >= (5, 3, 0)
EVERY_TEST = CURRENT or os.environ.get("BASIS_LIGHTING_EVERY_TEST") == "1"
heavy = pytest.mark.skipif(not EVERY_TEST, reason="the current release's (BASIS_LIGHTING_EVERY_TEST=1 runs it here)")
