"""The README and docs/ as a newcomer uses them: every relative link leads somewhere, the README
fits on two screens, and every command in a fenced block of the quick starts runs as written."""
import glob
import os
import re
import shlex
import subprocess
import sys

import pytest

from tests.data import ROOT

PAGES = [os.path.join(ROOT, "README.md")] + sorted(glob.glob(os.path.join(ROOT, "docs", "*.md")))
LINK = re.compile(r"\]\(([^)\s]+)\)")
QUICK_STARTS = ("## Quick start: artists", "## Quick start: batch")
README_LINES = 200  # two screens


def _text(path):
    with open(path, encoding="utf-8") as f:
        return f.read()


@pytest.mark.parametrize("page", PAGES, ids=[os.path.relpath(p, ROOT) for p in PAGES])
def test_every_relative_link_resolves(page):
    targets = [t.split("#")[0] for t in LINK.findall(_text(page)) if not re.match(r"[a-z]+:", t)]
    missing = [t for t in targets if t and not os.path.exists(os.path.join(os.path.dirname(page), t))]
    assert not missing, f"{os.path.relpath(page, ROOT)} links to missing {missing}"


def test_the_readme_fits_on_two_screens_and_links_every_page():
    readme = _text(PAGES[0])
    assert len(readme.splitlines()) <= README_LINES
    linked = {os.path.basename(t.split("#")[0]) for t in LINK.findall(readme)}
    pages = {os.path.basename(p) for p in PAGES[1:]} - {"eevee.md", "shadows.md", "specular.md", "tradeoff.md"}  # bench tables
    assert pages <= linked, f"pages the README does not link: {sorted(pages - linked)}"


def quick_start_commands():
    """The shell commands in the fenced blocks of the README's quick starts."""
    readme, commands = _text(PAGES[0]), []
    for heading in QUICK_STARTS:
        section = readme.split(heading, 1)[1].split("\n## ", 1)[0]
        for block in re.findall(r"```sh\n(.*?)```", section, re.S):
            commands += [line for line in block.replace("\\\n", " ").splitlines() if line.strip()]
    return commands


def test_every_quick_start_command_runs(tmp_path):
    commands = quick_start_commands()
    assert commands, "the quick starts hold no commands"
    python = os.path.join(ROOT, ".venv", "5.3", "bin", "python")
    if not (os.path.exists(python) and os.path.samefile(python, sys.executable)):
        pytest.skip("the quick starts name Blender 5.3's venv; its suite runs them (the same code runs on every line)")
    for entry in os.listdir(ROOT):  # the checkout as the reader has it, with the outputs landing here
        if entry not in {"converted", ".git"}:
            os.symlink(os.path.join(ROOT, entry), tmp_path / entry)
    for command in commands:
        run = subprocess.run(shlex.split(command), cwd=tmp_path, capture_output=True, text=True, timeout=600)
        assert run.returncode == 0, f"{command}\n{run.stderr[-2000:]}"
    converted = sorted(os.listdir(tmp_path / "converted"))
    assert "forest.json" in converted and "forest.gltf" in converted and "forest.error.png" in converted
    assert len([f for f in converted if f.endswith(".json") and f != "index.json"]) == 8
