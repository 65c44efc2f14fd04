"""What the suite runs on which Blender line. CI runs the suite on every tested line, two at a
time, and each heavy test (a render, bake or animation of 15 s or more, which the same code runs
on every line, each line's own calls being covered by the lighter tests beside it) on one line
alone: `heavy` spreads them over the lines by a hash of the test's id (conftest.py), `heavy_on`
names the lines of the heaviest, so that no line's run is much longer than another's.
BASIS_LIGHTING_EVERY_TEST=1 runs them everywhere, as each issue's closing run does."""
import glob
import os
import zlib

import bpy
import pytest

HERE = tuple(bpy.app.version[:2])
CURRENT = HERE >= (5, 3)
EVERY_TEST = os.environ.get("BASIS_LIGHTING_EVERY_TEST") == "1"
# The tested lines, as the Makefile finds them: one requirements file each.
LINES = sorted(tuple(int(v) for v in os.path.basename(path)[:-4].split("."))
               for path in glob.glob(os.path.join(os.path.dirname(__file__), "..", "..", "requirements", "[0-9]*.txt")))
heavy = pytest.mark.heavy


def _skip_unless(lines):
    names = " and ".join(f"{major}.{minor}" for major, minor in sorted(lines))
    return pytest.mark.skipif(not (HERE in lines or EVERY_TEST),
                              reason=f"Blender {names}'s (BASIS_LIGHTING_EVERY_TEST=1 runs it here)")


def heavy_on(*lines):
    """A heavy test CI runs on these lines, each (major, minor), alone."""
    return _skip_unless({tuple(line) for line in lines})


def spread(item):
    """A heavy test's skip mark where its line, picked by a stable hash of its id, is not this one."""
    return _skip_unless({LINES[zlib.crc32(item.nodeid.encode()) % len(LINES)]})
