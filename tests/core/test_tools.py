"""The build's own scripts: each Blender line's Python is found as on a user's machine, and a
missing one stops the build with a message that says what to do (no Blender needed)."""
import os
import subprocess
import sys

from tests.data import ROOT


def run_tool(*args, env=None):
    return subprocess.run([os.path.join(ROOT, "tools", args[0]), *args[1:]], cwd=ROOT, capture_output=True,
                          text=True, timeout=60, env=env)


def test_find_python_finds_this_interpreter_version():
    want = "%d.%d" % sys.version_info[:2]
    result = run_tool("find-python", want)
    assert result.returncode == 0, result.stderr
    version = subprocess.run([result.stdout.strip(), "-c", "import sys; print('%d.%d' % sys.version_info[:2])"],
                             capture_output=True, text=True).stdout.strip()
    assert version == want


def test_a_missing_python_is_named_with_the_way_out():
    result = run_tool("find-python", "3.99", env=dict(os.environ, PYENV_ROOT="/nonexistent"))
    assert result.returncode == 1 and result.stdout == ""
    assert "Python 3.99 was not found" in result.stderr and "PYTHON=/path/to/python3.99" in result.stderr


def test_an_unknown_blender_line_names_the_tested_ones(tmp_path):
    result = run_tool("make-venv", "6.0", str(tmp_path / "venv"))
    assert result.returncode == 1
    assert "unknown Blender line '6.0'; the tested lines are: 4.2 4.5 5.0 5.3" in result.stderr
    assert not (tmp_path / "venv").exists()
