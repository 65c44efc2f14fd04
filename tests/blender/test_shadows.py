"""Shadows by precomputed transfer, as an artist gets them: a plane with a sphere resting on it
and a monkey, baked, previewed in EEVEE and compared with Cycles; the relight following
coefficient edits, strength and Mapping turns without a new bake; what goes stale; save, reopen
and undo; and the meshes a bake refuses or gives a named result for."""
import math

import bpy
import numpy as np
import pytest

from basis_lighting.addon.core.basis import rotation
from tests.blender import model
from tests.blender.lines import heavy
from tests.blender.scene import (clear_scene, coefficients, environment_world, extension_module, load_bundled,
                                 render, render_animation, reopened_without_auto_run, select_only, shadow_scene,
                                 with_mapping, with_nodes)

SHADOWED, BAKED, KEY = "basis_lighting_shadowed", "basis_lighting_baked", "basis_lighting_transfer"
# The relit colours are float32 products of a float32 transfer and the coefficients: 1e-5 relative.
FLOAT32_RELIGHT = dict(rtol=1e-5, atol=1e-6)
# Preview against Cycles beyond the 3-band truncation error: the issue's 1 %, plus the noise of
# Cycles at 256 samples on these 64 x 64 pixels (about 1.5 % RMS, DESIGN.md) and of 256 rays per
# vertex; a preview without its shadows is 20-40 % off in the contact regions.
BEYOND_TRUNCATION = 0.01 + 0.015


def lit(transfer, coeffs):
    """What a baked vertex shows, written out here: max(0, T . L) over the bands both have."""
    k = min(transfer.shape[1], len(coeffs))
    return np.maximum(transfer[:, :k].astype(np.float64) @ coeffs[:k], 0.0)


def transfer_module():
    return extension_module("addon.blender.transfer.bake")


def shown(objects):
    """The relit values the preview reads, all objects' vertices in order."""
    out = []
    for obj in objects:
        data = obj.data.attributes[SHADOWED].data
        rgb = np.empty(3 * len(data), np.float32)
        data.foreach_get("vector", rgb)
        out.append(rgb.reshape(-1, 3))
    return np.concatenate(out)


def stored_transfer(obj):
    rec = obj.data[KEY]
    return np.array(rec["transfer"], np.float32).reshape(rec["vertices"], -1)


def bake(bands, objects):
    assert bpy.ops.basis_lighting.project_world(method="SH", bands=bands) == {"FINISHED"}
    select_only(*objects)
    assert bpy.ops.basis_lighting.bake_transfer(sampling="VERTICES", rays=256) == {"FINISHED"}
    return shown(objects)


def white_diffuse(objects):
    mat = with_nodes(bpy.data.materials.new("White diffuse"))
    tree = mat.node_tree
    tree.nodes.remove(tree.nodes["Principled BSDF"])
    bsdf = tree.nodes.new("ShaderNodeBsdfDiffuse")
    tree.links.new(bsdf.outputs[0], tree.nodes["Material Output"].inputs["Surface"])
    for obj in objects:
        for slot in obj.material_slots:
            slot.material = mat
    scene = bpy.context.scene
    scene.cycles.device, scene.cycles.samples, scene.cycles.seed = "CPU", 256, 1
    scene.cycles.use_denoising = False
    scene.view_layers[0].use_pass_diffuse_direct = True


def rel_rms(a, b):
    return float(np.sqrt(((a - b) ** 2).mean() / (b ** 2).mean()))


@pytest.mark.parametrize("hdri", ["forest", pytest.param("studio", marks=heavy), pytest.param("sunrise", marks=heavy)])
def test_baked_preview_shows_the_shadows_cycles_renders(extension, tmp_path, hdri):
    world, objects = shadow_scene(hdri, f"Shadows {hdri}")
    # The truncation error of 3 bands, measured at the baked vertices against 9 bands.
    dense, three = bake(9, objects), bake(3, objects)
    truncation = rel_rms(three, dense)
    print(f"{hdri}: 3-band truncation at the vertices {100 * truncation:.2f} %")
    # What the mesh shows is L . T of the stored model and transfer, computed here.
    want = np.concatenate([lit(stored_transfer(o), coefficients(world)) for o in objects])
    np.testing.assert_allclose(three, want, **FLOAT32_RELIGHT)
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    preview, covered = render(str(tmp_path / "preview.exr"))
    white_diffuse(objects)
    truth, traced = render(str(tmp_path / "cycles.exr"), "CYCLES", ("Diffuse Direct",))
    mask = covered & traced
    assert mask.sum() > 1500
    error = rel_rms(preview["Combined"][mask][:, :3], truth["Diffuse Direct"][mask])
    print(f"{hdri}: preview against Cycles {100 * error:.2f} % RMS")
    assert error < truncation + BEYOND_TRUNCATION, (
        f"{hdri}: preview {100 * error:.2f} % RMS off Cycles, 3-band truncation {100 * truncation:.2f} %")


@heavy
def test_the_bounce_brings_the_preview_nearer_cycles_with_one_bounce(extension, tmp_path):
    world, objects = shadow_scene("forest", "Shadows bounce")
    white_diffuse(objects)  # Diffuse BSDF, colour 0.8: the albedo the bounce reflects with
    scene = bpy.context.scene
    scene.cycles.max_bounces, scene.cycles.diffuse_bounces = 1, 1
    scene.view_layers[0].use_pass_diffuse_indirect = True
    truth, traced = render(str(tmp_path / "cycles.exr"), "CYCLES", ("Diffuse Direct", "Diffuse Indirect"))
    both = truth["Diffuse Direct"] + truth["Diffuse Indirect"]
    direct_only = bake(3, objects)
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    without, covered = render(str(tmp_path / "direct.exr"))
    assert bpy.ops.basis_lighting.bake_transfer(sampling="VERTICES", rays=256, bounce=True) == {"FINISHED"}
    bounced = shown(objects)
    # Light only adds: the direct rays are the same, and only a neighbour's ringing 3-band light
    # (negative where clamped) takes a little off (one vertex in 13,289 by 0.11 % of the peak, measured).
    assert objects[0].data[KEY]["bounce"] and (bounced >= direct_only - 5e-3 * direct_only.max()).all()
    assert (bounced > direct_only * 1.01).mean() > 0.2  # and it reaches a good part of the scene
    with_bounce, _ = render(str(tmp_path / "bounced.exr"))
    mask = covered & traced
    errors = [rel_rms(p["Combined"][mask][:, :3], both[mask]) for p in (without, with_bounce)]
    print(f"against Cycles with one bounce: direct only {100 * errors[0]:.2f} %, with the bounce {100 * errors[1]:.2f} %")
    # Forest at 3 bands is 5.2 % off Cycles' direct light alone (the test above); the bounce's own
    # estimate (256 rays, each hit read at the nearest occluder vertex) is budgeted 2 % more.
    assert errors[1] < errors[0] and errors[1] < 0.052 + BEYOND_TRUNCATION + 0.02


def test_relight_is_live_without_a_new_bake(extension):
    world, objects = shadow_scene("forest", "Shadows live")
    bake(3, objects)
    before = [stored_transfer(o).copy() for o in objects]
    t = np.concatenate(before)
    # A coefficient edit from a script.
    group = world["basis_lighting"]
    group["sh"][0] = 2.0 * group["sh"][0]
    world.update_tag()
    bpy.context.evaluated_depsgraph_get()
    np.testing.assert_allclose(shown(objects), lit(t, coefficients(world)), **FLOAT32_RELIGHT)
    # A strength change: live, the relit colours scale with it.
    previous = shown(objects)
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 2.0
    bpy.context.evaluated_depsgraph_get()
    np.testing.assert_allclose(shown(objects), 2.0 * previous, **FLOAT32_RELIGHT)
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 1.0
    # A Mapping turn: the lighting in world directions is the stored one seen at M0^T M1 d.
    mapping = with_mapping(world)
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(90.0))
    bpy.context.evaluated_depsgraph_get()
    turn = model.to_stored(world, np.eye(3)).T  # the matrix itself: rows of to_stored(e_i)
    turned = rotation.rotate(coefficients(world), turn)
    np.testing.assert_allclose(shown(objects), lit(t, turned), rtol=1e-4, atol=1e-5)
    # None of it baked again.
    for obj, old in zip(objects, before):
        assert np.array_equal(stored_transfer(obj), old)


def test_stale_lines_name_what_changed(extension):
    world, (plane, ball, monkey) = shadow_scene("forest", "Shadows stale")
    bake(3, (plane, ball, monkey))
    stale = transfer_module().stale
    assert stale(plane) == [] and stale(ball) == []
    ball.location.x += 0.25
    bpy.context.evaluated_depsgraph_get()
    assert stale(ball) == ["moved"]
    assert "occluder 'Sphere' moved" in stale(plane) and "occluder 'Sphere' moved" in stale(monkey)
    monkey.data.vertices[0].co.z += 0.1
    monkey.data.update()
    bpy.context.evaluated_depsgraph_get()
    assert "mesh edited" in stale(monkey)
    lines = dict(extension_module("ui.status").shadow_lines(bpy.context.scene))  # what the panel shows
    assert lines[f"'{monkey.name}' stale: mesh edited, occluder 'Sphere' moved; Bake Transfer again"]
    assert bpy.ops.basis_lighting.project_world(method="SH", bands=5) == {"FINISHED"}
    assert "bands 3 -> 5" in stale(plane)
    # A mesh whose vertices no longer match its bake shows unshadowed lighting, and says why.
    bpy.ops.mesh.primitive_cube_add(location=(3, 3, 0.5))
    cube = bpy.context.object
    select_only(cube)
    assert bpy.ops.basis_lighting.bake_transfer(sampling="VERTICES", rays=64) == {"FINISHED"}
    assert cube.data.attributes.get(SHADOWED) is not None
    cube.data.vertices.add(1)
    cube.data.update()
    bpy.context.evaluated_depsgraph_get()
    assert stale(cube)[-1] == "9 vertices now, 8 baked"
    assert cube.data.attributes.get(SHADOWED) is None and cube.data.attributes.get(BAKED) is None


def test_saving_reopening_and_undo_keep_the_bake(extension, tmp_path):
    world, objects = shadow_scene("forest", "Shadows saved")
    colours = bake(3, objects)
    names = [o.name for o in objects]
    transfers = [stored_transfer(o) for o in objects]
    bpy.ops.ed.undo_push(message="baked")
    objects[1].location.x += 1.0
    bpy.ops.ed.undo_push(message="moved")
    bpy.ops.ed.undo()
    objects = [bpy.data.objects[n] for n in names]
    for obj, t in zip(objects, transfers):
        assert np.array_equal(stored_transfer(obj), t)
    with reopened_without_auto_run(str(tmp_path / "baked.blend")):
        objects = [bpy.data.objects[n] for n in names]
        for obj, t in zip(objects, transfers):
            assert np.array_equal(stored_transfer(obj), t)
        np.testing.assert_allclose(shown(objects), colours, **FLOAT32_RELIGHT)
        assert all(transfer_module().stale(o) == [] for o in objects)


def mesh_object(name, vertices, faces=()):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(vertices, [], list(faces))
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def test_meshes_a_bake_refuses_name_the_problem(extension):
    world, (plane, ball, monkey) = shadow_scene("forest", "Shadows refused")
    bake(3, (plane,))
    kept = stored_transfer(plane).copy()
    no_faces = mesh_object("Loose points", [(0, 0, 2), (1, 0, 2)])
    one_vertex = mesh_object("One vertex", [(0, 0, 3)])
    shared = bpy.data.objects.new("Twin", ball.data)
    bpy.context.scene.collection.objects.link(shared)
    monkey.modifiers.new("Mirror", "MIRROR")
    cases = {no_faces: "has no faces", one_vertex: "has no faces", shared: "shares its mesh",
             monkey: "'Mirror' copy, drop or reorder the mesh's vertices"}
    for obj, words in cases.items():
        select_only(plane, obj)
        with pytest.raises(RuntimeError, match=words):
            bpy.ops.basis_lighting.bake_transfer(sampling="VERTICES", rays=64)
        assert np.array_equal(stored_transfer(plane), kept)  # the old bake is untouched
    monkey.modifiers.clear()
    bpy.data.objects.remove(shared)
    assert bpy.ops.basis_lighting.project_world(method="HAAR", terms=64, face_size="32") == {"FINISHED"}
    select_only(plane)
    with pytest.raises(RuntimeError, match="Bounce is baked for SH transfer only"):
        bpy.ops.basis_lighting.bake_transfer(sampling="VERTICES", rays=64, bounce=True)
    del bpy.context.scene.world["basis_lighting"]
    with pytest.raises(RuntimeError, match="has no model: project it first"):
        bpy.ops.basis_lighting.bake_transfer(sampling="VERTICES", rays=64)
    assert np.array_equal(stored_transfer(plane), kept)


def test_enclosed_and_degenerate_vertices_get_zero(extension):
    environment_world(load_bundled("forest"), name="Shadows enclosed")
    clear_scene()
    assert bpy.ops.basis_lighting.project_world(method="SH", bands=3) == {"FINISHED"}
    bpy.ops.mesh.primitive_cube_add(size=4.0)
    box = bpy.context.object
    bpy.ops.mesh.primitive_cube_add(size=1.0)
    inner = bpy.context.object
    # A triangle of zero area: no surface, so its vertices see nothing (Blender gives them a normal).
    flat = mesh_object("Degenerate", [(5, 0, 0), (6, 0, 0), (7, 0, 0)], [(0, 1, 2)])
    select_only(box, inner, flat)
    assert bpy.ops.basis_lighting.bake_transfer(sampling="VERTICES", rays=128) == {"FINISHED"}
    assert not stored_transfer(inner).any()  # inside a closed mesh: exactly 0, not noise
    assert not stored_transfer(flat).any()
    assert flat.data[KEY]["dark"] == 3
    assert stored_transfer(box).any()  # its outside sees the sky


@heavy
def test_coincident_occluders_cast_one_shadow(extension):
    world, (plane, ball, monkey) = shadow_scene("forest", "Shadows coincident")
    bpy.data.objects.remove(monkey)
    once = bake(3, (plane,))
    twin = bpy.data.objects.new("Twin sphere", ball.data.copy())
    twin.matrix_world = ball.matrix_world
    bpy.context.scene.collection.objects.link(twin)
    twice = bake(3, (plane,))
    # The same rays, the same occluded set: identical up to float32 (the ray caster's ties).
    np.testing.assert_allclose(twice, once, rtol=1e-4, atol=1e-5)


def test_a_cancelled_bake_keeps_the_old_one(extension):
    world, (plane, ball, monkey) = shadow_scene("forest", "Shadows cancelled")
    bake(3, (plane,))
    kept = stored_transfer(plane).copy()
    job = transfer_module().Bake(bpy.context.scene, [plane, ball, monkey], 256)
    steps = extension_module("addon.core.progress").Steps(job.steps())
    steps.advance(0.0)  # one chunk of rays, as one timer tick of the operator's modal loop
    assert 0.0 < steps.fraction < 1.0 and not steps.done
    steps.cancel()  # what Esc does
    assert steps.done and steps.cancelled and steps.result is None
    assert np.array_equal(stored_transfer(plane), kept)
    assert ball.data.get(KEY) is None
    assert not [s.name for s in bpy.data.scenes if s.name.startswith("Basis Lighting rays")]


@heavy
def test_batch_bakes_the_shadows_of_a_blend_file(extension, tmp_path):
    import json
    import os
    import subprocess
    import sys
    from tests.data import ROOT
    world, (plane, ball, monkey) = shadow_scene("forest", "Shadows batch")
    twin = bpy.data.objects.new("Twin", ball.data)  # shares the sphere's mesh: baked per texel, its own shadows
    bpy.context.scene.collection.objects.link(twin)
    twin.location.x = 2.0
    path = str(tmp_path / "scene.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path, copy=True)
    done = subprocess.run([sys.executable, os.path.join(ROOT, "convert.py"), "--shadows", "--rays", "64", "--out",
                           str(tmp_path), path], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    shadows = json.load(open(tmp_path / "scene.json"))["shadows"]
    assert sorted(shadows["baked"]) == sorted([plane.name, ball.name, monkey.name, "Twin"]) and not shadows["skipped"]
    assert shadows["sampling"][ball.name] == shadows["sampling"]["Twin"] == "TEXELS"
    sphere_name = ball.name
    bpy.ops.wm.open_mainfile(filepath=path)  # the batch's output, as an artist opens it
    at_vertices = [bpy.data.objects[n] for n, how in shadows["sampling"].items() if how == "VERTICES"]
    assert at_vertices
    want = np.concatenate([lit(stored_transfer(o), coefficients(bpy.context.scene.world)) for o in at_vertices])
    np.testing.assert_allclose(shown(at_vertices), want, **FLOAT32_RELIGHT)
    sphere, twin = bpy.data.objects[sphere_name], bpy.data.objects["Twin"]
    assert sphere.data.get(KEY) is None and sphere.get(KEY) is not None and twin.get(KEY) is not None
    assert list(sphere["basis_lighting_rect"]) != list(twin["basis_lighting_rect"])  # a square each in the atlas


@heavy
def test_auto_bands_picks_the_smallest_that_meets_the_tolerance_in_shadow(extension):
    world, objects = shadow_scene("forest", "Shadows auto")
    assert bpy.ops.basis_lighting.project_world(method="SH", bands=2) == {"FINISHED"}
    select_only(*objects)
    assert bpy.ops.basis_lighting.bake_transfer(sampling="VERTICES", rays=256, auto=True, tolerance=0.05, max_bands=7) == {"FINISHED"}
    rec = objects[0].data[KEY]
    errors = {int(n): e for n, e in rec["auto"]["errors"].to_dict().items()}
    chosen = rec["bands"]
    # The errors are measured against the dense reference, not taken from the model: more bands
    # converge (forest measured 55 % at 1 band, 7.9 % at 3, 3.4 % at 7), and the choice is the
    # smallest within 5 %.
    assert errors[1] > 0.3 and errors[7] < errors[3] < errors[1]
    assert rec["auto"]["met"] and errors[chosen] <= 0.05 and all(errors[n] > 0.05 for n in errors if n < chosen)
    # The world now holds that model, and the stored transfer is cut to it.
    assert world["basis_lighting"]["bands"] == chosen
    assert stored_transfer(objects[0]).shape[1] == chosen * chosen
    np.testing.assert_allclose(shown(objects), lit(np.concatenate([stored_transfer(o) for o in objects]),
                                                  coefficients(world)), **FLOAT32_RELIGHT)
    assert transfer_module().stale(objects[0]) == []


@heavy
def test_baked_meshes_export_to_gltf_and_three_relights_them(extension, tmp_path):
    from tests.engines import node
    world, objects = shadow_scene("forest", "Shadows glTF")
    bake(3, objects)
    path = str(tmp_path / "scene.gltf")
    assert bpy.ops.basis_lighting.export(kind="GLTF", filepath=path) == {"FINISHED"}
    issues = node("validate.mjs", path)
    assert issues["numErrors"] == 0, issues["messages"][:5]
    # three.js's GLTFLoader reads the meshes and their _BASIS_SH attributes; with the radiance
    # beside the light, its sum per vertex is what the preview shows. Both were turned into glTF's
    # axes by one SH rotation and stored as float32: 1e-4 relative.
    vertices = [0, 100, 1000]  # each mesh has more than 1000
    got = node("shadows.mjs", path, *map(str, vertices))
    for obj in objects:
        assert got[obj.name + ":count"] == len(obj.data.vertices)
        want = lit(stored_transfer(obj), coefficients(world))[vertices]
        np.testing.assert_allclose(got[obj.name], want, rtol=1e-4, atol=1e-5)
        assert np.asarray(got[obj.name]).max() > 0


@heavy
def test_renders_show_the_relit_shadows_without_a_depsgraph_update(extension, tmp_path):
    """A script's render right after an edit, and each frame of an animation render with a
    keyframed Mapping turn: the render's own handler relights the baked meshes first."""
    world, objects = shadow_scene("forest", "Shadows rendered")
    bake(3, objects)
    t = np.concatenate([stored_transfer(o) for o in objects])
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    mapping = with_mapping(world)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 2
    for frame, degrees in ((1, 0.0), (2, 180.0)):
        mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(degrees))
        mapping.inputs["Rotation"].keyframe_insert("default_value", frame=frame)
    scene.frame_set(1)
    seen = render_animation(str(tmp_path / "frame_####"),
                            lambda scene_: (shown(objects), model.to_stored(world, np.eye(3)).T))
    assert sorted(seen) == [1, 2]
    for frame, (colours, turn) in seen.items():
        np.testing.assert_allclose(colours, lit(t, rotation.rotate(coefficients(world), turn)), rtol=1e-4, atol=1e-5)
    assert rel_rms(seen[2][0], seen[1][0]) > 0.1  # the world turned half round: a stale frame would show
    # A coefficient edit, then a still render at once: what the render shows is already relit.
    world.node_tree.animation_data_clear()
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, 0.0)
    world["basis_lighting"]["sh"][0] = 3.0 * world["basis_lighting"]["sh"][0]
    world.update_tag()
    still, covered = render(str(tmp_path / "still.exr"))
    np.testing.assert_allclose(shown(objects), lit(t, coefficients(world)), rtol=1e-4, atol=1e-5)
    bpy.context.evaluated_depsgraph_get()
    again, _ = render(str(tmp_path / "again.exr"))  # after every handler has run
    assert covered.sum() > 1500
    # The same pixels (EEVEE at 1 sample is deterministic to float rounding); a stale first render
    # would be a third as bright in the constant term.
    assert rel_rms(still["Combined"][covered], again["Combined"][covered]) < 1e-4


@heavy
def test_auto_update_previews_and_back_faces_on_baked_meshes(extension, tmp_path):
    world, (plane, ball, monkey) = shadow_scene("forest", "Shadows follow")
    bake(3, (plane, ball, monkey))
    t = np.concatenate([stored_transfer(o) for o in (plane, ball, monkey)])
    # Auto Update's new model reaches the baked meshes: another image behind the Background.
    env = next(n for n in world.node_tree.nodes if n.type == "TEX_ENVIRONMENT")
    env.image = load_bundled("sunset")
    assert bpy.ops.basis_lighting.update_world() == {"FINISHED"}
    assert world["basis_lighting"]["source"].startswith("sunset")
    np.testing.assert_allclose(shown((plane, ball, monkey)), lit(t, coefficients(world)), **FLOAT32_RELIGHT)
    # Basis/Real Lighting and the shading switch keep working: the same render after a round trip.
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    first, covered = render(str(tmp_path / "first.exr"))
    select_only(plane, ball, monkey)
    assert bpy.ops.basis_lighting.toggle_preview() == {"FINISHED"}
    assert all(extension_module("addon.blender.nodes").preview.world_of(o.material_slots[0].material) is None
               for o in (plane, ball, monkey))
    assert bpy.ops.basis_lighting.toggle_preview() == {"FINISHED"}
    assert bpy.ops.basis_lighting.preview_shading(shading="BOTH") == {"FINISHED"}
    assert bpy.ops.basis_lighting.preview_shading(shading="DIFFUSE") == {"FINISHED"}
    again, _ = render(str(tmp_path / "again.exr"))
    assert rel_rms(again["Combined"][covered], first["Combined"][covered]) < 1e-4
    # An open back face bakes the side its normal faces: a plane turned face down above the
    # ground sees the ground, and so gets far less light than the same plane face up.
    for name, angle, y in (("Up", 0.0, 1.8), ("Down", math.pi, -1.8)):
        bpy.ops.mesh.primitive_plane_add(size=0.5, location=(1.8, y, 1.0), rotation=(angle, 0.0, 0.0))
        bpy.context.object.name = name
    up, down = bpy.data.objects["Up"], bpy.data.objects["Down"]
    select_only(up, down)
    assert bpy.ops.basis_lighting.bake_transfer(sampling="VERTICES", rays=256) == {"FINISHED"}
    assert 0.0 < shown((down,)).mean() < 0.2 * shown((up,)).mean()


def test_a_live_subdivision_is_baked_at_the_mesh_vertices_on_its_surface(extension):
    """Subdivision Surface keeps the mesh's vertices first (at their limit positions) and
    interpolates the rest: the bake samples the mesh's own vertices on the subdivided surface,
    exactly as the same monkey with the modifier applied samples its first vertices."""
    world, (plane, ball, monkey) = shadow_scene("forest", "Shadows subdivided")
    bpy.data.objects.remove(monkey)
    bpy.ops.mesh.primitive_monkey_add(size=1.0, location=(0.8, -0.2, 0.45), rotation=(0.5, 0.0, 0.6))
    live = bpy.context.object
    live.modifiers.new("Subdivision", "SUBSURF").levels = 2
    bpy.ops.object.shade_smooth()
    own = len(live.data.vertices)
    bake(3, (live,))
    assert live.data[KEY]["vertices"] == own and transfer_module().stale(live) == []
    baked_live = stored_transfer(live)
    # The modifier carries the relit colours onto the subdivided surface the preview renders.
    evaluated = live.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
    rgba = np.empty(3 * len(evaluated.vertices), np.float32)
    evaluated.attributes[SHADOWED].data.foreach_get("vector", rgba)
    assert len(evaluated.vertices) > 10 * own
    np.testing.assert_allclose(rgba.reshape(-1, 3)[:own], shown((live,)), rtol=1e-6)
    bpy.ops.object.select_all(action="DESELECT")
    select_only(live)
    bpy.ops.object.modifier_apply(modifier="Subdivision")
    bake(3, (live,))
    # The same points, normals, occluders and rays: equal up to float32 (the evaluated normals).
    np.testing.assert_allclose(stored_transfer(live)[:own], baked_live, rtol=1e-4, atol=1e-5)
