"""Several scenes and files: each scene previews its own world; an appended preview material
says what it shows (under bpy)."""
import math

import bpy
import numpy as np

from basis_lighting.addon.core.basis import irradiance
from tests.blender.scene import (coefficients, environment_world, extension_module, load_bundled, preview_material,
                                 preview_scene, render)


def in_scene(scene, **more):
    """Context of another scene, as if its window showed it (selection too: background mode's
    selected_objects follow the window's view layer otherwise)."""
    layer = scene.view_layers[0]
    selected = [o for o in scene.objects if o.select_get(view_layer=layer)]
    return bpy.context.temp_override(scene=scene, view_layer=layer, selected_objects=selected, **more)


def lit_scene(scene, hdri):
    """A scene whose world shows `hdri`, projected to 3 bands, with a previewed sphere."""
    with in_scene(scene):
        world = environment_world(load_bundled(hdri), name=f"{scene.name} world")
        assert bpy.ops.basis_lighting.project_world(bands=3) == {"FINISHED"}
        preview_scene()
        scene.eevee.taa_render_samples = 1
    with in_scene(scene):
        assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    return world


def rendered_against_model(scene, world, path):
    """Median relative difference of an EEVEE render of `scene` from E(n)/pi of `world`."""
    with in_scene(scene):
        passes, mask = render(path)
    n = passes["Normal"][mask].astype(np.float64)
    predicted = irradiance.evaluate(coefficients(world), n / np.linalg.norm(n, axis=1, keepdims=True)) / math.pi
    return np.median(np.abs(passes["Combined"][mask] - predicted) / predicted)


def test_two_scenes_each_preview_their_own_world(extension, tmp_path):
    a, b = bpy.data.scenes.new("Forest scene"), bpy.data.scenes.new("Studio scene")
    forest, studio = lit_scene(a, "forest"), lit_scene(b, "studio")
    assert preview_material(forest) != preview_material(studio)
    status = extension_module("ui.status")
    for scene, world in ((a, forest), (b, studio)):
        # EEVEE's half-float Normal pass bounds the agreement (test_blender_render.py)
        assert rendered_against_model(scene, world, str(tmp_path / f"{scene.name}.exr")) < 1e-3
        assert status.preview_lines(scene) == []
    # Rendering one scene after the other did not leave either showing the other's lighting.
    assert rendered_against_model(a, forest, str(tmp_path / "again.exr")) < 1e-3


def test_appended_preview_material_says_what_it_shows(extension, tmp_path):
    source = bpy.data.scenes.new("Source scene")
    world = lit_scene(source, "sunset")
    mat = preview_material(world)
    bpy.data.libraries.write(str(tmp_path / "source.blend"), {mat}, fake_user=True)
    name = mat.name
    target = bpy.data.scenes.new("Target scene")
    with in_scene(target):
        own = environment_world(load_bundled("night"), name="Target world")
        ball = preview_scene()
    bpy.data.libraries.write(str(tmp_path / "target.blend"), {target, own, ball}, fake_user=True)
    ball_name, target_name = ball.name, target.name

    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "target.blend"))  # another file
    with bpy.data.libraries.load(str(tmp_path / "source.blend"), link=False) as (_, into):
        into.materials = [name]
    appended, scene = into.materials[0], bpy.data.scenes[target_name]
    ball = scene.objects[ball_name]
    ball.data.materials.clear()
    ball.data.materials.append(appended)
    lines = extension_module("ui.status").preview_lines(scene)
    assert len(lines) == 1 and "shows world 'Source scene world" in lines[0]
    assert "not this scene's world 'Target world'" in lines[0] and "Add Preview" in lines[0]
    # It keeps working: the world it reads came along with it, so it shows the sunset.
    shown = extension_module("addon.blender.nodes").preview.world_of(appended)
    scene.eevee.taa_render_samples = 1
    assert rendered_against_model(scene, shown, str(tmp_path / "appended.exr")) < 1e-3
    # Add Preview relights it from this file's world.
    ball.select_set(True, view_layer=scene.view_layers[0])
    with in_scene(scene):
        assert bpy.ops.basis_lighting.project_world(bands=3) == {"FINISHED"}
        assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    assert extension_module("ui.status").preview_lines(scene) == []
