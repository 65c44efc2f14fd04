"""Sequences of artist actions, each ending in an EEVEE render compared with the stored model's
own numpy prediction (tests/blender/model.py): a preview survives every re-projection, undo and
redo, the lat-long lookups are right on flat faces in every axis direction, and renders from a
script follow the world without any private call."""
import math

import bpy
import numpy as np
import pytest

from basis_lighting.addon.core.basis import irradiance
from tests.blender import model
from tests.blender.lines import heavy, heavy_on
from tests.blender.scene import (camera_view, coefficients, environment_world, extension_module, group_node,
                                 load_bundled, look_along, plane_facing, preview_material, preview_scene, read_parts,
                                 render, render_animation, select_only, unit)
from tests.tolerances import EEVEE_SPECULAR, PREVIEW_PIXEL, PREVIEW_RMS, SAME_SH


def project(**kw):
    return bpy.ops.basis_lighting.project_world(**kw)


def check_preview(world, path, shading="DIFFUSE", roughness=0.5, rms=PREVIEW_RMS):
    """Renders the scene and compares every covered pixel with what the stored model predicts at
    its normal: the relative RMS error."""
    passes, mask = render(str(path))
    assert mask.sum() > 100
    n = unit(passes["Normal"][mask].astype(np.float64))
    want = model.shown(world, shading, roughness, n, camera_view(bpy.context.scene))
    error = model.rel_rms(passes["Combined"][mask][:, :3], want)
    assert error < rms, f"{path.name}: {100 * error:.2f} % RMS off the stored model"
    return passes, mask, error


def mapping_turned(world, degrees):
    tree = world.node_tree
    mapping = next((n for n in tree.nodes if n.type == "MAPPING"), None)
    if mapping is None:
        coords, mapping = tree.nodes.new("ShaderNodeTexCoord"), tree.nodes.new("ShaderNodeMapping")
        env = next(n for n in tree.nodes if n.type == "TEX_ENVIRONMENT")
        tree.links.new(coords.outputs["Generated"], mapping.inputs["Vector"])
        tree.links.new(mapping.outputs["Vector"], env.inputs["Vector"])
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(degrees))


THEN = {  # the table: what the artist does after Project SH 3 and Add Preview
    "SH 5": lambda world: project(bands=5),
    "Haar 128": lambda world: project(method="HAAR", terms=128, face_size="64"),
    "SH 3 with Specular": lambda world: project(bands=3, specular=True),
    "a Mapping turned 90 degrees, then Update": lambda world: (
        mapping_turned(world, 90), bpy.ops.basis_lighting.update_world())[-1],
}


@pytest.mark.parametrize("then", list(THEN))
def test_the_preview_shows_every_new_model(extension, tmp_path, then):
    world = environment_world(load_bundled("forest"), name=f"Then {then}")
    assert project(bands=3) == {"FINISHED"}
    preview_scene(32)
    bpy.context.scene.eevee.taa_render_samples = 1
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    assert bpy.ops.basis_lighting.preview_shading(shading="BOTH") == {"FINISHED"}
    group_node(world).inputs["Roughness"].default_value = 0.7
    assert THEN[then](world) == {"FINISHED"}
    # The material keeps its shading and Roughness, and shows the new model (was 47-55 % off).
    assert preview_material(world)["basis_lighting_shading"] == "BOTH"
    assert group_node(world).inputs["Roughness"].default_value == pytest.approx(0.7)
    check_preview(world, tmp_path / "after.exr", "BOTH", 0.7)
    if then.startswith("a Mapping"):  # and turning further is live, with no projection
        mapping_turned(world, 150)
        check_preview(world, tmp_path / "turned.exr", "BOTH", 0.7)


def test_undo_and_redo_across_methods(extension, tmp_path):
    world = environment_world(load_bundled("sunrise"), name="Undo methods")
    name = world.name
    assert project(bands=3) == {"FINISHED"}
    preview_scene(32)
    bpy.context.scene.eevee.taa_render_samples = 1
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    bpy.ops.ed.undo_push(message="SH 3")  # background mode pushes no undo steps itself
    assert project(method="HAAR", terms=64, face_size="32") == {"FINISHED"}
    bpy.ops.ed.undo_push(message="Haar 64")
    bpy.ops.ed.undo()
    world = bpy.data.worlds[name]
    assert world["basis_lighting"]["method"] == "SH"
    check_preview(world, tmp_path / "undone.exr")
    bpy.ops.ed.redo()
    world = bpy.data.worlds[name]
    assert world["basis_lighting"]["method"] == "HAAR"
    check_preview(world, tmp_path / "redone.exr")


def test_toggle_and_remove_on_an_object_without_slots(extension):
    """Found by the stateful test on 4.2: an object with no material slot of its own got one from
    Add Preview, and giving it back failed on 4.2 ('Index out of range': popping the mesh's
    material leaves the object's empty slot listed, so a loop until material_slots shrank popped
    once too often); and switched back to the basis it showed nothing, having no slot to show it in."""
    environment_world(load_bundled("city"), name="No slots")
    assert project(bands=2) == {"FINISHED"}
    ball = preview_scene(16)
    assert len(ball.material_slots) == 0 and bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    assert [s.material for s in ball.material_slots] == [preview_material(bpy.context.scene.world)]
    for _ in range(2):  # twice: the second time starts from the first one's leftovers
        assert bpy.ops.basis_lighting.toggle_preview() == {"FINISHED"}  # the real lighting: its own (no) materials
        assert len(ball.data.materials) == 0 and not any(s.material for s in ball.material_slots)
        assert bpy.ops.basis_lighting.toggle_preview() == {"FINISHED"}  # the basis again, in a slot made for it
        assert [s.material for s in ball.material_slots] == [preview_material(bpy.context.scene.world)]
    assert bpy.ops.basis_lighting.remove_preview() == {"FINISHED"}
    assert len(ball.data.materials) == 0 and "basis_lighting_materials" not in ball


# Faces in the six axis directions, and turned about one axis and two: any exactly zero
# component of a normal or reflection read the wrong texel from Blender 5.0 (90-94 % off). The
# face turned about x alone reflects the y-z view to the horizon with x exactly 0 (tilted the
# other way it reflects to within a degree of the zenith, where a half-float normal moves the
# mirror map's lookup by a texel).
FACES = [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1),
         (0.0, math.sin(0.4), math.cos(0.4)), (math.sin(0.3) * math.cos(0.2), -math.sin(0.2), math.cos(0.3) * math.cos(0.2))]
# Views: two from opposite octants see the six axis faces, one in the y-z plane gives the floor
# and the -y wall reflections with an exactly zero x.
VIEWS = [(-1, -1, -1), (1, 1, 1), (0, 1, -1)]


@pytest.fixture(scope="module")
def faces(extension):
    world = environment_world(load_bundled("forest"), name="Faces", rotation=(0.0, 0.0, math.radians(30)))
    preview_scene(48)
    bpy.context.scene.eevee.taa_render_samples = 1
    for obj in [o for o in bpy.context.scene.objects if o.type == "MESH"]:
        bpy.data.objects.remove(obj)
    planes = [plane_facing(n, 3.5 * np.array(n) / np.linalg.norm(n), 2.5, f"Face {i}") for i, n in enumerate(FACES)]
    return world, planes


def shown_from(view, planes):
    """Shows only the faces turned towards a camera looking along `view`."""
    look_along(bpy.context.scene.camera, view, scale=13)
    v = np.array(view) / np.linalg.norm(view)
    for plane, n in zip(planes, FACES):
        plane.hide_render = bool(np.dot(n, v) > -0.05)


def test_haar_diffuse_on_faces_in_every_direction(faces, tmp_path):
    world, planes = faces
    assert project(method="HAAR", terms=128, face_size="64") == {"FINISHED"}
    select_only(*planes)
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    for i, view in enumerate(VIEWS):
        shown_from(view, planes)
        passes, mask, _ = check_preview(world, tmp_path / f"haar-{i}.exr")
        # Each face on its own: the wrong texel put whole faces 90 % off.
        n = unit(passes["Normal"][mask].astype(np.float64))
        got, want = passes["Combined"][mask][:, :3], model.diffuse(world, n)
        assert np.percentile(np.abs(got - want).max(-1) / want.max(-1), 99.5) < PREVIEW_PIXEL


@pytest.mark.parametrize("roughness", [0.2, pytest.param(0.9, marks=heavy)])  # the maps, then SH
def test_specular_on_faces_in_every_direction(faces, tmp_path, roughness):
    world, planes = faces
    assert project(bands=7, specular=True) == {"FINISHED"}
    group = world["basis_lighting"].to_dict()
    assert (roughness < group["specular_sh_from"]) == (roughness == 0.2)
    select_only(*planes)
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    assert bpy.ops.basis_lighting.preview_shading(shading="SPECULAR") == {"FINISHED"}
    group_node(world).inputs["Roughness"].default_value = roughness
    try:
        for i, view in enumerate(VIEWS):
            shown_from(view, planes)
            check_preview(world, tmp_path / f"specular-{roughness}-{i}.exr", "SPECULAR", roughness, rms=EEVEE_SPECULAR)
    finally:
        bpy.ops.basis_lighting.preview_shading(shading="DIFFUSE")


@pytest.mark.parametrize("kw", [dict(method="HAAR", terms=128, face_size="64"), dict(bands=5)], ids=["Haar", "SH"])
def test_a_floor_with_objects_on_it(extension, tmp_path, kw):
    """The issue's scene: a ground plane, a sphere resting on it and a cube, under sunrise; the
    floor was dark brown under Haar (the nadir texel) and right under SH."""
    world = environment_world(load_bundled("sunrise"), name="Floor world")
    preview_scene(48)
    scene = bpy.context.scene
    scene.eevee.taa_render_samples = 1
    ball = next(o for o in scene.objects if o.type == "MESH")
    ball.location = (0.0, 0.0, 1.0)
    floor = plane_facing((0, 0, 1), (0, 0, 0), 8.0, "Floor")
    bpy.ops.mesh.primitive_cube_add(size=1.2, location=(2.0, 1.0, 0.6))
    cube = bpy.context.active_object
    look_along(scene.camera, (0.3, 1.0, -0.6), target=(0.5, 0.5, 0.5), scale=7)
    assert project(**kw) == {"FINISHED"}
    select_only(floor, ball, cube)
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    passes, mask, _ = check_preview(world, tmp_path / "floor.exr")
    n = unit(passes["Normal"][mask].astype(np.float64))
    up = n[:, 2] > 0.9999  # the floor and the cube's top
    assert up.sum() > 300
    got, want = passes["Combined"][mask][up][:, :3], model.diffuse(world, n[up])
    assert np.abs(got - want).max() <= PREVIEW_PIXEL * want.max()  # was 90 % off under Haar


# A render from a script follows the world with no call of ours: the 50 % and 71 %.
def test_a_script_edits_the_world_and_renders(extension, tmp_path):
    world = environment_world(load_bundled("forest"), name="Scripted")
    assert project(bands=5) == {"FINISHED"}
    preview_scene(32)
    bpy.context.scene.eevee.taa_render_samples = 1
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    first = coefficients(world)
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 2.0  # live: nothing projected
    check_preview(world, tmp_path / "strength.exr")
    np.testing.assert_array_equal(coefficients(world), first)
    next(n for n in world.node_tree.nodes if n.type == "TEX_ENVIRONMENT").image = load_bundled("sunset")
    assert world.basis_lighting_stale == "image"  # the public way to ask
    check_preview(world, tmp_path / "swapped.exr")  # the render projected it first
    assert world.basis_lighting_stale == ""
    assert np.abs(coefficients(world) - first).max() > 0.1 * np.abs(first).max()


# Each frame re-renders the sky with Cycles (about 12 s): 6 frames keep the claim (every frame its
# own lighting, the first and last 22 degrees of sun apart) at a quarter of 24's cost. On 4.5, whose
# CI slot is the shorter (the hash had put it on 5.0, in the other).
SKY_FRAMES = 6


@heavy_on((4, 5))
def test_a_keyframed_sky_renders_each_frame_with_its_own_lighting(extension, tmp_path):
    """A sunrise: the Sky Texture's sun elevation keyed from -2 to 20 degrees over SKY_FRAMES frames,
    rendered as an animation headless; each frame's preview against the model stored for that
    frame, and that model against the frame's own projection."""
    world = environment_world(load_bundled("forest"), name="Sunrise sky")
    tree = world.node_tree
    sky = tree.nodes.new("ShaderNodeTexSky")
    tree.links.new(sky.outputs["Color"], tree.nodes["Background"].inputs["Color"])
    tree.nodes["Background"].inputs["Strength"].default_value = 0.2
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, SKY_FRAMES
    for frame, degrees in ((1, -2.0), (SKY_FRAMES, 20.0)):
        sky.sun_elevation = math.radians(degrees)
        sky.keyframe_insert("sun_elevation", frame=frame)
    scene.frame_set(1)
    assert project(bands=3) == {"FINISHED"}
    preview_scene(16)
    scene.eevee.taa_render_samples = 1
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    stored = render_animation(str(tmp_path / "frame_####"), lambda scene_: coefficients(scene_.world))
    assert sorted(stored) == list(range(1, SKY_FRAMES + 1))
    for frame, c in stored.items():
        parts = read_parts(str(tmp_path / f"frame_{frame:04d}.exr"))
        normal = np.stack([parts[f"ViewLayer.Normal.{a}"] for a in "XYZ"], -1)
        mask = (parts["ViewLayer.Combined.A"] > 0.999) & (np.linalg.norm(normal, axis=-1) > 0.5)
        got = np.stack([parts[f"ViewLayer.Combined.{a}"] for a in "RGB"], -1)[mask]
        want = np.maximum(irradiance.evaluate(c, unit(normal[mask].astype(np.float64))) / math.pi, 0)  # rings black
        assert model.rel_rms(got, want) < PREVIEW_RMS, frame
    # The sun rose: a frame's model is far from another's, so a stale one would show.
    assert np.abs(stored[SKY_FRAMES][0] - stored[1][0]).max() > 0.3 * np.abs(stored[SKY_FRAMES][0]).max()
    for frame in (1, SKY_FRAMES // 2, SKY_FRAMES):  # each is that frame's own projection
        scene.frame_set(frame)
        before = world["basis_lighting"].to_dict()
        assert project(bands=3) == {"FINISHED"}
        np.testing.assert_allclose(stored[frame], coefficients(world), **SAME_SH)
        world["basis_lighting"] = before


def test_a_linked_world_is_refused_by_name(extension, tmp_path):
    library = str(tmp_path / "library.blend")
    world = environment_world(load_bundled("city"), name="Library world")
    world.use_fake_user = True
    bpy.data.libraries.write(library, {world}, path_remap="ABSOLUTE")
    bpy.data.worlds.remove(world)
    with bpy.data.libraries.load(library, link=True) as (_, into):
        into.worlds = ["Library world"]
    linked = next(w for w in bpy.data.worlds if w.library is not None and w.name == "Library world")
    bpy.context.scene.world = linked
    with pytest.raises(RuntimeError, match="linked from .*Make it local"):
        project(bands=3)
    assert "basis_lighting" not in linked
    assert any("linked from" in line for line in extension_module("ui.status").status_lines(linked))
    # Made local, it projects, and the shot saves and reopens with its model.
    world = bpy.context.scene.world = linked.make_local()
    assert world.library is None and project(bands=3) == {"FINISHED"}
    stored = coefficients(world)
    shot = str(tmp_path / "shot.blend")
    bpy.ops.wm.save_as_mainfile(filepath=shot)
    bpy.ops.wm.open_mainfile(filepath=shot)
    np.testing.assert_array_equal(coefficients(bpy.context.scene.world), stored)
