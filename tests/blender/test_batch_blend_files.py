""".blend inputs to the batch: every world converted and saved back safely (under bpy)."""
import hashlib
import json
import os
import random
import signal
import subprocess
import sys
import time

import bpy
import numpy as np

from basis_lighting.addon.core.basis import projection
from basis_lighting.addon.core.image import pixels
from tests.blender.scene import environment_world, extension_module, load_bundled, with_nodes
from tests.data import ROOT, read_exr
from tests.tolerances import FLOAT32_VALUE, SAME_SH

CONVERT = os.path.join(ROOT, "convert.py")


def two_world_blend(path):
    """A .blend holding a scene, two worlds with environment textures, one of a plain colour and
    a Sky Texture; returns the names the session gave them (Blender adds .001 when a name is taken)."""
    forest = environment_world(load_bundled("forest"), name="Forest")
    sunset = environment_world(load_bundled("sunset"), name="Sunset", strength=2.0)
    plain = with_nodes(bpy.data.worlds.new("Plain"))
    sky = with_nodes(bpy.data.worlds.new("Sky"))
    sky.node_tree.links.new(sky.node_tree.nodes.new("ShaderNodeTexSky").outputs[0],
                            sky.node_tree.nodes["Background"].inputs["Color"])
    sky.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.1
    scene = bpy.data.scenes.new("Batch Scene")
    scene.world = forest
    bpy.data.libraries.write(path, {scene, forest, sunset, plain, sky}, fake_user=True)
    names = scene.name, forest.name, sunset.name, plain.name, sky.name
    for world in (forest, sunset, plain, sky):
        bpy.data.worlds.remove(world)
    bpy.data.scenes.remove(scene)
    return names


def sha(path):
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


def expected_sh(hdris, name, strength):
    img, _ = pixels.sanitize(read_exr(hdris[name]))
    return projection.project_equirect(img, 3) * strength


def test_two_world_blend_is_converted_and_reopens_with_both(extension, hdris, tmp_path):
    path = str(tmp_path / "two.blend")
    scene, forest, sunset, plain, sky = two_world_blend(path)
    original = sha(path)
    result = subprocess.run([sys.executable, CONVERT, "--backup", "--out", str(tmp_path), path],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "4 world(s) stored and saved" in result.stdout
    assert sha(path + "1") == original  # the backup is the untouched original
    record = json.loads((tmp_path / "two.json").read_text())
    assert sorted(w["world"] for w in record["worlds"]) == sorted([forest, sunset, plain, sky])
    assert record["output_sha256"] == sha(path)
    sources = {w["world"]: w for w in record["worlds"]}
    assert [(sources[w]["image"], sources[w]["image_size"], sources[w]["layout"]) for w in (forest, sunset)] == [
        ("forest.exr", [1024, 512], "EQUIRECTANGULAR"), ("sunset.exr", [1024, 512], "EQUIRECTANGULAR")]
    assert sources[plain]["image"] is None and len(sources[plain]["colour"]) == 3
    assert sources[sky]["image"] is None and sources[sky]["rendered"]["engine"] == "CYCLES"
    bpy.ops.wm.open_mainfile(filepath=path)
    assert bpy.data.scenes[scene].world.name == forest  # the scene keeps its own world
    # The plain world (Blender's default grey) is a constant world: L sqrt(4 pi) in Y_00 alone.
    colour = np.array(bpy.data.worlds[plain].node_tree.nodes["Background"].inputs["Color"].default_value[:3])
    stored = np.reshape(bpy.data.worlds[plain]["basis_lighting"]["sh"], (9, 3))
    np.testing.assert_allclose(stored[0], np.sqrt(4 * np.pi) * colour, rtol=FLOAT32_VALUE)
    np.testing.assert_allclose(stored[1:], 0, atol=FLOAT32_VALUE)
    for name, world, strength in (("forest", forest, 1.0), ("sunset", sunset, 2.0)):
        stored = np.reshape(bpy.data.worlds[world]["basis_lighting"]["sh"], (9, 3))
        # The operator reads Blender's buffer, the test OpenImageIO: same float pixels; the
        # tolerance is float32 row sums (test_projection.py).
        np.testing.assert_allclose(stored, expected_sh(hdris, name, strength), **SAME_SH)
    # The sky was rendered by Cycles in the batch; rendering it again here gives the same pixels,
    # so the same coefficients up to float32 sums.
    light = extension_module("addon.blender.world").read_world(bpy.data.worlds[sky])
    stored = np.reshape(bpy.data.worlds[sky]["basis_lighting"]["sh"], (9, 3))
    np.testing.assert_allclose(stored, projection.project_equirect(light.pixels, 3) * light.strength, **SAME_SH)
    again = subprocess.run([sys.executable, CONVERT, "--skip-existing", "--out", str(tmp_path), path],
                           capture_output=True, text=True, timeout=300)
    assert "up to date, skipped" in again.stdout
    # Edited after its projection and saved (Auto Update off): the batch projects it again. The
    # strength is live, so the preview followed it without being stale, but the file changed.
    world = bpy.data.worlds[sunset]
    world.basis_lighting_auto_update = False
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 3.0
    auto_update = extension_module("addon.blender.auto_update")
    assert auto_update.stale(world) == []
    bpy.ops.wm.save_mainfile()
    third = subprocess.run([sys.executable, CONVERT, "--skip-existing", "--out", str(tmp_path), path],
                           capture_output=True, text=True, timeout=300)
    assert third.returncode == 0 and "skipped" not in third.stdout, third.stdout + third.stderr
    bpy.ops.wm.open_mainfile(filepath=path)
    world = bpy.data.worlds[sunset]
    assert auto_update.stale(world) == []
    np.testing.assert_allclose(np.reshape(world["basis_lighting"]["sh"], (9, 3)), expected_sh(hdris, "sunset", 3.0),
                               **SAME_SH)


def test_killing_a_conversion_leaves_no_partial_output(extension, tmp_path):
    path = str(tmp_path / "victim.blend")
    _, forest, sunset, _, _ = two_world_blend(path)
    original = sha(path)
    out = tmp_path / "out"
    rng = random.Random(5)
    for delay in [rng.uniform(0.5, 4.0) for _ in range(4)]:
        proc = subprocess.Popen([sys.executable, CONVERT, "--bands", "9", "--export", "all", "--out", str(out), path],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(delay)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        # The .blend is the original or the fully converted file, never a mix or a fragment.
        bpy.ops.wm.open_mainfile(filepath=path)
        groups = [bpy.data.worlds[w].get("basis_lighting") for w in (forest, sunset)]
        assert len(groups) == 2
        if sha(path) == original:
            assert all(g is None for g in groups)
        else:
            assert all(g is not None and len(g["sh"]) == 3 * 81 for g in groups)  # 9 bands
        for leftover in os.listdir(tmp_path) + (os.listdir(out) if out.exists() else []):
            assert leftover.startswith(".tmp-") or leftover in {"victim.blend", "out", "victim.json", "index.json"}, leftover
        if (out / "victim.json").exists():
            json.loads((out / "victim.json").read_text())  # complete, or it would not parse
    # The next run finishes the job and clears what killed runs left behind.
    done = subprocess.run([sys.executable, CONVERT, "--out", str(out), path], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    assert not [f for f in os.listdir(out) if f.startswith(".tmp-")]
