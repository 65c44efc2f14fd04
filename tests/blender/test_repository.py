"""`make repo` builds a static extension repository with Blender's own tool, and a fresh Blender
(this line's bpy in a new process with an empty HOME) installs the extension from it, as an
artist's Blender does from a studio's server: add the repository by URL, sync, install, enable."""
import json
import os
import subprocess
import sys
import tempfile

import bpy

from tests.data import ROOT

LINE = "%d.%d" % bpy.app.version[:2]

# What an artist does in Preferences > Get Extensions, as a script: online access on (a file://
# repository needs none to sync, but 4.2's install button asks for it), the repository added by
# its URL, synced, and the extension installed and enabled from it.
ARTIST = """
import json, sys
import bpy
prefs = bpy.context.preferences
prefs.system.use_online_access = True
repo = prefs.extensions.repos.new(name="Studio", module="studio", remote_url=sys.argv[-1])
index = list(prefs.extensions.repos).index(repo)
synced = bpy.ops.extensions.repo_sync(repo_directory=repo.directory, repo_index=index)
installed = bpy.ops.extensions.package_install(repo_directory=repo.directory, repo_index=index,
                                               pkg_id="basis_lighting", enable_on_install=True)
print(json.dumps({"synced": sorted(synced), "installed": sorted(installed),
                  "enabled": "bl_ext.studio.basis_lighting" in prefs.addons,
                  "operator": hasattr(bpy.ops.basis_lighting, "project_world")}), flush=True)
import os
os._exit(0)  # what was asked is printed; bpy's own exit can hang or crash on some lines (tests/conftest.py)
"""


def test_a_fresh_blender_installs_the_extension_from_make_repo(tmp_path):
    repo = tmp_path / "repo"
    subprocess.run(["make", "-s", "repo", f"BLENDER={LINE}", f"REPO={repo}"], cwd=ROOT, check=True,
                   stdout=subprocess.DEVNULL)
    index = json.loads((repo / "index.json").read_text())
    platforms = sorted(p for entry in index["data"] for p in entry["platforms"])
    assert platforms == ["linux-x64", "macos-arm64", "macos-x64", "windows-x64"]
    assert all(os.path.isfile(repo / entry["archive_url"]) for entry in index["data"])
    assert (repo / "index.html").is_file()

    with tempfile.TemporaryDirectory() as home:  # a Blender that has never seen the extension
        run = subprocess.run([sys.executable, "-c", ARTIST, (repo / "index.json").as_uri()], capture_output=True,
                             text=True, timeout=300, env=dict(os.environ, HOME=home))
    assert run.returncode == 0, run.stderr[-3000:]
    got = json.loads(run.stdout.strip().splitlines()[-1])
    assert got == {"synced": ["FINISHED"], "installed": ["FINISHED"], "enabled": True, "operator": True}, got
