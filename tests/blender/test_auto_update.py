"""The stored model follows its world (Auto Update), or says what changed since (under bpy).

Background mode runs no timers: the tests drive Auto Update's timer function (tick) and its
flush() themselves, with the depsgraph handler fired by view_layer.update() as in the UI.
"""
import math
import time

import bpy
import numpy as np
import pytest

from basis_lighting.addon.core.basis import irradiance
from tests.blender.scene import (coefficients, environment_world, extension_module, load_bundled, preview_scene,
                                 render, unit, with_nodes)
from tests.data import write_image
from tests.tolerances import EEVEE_MEDIAN, FLOAT32_VALUE, SAME_SH


def auto_update():
    return extension_module("addon.blender.auto_update")


def status(world):
    return extension_module("ui.status").status_lines(world)


def fresh(world):
    """The coefficients a new projection of the world gives now, leaving the stored ones as they were."""
    before = world["basis_lighting"].to_dict()
    assert bpy.ops.basis_lighting.project_world(bands=3) == {"FINISHED"}
    c = coefficients(world)
    world["basis_lighting"] = before
    return c


def mapped(world):
    tree = world.node_tree
    coords, mapping = tree.nodes.new("ShaderNodeTexCoord"), tree.nodes.new("ShaderNodeMapping")
    env = next(n for n in tree.nodes if n.type == "TEX_ENVIRONMENT")
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(90))
    tree.links.new(coords.outputs["Generated"], mapping.inputs["Vector"])
    tree.links.new(mapping.outputs["Vector"], env.inputs["Vector"])


def env_of(world):
    return next(n for n in world.node_tree.nodes if n.type == "TEX_ENVIRONMENT")


def graded(world):
    tree = world.node_tree
    gamma = tree.nodes.new("ShaderNodeGamma")
    tree.links.new(env_of(world).outputs["Color"], gamma.inputs["Color"])
    tree.links.new(gamma.outputs[0], tree.nodes["Background"].inputs["Color"])


def strength(world):
    return world.node_tree.nodes["Background"].inputs["Strength"]


def swap(world):
    """Another image behind the Environment Texture: sunset, or forest when it shows sunset."""
    env = env_of(world)
    env.image = load_bundled("forest" if env.image.name.startswith("sunset") else "sunset")


EDITS = {  # what the artist does -> the aspects the stored model says changed
    "strength to zero": (lambda w: setattr(strength(w), "default_value", 0.0), ["strength"]),
    "image swapped": (swap, ["image"]),
    "mapping added": (mapped, ["mapping", "nodes"]),
    "projection": (lambda w: setattr(env_of(w), "projection", "MIRROR_BALL"), ["projection"]),
    "colour space": (lambda w: setattr(env_of(w).image.colorspace_settings, "name", "Non-Color"), ["colour space"]),
    "rewired": (graded, ["nodes"]),
}


@pytest.fixture
def projected(extension):
    """A projected world on its own copy of forest.exr (edits change its colour space), removed
    afterwards: load_bundled() may otherwise hand the copy to later tests."""
    image = load_bundled("forest").copy()
    world, image_name = environment_world(image, name="Followed"), image.name
    assert bpy.ops.basis_lighting.project_world(bands=3) == {"FINISHED"}
    assert auto_update().stale(world) == []
    yield world
    for data, item in ((bpy.data.worlds, "Followed"), (bpy.data.images, image_name)):
        for found in [d for d in data if d.name.startswith(item)]:
            data.remove(found)


@pytest.mark.parametrize("edit", list(EDITS))
def test_each_edit_is_named_and_followed(projected, edit):
    world = projected
    change, aspects = EDITS[edit]
    setattr(world, auto_update().PROPERTY, False)
    before = coefficients(world)
    change(world)
    bpy.context.view_layer.update()
    # Off: the model stays, and the panel and the stored digests say what changed.
    auto_update().flush()
    np.testing.assert_array_equal(coefficients(world), before)
    assert auto_update().stale(world) == aspects
    assert status(world)[-2:] == [f"Stale: the {', '.join(aspects)} changed since the projection",
                                  "Auto Update is off: Update projects it again"]
    # The Update button: the same model again, from the world as it is now.
    again = extension_module("addon.blender.settings").again(world["basis_lighting"].to_dict())
    assert bpy.ops.basis_lighting.project_world(**again) == {"FINISHED"}
    assert auto_update().stale(world) == []
    env_of(world).projection = "MIRROR_BALL" if env_of(world).projection == "EQUIRECTANGULAR" else "EQUIRECTANGULAR"
    assert auto_update().stale(world) == ["projection"]  # stale again
    # On: one update later the model is what a new projection gives, and nothing is stale.
    setattr(world, auto_update().PROPERTY, True)
    auto_update().flush()
    assert auto_update().stale(world) == []
    assert not status(world)[-1].startswith("Auto Update")
    np.testing.assert_allclose(coefficients(world), fresh(world), **SAME_SH)


def test_auto_update_keeps_a_haar_model_haar(projected):
    world = projected
    assert bpy.ops.basis_lighting.project_world(method="HAAR", terms=64, face_size="32", rule="AREA") == {"FINISHED"}
    swap(world)
    auto_update().flush()
    group = world["basis_lighting"].to_dict()
    assert (group["method"], len(group["haar_index"]), group["face_size"], group["rule"]) == ("HAAR", 64, 32, "AREA")
    assert auto_update().stale(world) == []


def test_a_reloaded_file_is_an_image_change(extension, tmp_path):
    path = str(tmp_path / "sky.exr")
    write_image(path, np.full((32, 64, 3), 0.5, np.float32))
    world = environment_world(bpy.data.images.load(path), name="Reloaded")
    assert bpy.ops.basis_lighting.project_world(bands=3) == {"FINISHED"}
    write_image(path, np.full((32, 64, 3), 2.0, np.float32))
    env_of(world).image.reload()
    bpy.context.view_layer.update()
    assert auto_update().stale(world) == ["image"]
    auto_update().flush()
    assert auto_update().stale(world) == []
    np.testing.assert_allclose(coefficients(world)[0], 2.0 * math.sqrt(4 * math.pi), rtol=FLOAT32_VALUE)


def test_a_burst_of_edits_starts_one_projection(projected):
    """Edits in quick succession: 30 image swaps 20 ms apart, each with its depsgraph update and a
    timer tick."""
    world, updater = projected, auto_update()
    started = updater.started[0]
    for i in range(30):
        swap(world)
        bpy.context.view_layer.update()
        time.sleep(0.02)
        assert updater.tick() is not None  # waits for the edits to pause
    assert updater.started[0] == started
    updater.flush()
    assert updater.started[0] - started == 1  # the last image's projection, and only that one
    np.testing.assert_allclose(coefficients(world), fresh(world), **SAME_SH)
    assert env_of(world).image.name.startswith("forest")


def test_a_strength_drag_is_live_and_projects_nothing(projected, tmp_path):
    """The strength is an exact factor in the group (now over projected): no projection, no
    stale line, and the render shows the new strength."""
    world, updater = projected, auto_update()
    preview_scene(32)
    bpy.context.scene.eevee.taa_render_samples = 1
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    started, before = updater.started[0], coefficients(world)
    for i in range(30):
        strength(world).default_value = 1.0 + 0.1 * (i + 1)
        bpy.context.view_layer.update()
    updater.flush()
    assert updater.started[0] == started and updater.stale(world) == []
    np.testing.assert_array_equal(coefficients(world), before)
    passes, mask = render(str(tmp_path / "brighter.exr"))
    expected = 4.0 * irradiance.evaluate(before, unit(passes["Normal"][mask].astype(np.float64))) / math.pi
    assert abs(np.median(passes["Combined"][mask] / expected) - 1) < EEVEE_MEDIAN


def test_undo_restores_the_world_with_its_coefficients(projected):
    world = projected
    bpy.ops.ed.undo_push(message="Project World Lighting")  # background mode pushes none itself
    first = coefficients(world)
    swap(world)
    bpy.ops.ed.undo_push(message="Image")
    auto_update().flush()
    assert np.abs(coefficients(world) - first).max() > 0.1 * np.abs(first).max()
    name = world.name
    bpy.ops.ed.undo()
    world = bpy.data.worlds[name]
    assert env_of(world).image.name.startswith("forest")
    np.testing.assert_array_equal(coefficients(world), first)
    assert auto_update().stale(world) == []


def test_a_file_saved_stale_opens_stale(projected, tmp_path):
    world = projected
    setattr(world, auto_update().PROPERTY, False)
    env_of(world).projection = "MIRROR_BALL"
    path, name = str(tmp_path / "stale.blend"), world.name
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    world = bpy.data.worlds[name]
    assert auto_update().stale(world) == ["projection"]
    assert world.basis_lighting_stale == "projection"  # the public way to ask
    assert "Stale: the projection changed since the projection" in status(world)
    env_of(world).projection = "EQUIRECTANGULAR"
    assert auto_update().stale(world) == [] and world.basis_lighting_stale == ""  # the saved digests match again


def test_the_preview_renders_the_swapped_image(projected, tmp_path):
    """The issue's worst case (71 % off): after an image swap the EEVEE preview shows the new one."""
    world = projected
    preview_scene()
    bpy.context.scene.eevee.taa_render_samples = 1
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    env_of(world).image = load_bundled("sunset")
    bpy.context.view_layer.update()
    auto_update().flush()
    passes, mask = render(str(tmp_path / "swapped.exr"))
    n = unit(passes["Normal"][mask].astype(np.float64))
    expected = irradiance.evaluate(fresh(world), n) / math.pi
    ratio = passes["Combined"][mask] / expected
    # EEVEE against numpy is 0.03 % (DESIGN.md); half-float normals add about 0.1 %.
    assert abs(np.median(ratio) - 1) < 5e-3 and np.percentile(np.abs(ratio - 1), 99) < 5e-3


def test_playback_follows_a_keyframed_world(extension):
    """A frame change starts Auto Update's wait as an edit does: a keyframed colour, red at frame 1
    and blue at frame 10, is followed once the frames pause, without any render."""
    world = bpy.context.scene.world = with_nodes(bpy.data.worlds.new("Keyed colour"))
    colour = world.node_tree.nodes["Background"].inputs["Color"]
    for frame, rgb in ((1, (1.0, 0.0, 0.0, 1.0)), (10, (0.0, 0.0, 1.0, 1.0))):
        colour.default_value = rgb
        colour.keyframe_insert("default_value", frame=frame)
    bpy.context.scene.frame_set(1)
    assert bpy.ops.basis_lighting.project_world(bands=2) == {"FINISHED"}
    updater = auto_update()
    started = updater.started[0]
    bpy.context.scene.frame_set(10)  # playback reaching frame 10 (frame_change_post)
    assert updater.stale(world) == ["colour"]
    assert updater.tick() is not None and updater.started[0] == started  # waits for the frames to pause
    time.sleep(updater.DEBOUNCE)
    while updater.tick() is not None:
        time.sleep(updater.POLL)
    assert updater.started[0] == started + 1 and updater.stale(world) == []
    np.testing.assert_allclose(coefficients(world)[0], [0, 0, math.sqrt(4 * math.pi)], rtol=FLOAT32_VALUE,
                               atol=FLOAT32_VALUE)


def test_update_world_projects_what_changed_and_names_what_failed(projected):
    """The script API: a broken other world is a warning, and the update of this one goes on;
    the scene's own world failing is an error (the operator call raises)."""
    world = projected
    other = environment_world(load_bundled("city"), name="Broken other")
    assert bpy.ops.basis_lighting.project_world(bands=2) == {"FINISHED"}
    gone = bpy.data.images.new("gone other", 4, 2, float_buffer=True)
    gone.source, gone.filepath = "FILE", "/nonexistent/other.exr"
    env_of(other).image = gone
    bpy.context.scene.world = world
    swap(world)
    assert world.basis_lighting_stale == "image"
    assert bpy.ops.basis_lighting.update_world() == {"FINISHED"}
    assert world.basis_lighting_stale == "" and "file not found" in auto_update().state(other)
    bpy.context.scene.world = other
    with pytest.raises(RuntimeError, match="could not be updated: .*file not found"):
        bpy.ops.basis_lighting.update_world()
    bpy.data.worlds.remove(other)
