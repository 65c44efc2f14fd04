"""Shadows on the surface that renders, as artists build scenes: a 4-vertex floor, a sphere and
its linked duplicate (Alt+D), a cube cage under a Subdivision Surface modifier. Bake Transfer's
Auto sampling bakes them at lightmap texels; the preview is checked against Cycles' direct light
and EEVEE's own world lighting, and the artist's data (UV maps, colour attributes, materials and
Blender's own glTF export) against what it was before the bake."""
import base64
import json
import logging
import os

import bpy
import numpy as np
import pytest

from basis_lighting.addon.core.image import image_io

from tests.blender.lines import heavy, heavy_on
from tests.blender.scene import (clear_scene, environment_world, extension_module, load_bundled, look_along,
                                 preview_scene, render, select_only)
from tests.blender.test_shadows import KEY, rel_rms, white_diffuse
from tests.data import ROOT
from tests.engines import node

RECT, BLOCK, INSTANCES = "basis_lighting_rect", "basis_lighting_block", "basis_lighting_instances"


def pixel_exact():
    """One sample a pixel in EEVEE and no pixel filter in Cycles (its default 1.5-pixel filter
    blurs every silhouette and facet edge against EEVEE's: 3 % of a faceted scan's error)."""
    bpy.context.scene.eevee.taa_render_samples = 1
    bpy.context.scene.cycles.filter_width = 0.01


def artist_scene(hdri, name, size=96):
    """The issue's scene as an artist makes it: every mesh a primitive, nothing applied."""
    clear_scene()
    world = environment_world(load_bundled(hdri), name=name)
    bpy.data.objects.remove(preview_scene(size))
    bpy.ops.mesh.primitive_plane_add(size=5)
    floor = bpy.context.object
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.5, location=(-0.7, 0.3, 0.5))
    ball = bpy.context.object
    bpy.ops.object.shade_smooth()
    twin = bpy.data.objects.new("Twin", ball.data)  # a linked duplicate: the same mesh
    bpy.context.scene.collection.objects.link(twin)
    twin.location = (0.6, 1.2, 0.5)
    bpy.ops.mesh.primitive_cube_add(size=0.8, location=(0.8, -0.4, 0.4), rotation=(0.0, 0.0, 0.6))
    cage = bpy.context.object
    cage.modifiers.new("Subdivision", "SUBSURF").levels = 2
    camera = bpy.context.scene.camera
    camera.data.type = "ORTHO"
    look_along(camera, (-1.0, 1.0, -1.1), scale=5.0)
    pixel_exact()
    objects = (floor, ball, twin, cage)
    select_only(*objects)
    return world, objects


def bunny_scene(hdri, name, size=96):
    """A scanned character from a public project (the Stanford Bunny, tests/assets/bunny), imported
    with Blender's OBJ importer (no UV map, no normals), standing on a 4-vertex floor."""
    clear_scene()
    world = environment_world(load_bundled(hdri), name=name)
    bpy.data.objects.remove(preview_scene(size))
    bpy.ops.mesh.primitive_plane_add(size=4)
    floor = bpy.context.object
    assert bpy.ops.wm.obj_import(filepath=os.path.join(ROOT, "tests", "assets", "bunny", "bunny.obj")) == {"FINISHED"}
    bunny = bpy.context.selected_objects[0]
    bunny.location.z = -min(v.co.z for v in bunny.data.vertices) * bunny.scale.z
    camera = bpy.context.scene.camera
    camera.data.type = "ORTHO"
    look_along(camera, (-1.0, 1.0, -1.1), target=(0.0, 0.0, 0.4), scale=3.5)
    pixel_exact()
    select_only(floor, bunny)
    return world, (floor, bunny)


def instances_scene(hdri, name, size=96):
    """A collection laid out as an asset (a sphere and a Subdivision cage, the collection itself
    excluded from the view layer) placed twice by collection instances, one turned and smaller,
    on a 4-vertex floor."""
    clear_scene()
    world = environment_world(load_bundled(hdri), name=name)
    bpy.data.objects.remove(preview_scene(size))
    bpy.ops.mesh.primitive_plane_add(size=5)
    floor = bpy.context.object
    props = bpy.data.collections.new("Props")
    bpy.context.scene.collection.children.link(props)
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.5, location=(0.0, 0.0, 0.5))
    bpy.ops.object.shade_smooth()
    ball = bpy.context.object
    bpy.ops.mesh.primitive_cube_add(size=0.6, location=(0.7, 0.3, 0.3))
    cage = bpy.context.object
    cage.modifiers.new("Subdivision", "SUBSURF").levels = 2
    for obj in (ball, cage):
        for collection in obj.users_collection:
            collection.objects.unlink(obj)
        props.objects.link(obj)
    bpy.context.view_layer.layer_collection.children[props.name].exclude = True
    placed = []
    for where, turn, scale in (((-1.0, 0.4, 0.0), 0.0, 1.0), ((0.6, -0.9, 0.0), 0.8, 0.8)):
        instancer = bpy.data.objects.new(f"Props {len(placed) + 1}", None)
        instancer.instance_type, instancer.instance_collection = "COLLECTION", props
        instancer.location, instancer.rotation_euler.z, instancer.scale = where, turn, (scale,) * 3
        bpy.context.scene.collection.objects.link(instancer)
        placed.append(instancer)
    camera = bpy.context.scene.camera
    camera.data.type = "ORTHO"
    look_along(camera, (-1.0, 1.0, -1.1), scale=5.0)
    pixel_exact()
    select_only(floor, *placed)
    return world, (floor, ball, cage, *placed)


SCENES = {"primitives": artist_scene, "bunny": bunny_scene, "instances": instances_scene}


def atlas_of(world):
    return next(im for im in bpy.data.images if im.get("basis_lighting_model") == world
                and im.get("basis_lighting_level") == "shadows")


def eevee_own(objects, path):
    """EEVEE's own world lighting of white (albedo 1) diffuse materials: irradiance / pi, as Cycles' pass."""
    white_diffuse(objects)
    objects[0].material_slots[0].material.node_tree.nodes["Diffuse BSDF"].inputs["Color"].default_value = (1, 1, 1, 1)
    return render(path)


@pytest.mark.parametrize("scene,hdri,method", [
    ("primitives", "forest", "SH"), pytest.param("bunny", "forest", "SH", marks=heavy),
    pytest.param("instances", "forest", "SH", marks=heavy),
    pytest.param("primitives", "sunrise", "HAAR", marks=heavy_on((5, 0))),
    pytest.param("bunny", "sunrise", "HAAR", marks=heavy_on((4, 5))),
    pytest.param("instances", "sunrise", "HAAR", marks=heavy_on((4, 2)))])
def test_floors_cages_duplicates_and_a_scanned_character_show_the_shadows_cycles_renders(extension, tmp_path,
                                                                                        scene, hdri, method):
    world, objects = SCENES[scene](hdri, f"Texels {scene} {hdri}")
    meshes = [o for o in objects if o.type == "MESH"]
    for obj in meshes:
        obj.data.materials.clear()
    project = dict(method="SH", bands=5) if method == "SH" else dict(method="HAAR", terms=128)
    assert bpy.ops.basis_lighting.project_world(**project) == {"FINISHED"}
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    unshadowed, covered = render(str(tmp_path / "unshadowed.exr"))
    # Haar on a 16-face cube: 768 rays a texel, not the default 32's 3072, and on 5.3.1 the same errors
    # (the bunny 4.8 %, the primitives 5.3 against 5.5, the instances 6.5) in a quarter of the time (17 s, not 68).
    assert bpy.ops.basis_lighting.bake_transfer(**({} if method == "SH" else {"face_size": "16"})) == {"FINISHED"}
    for obj in bpy.context.selected_objects:  # Auto: texels, each object its own, none refused for sharing its mesh
        rec = obj[KEY] if obj.type == "MESH" else obj[INSTANCES]["Sphere"]
        assert rec["sampling"] == "TEXELS" and all(o.data.get(KEY) is None for o in meshes)
    if scene == "primitives":
        assert list(objects[1][RECT]) != list(objects[2][RECT])
    if scene == "instances":  # each instance its own copy of the block, every mesh of it baked
        assert {tuple(o[INSTANCES]) for o in objects[3:]} == {("Cube", "Sphere")}
        assert list(objects[3][BLOCK]) != list(objects[4][BLOCK])
    shadowed, _ = render(str(tmp_path / "shadowed.exr"))
    own, _ = eevee_own(meshes, str(tmp_path / "eevee.exr"))
    truth, traced = render(str(tmp_path / "cycles.exr"), "CYCLES", ("Diffuse Direct",))
    mask = covered & traced
    assert mask.sum() > 3000
    want = truth["Diffuse Direct"][mask]
    errors = {name: rel_rms(image["Combined"][mask][:, :3], want)
              for name, image in (("unshadowed", unshadowed), ("shadowed", shadowed), ("EEVEE's own", own))}
    print(f"{scene} {hdri} {method}: " + ", ".join(f"{k} {100 * v:.1f} %" for k, v in errors.items()))
    # The issue's bar: under half the unshadowed error and under EEVEE's own. Measured on 5.3.1
    # (96 px, Cycles 256 spp; shadowed / unshadowed / EEVEE's own): primitives forest SH 5
    # 3.4 / 14.0 / 18.6 %, sunrise Haar 128 5.5 / 19.3 / 14.8 %; the bunny forest SH 5 4.2 / 15.5 / 17.2 %,
    # sunrise Haar 4.8 / 10.2 / 13.1 %; instances sunrise Haar 6.5 / 26.1 / 15.9 %. Haar's rays aim at
    # each texel's light (core.transfer.haar.aims): along the 2.8-degree texels' centres the bunny
    # under sunrise's low sun was 5.4 %, 0.53 of its unshadowed error. CI runs the bunny under sunrise
    # on 4.5 (4.5.17, face size 32: 4.8 / 10.2 / 13.4 %) and the primitives on 5.0 (5.0.1: 5.4 / 19.4 / 15.3 %).
    assert errors["shadowed"] < 0.5 * errors["unshadowed"]
    assert errors["shadowed"] < errors["EEVEE's own"]


def test_a_bake_leaves_the_artists_data_and_export_as_they_were_and_remove_shadows_takes_it_back(extension,
                                                                                                tmp_path):
    world, (floor, ball, twin, cage) = artist_scene("forest", "Texels data", size=32)
    bpy.ops.mesh.primitive_monkey_add(size=0.6, location=(1.5, 1.5, 0.4))
    monkey = bpy.context.object  # its UV map folds over itself (mirrored halves): a made lightmap
    colours = ball.data.color_attributes.new("Paint", "BYTE_COLOR", "CORNER")
    ball.data.color_attributes.active_color = colours
    objects = (floor, ball, twin, cage, monkey)

    def artist_data():
        return {o.name: (sorted(a.name for a in o.data.attributes), [u.name for u in o.data.uv_layers],
                         o.data.uv_layers.active_index, [u.active_render for u in o.data.uv_layers],
                         o.data.color_attributes.active_color_name, o.data.color_attributes.render_color_index,
                         [s.material for s in o.material_slots]) for o in objects}

    def exported(name):
        path = str(tmp_path / f"{name}.gltf")
        assert bpy.ops.export_scene.gltf(filepath=path, export_format="GLTF_SEPARATE") == {"FINISHED"}
        gltf = json.load(open(path))
        return {m["name"]: sorted(p["attributes"]) for m in gltf["meshes"] for p in m["primitives"]}

    before, export_before = artist_data(), exported("before")
    assert bpy.ops.basis_lighting.project_world(method="SH", bands=3) == {"FINISHED"}
    select_only(*objects)
    assert bpy.ops.basis_lighting.bake_transfer(rays=32, sampling="TEXELS") == {"FINISHED"}
    assert monkey[KEY]["sampling"] == "TEXELS" and monkey[KEY]["samples"] > 0
    after = artist_data()
    for name, (attributes, *rest) in before.items():
        assert after[name][1:] == tuple(rest), name  # UV maps, their flags, colours, materials: as they were
        assert set(after[name][0]) - set(attributes) <= {"basis_lighting_lightmap"}, name  # one hidden attribute
    assert exported("after") == export_before  # the artist's own glTF gains nothing
    # Under a sun drawn apart, a vertex bake writes its relit values and its sun rays as plain
    # attributes, not colours.
    next(n for n in world.node_tree.nodes if n.type == "TEX_ENVIRONMENT").image = load_bundled("sunset")
    assert bpy.ops.basis_lighting.project_world(method="SH", bands=3, specular=True) == {"FINISHED"}
    select_only(monkey)
    assert bpy.ops.basis_lighting.bake_transfer(rays=32, sampling="VERTICES") == {"FINISHED"}
    assert all(monkey.data.attributes.get(a) is not None
               for a in ("basis_lighting_shadowed", "basis_lighting_sunlit"))
    assert artist_data()[monkey.name][1:] == before[monkey.name][1:] and exported("vertices") == export_before
    select_only(*objects)
    assert bpy.ops.basis_lighting.remove_shadows() == {"FINISHED"}
    assert artist_data() == before and all(o.get(KEY) is None and o.get(RECT) is None for o in objects)


def test_texel_bakes_go_stale_by_name_keep_through_save_and_refuse_a_huge_density(extension, tmp_path):
    world, (floor, ball, twin, cage) = artist_scene("forest", "Texels stale", size=32)
    transfer, relight = extension_module("addon.blender.transfer.bake"), extension_module("addon.blender.transfer.relight")
    assert bpy.ops.basis_lighting.project_world(method="SH", bands=3) == {"FINISHED"}
    with pytest.raises(RuntimeError, match="M texels, more than the 4.2 M a bake holds"):
        bpy.ops.basis_lighting.bake_transfer(rays=32, sampling="TEXELS", density=5000)  # some 800 M texels
    assert all(o.get(KEY) is None for o in (floor, ball, twin, cage))
    bpy.ops.mesh.primitive_monkey_add(size=0.5, location=(1.5, 1.5, 0.4))
    copied = bpy.context.object  # an Array lays its copies over the same lightmap texels
    copied.modifiers.new("Array", "ARRAY").count = 2
    select_only(copied)
    with pytest.raises(RuntimeError, match="'Array' lay faces over the same lightmap texels"):
        bpy.ops.basis_lighting.bake_transfer(rays=32, sampling="TEXELS")
    assert copied.get(KEY) is None and copied.data.attributes.get("basis_lighting_lightmap") is None  # taken back
    bpy.data.objects.remove(copied)
    select_only(floor, ball, twin, cage)
    names = [o.name for o in (floor, ball, twin, cage)]
    bpy.ops.ed.undo_push(message="before the bake")
    assert bpy.ops.basis_lighting.bake_transfer(rays=32) == {"FINISHED"}
    bpy.ops.ed.undo_push(message="baked")
    bpy.ops.ed.undo()  # the bake goes, and so do the lightmaps it made
    assert all(bpy.data.objects[n].get(KEY) is None for n in names)
    assert all(bpy.data.objects[n].data.attributes.get("basis_lighting_lightmap") is None for n in names)
    bpy.ops.ed.redo()
    floor, ball, twin, cage = (bpy.data.objects[n] for n in names)
    assert all(o.get(KEY) is not None for o in (floor, ball, twin, cage))
    relight.relight_all()
    pixels = np.array(atlas_of(bpy.context.scene.world).pixels[:])
    assert pixels.max() > 0 and all(transfer.stale(o) == [] for o in (floor, ball, twin, cage))
    path, names = str(tmp_path / "texels.blend"), (ball.name, cage.name)
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    relight.relight_all()  # what the handlers run at the next update or render: the file carries the bake
    np.testing.assert_allclose(np.array(atlas_of(bpy.context.scene.world).pixels[:]), pixels, rtol=0, atol=0)
    ball, cage = (bpy.data.objects[n] for n in names)
    ball.location.x += 0.5
    cage.modifiers["Subdivision"].levels = 1
    bpy.context.view_layer.update()
    transfer.forget()
    assert "moved" in transfer.stale(ball) and "mesh edited" in transfer.stale(cage)
    assert transfer.stale(bpy.data.objects["Twin"]) == ["occluder 'Cube' edited", "occluder 'Sphere' moved"]


def test_collection_instances_each_have_their_own_shadows_go_stale_by_name_and_come_off(extension, tmp_path):
    """Three instances of one collection, two baked: the unbaked one shows the unshadowed preview
    (no other instance's squares), a bake gives it its own, moving one makes its bake and the
    others' stale by name, the file keeps them, and Remove Shadows takes each instance's off
    and, with the last, the lightmaps and squares."""
    world, (floor, ball, cage, first, second) = instances_scene("forest", "Texels instances", size=48)
    transfer, relight = extension_module("addon.blender.transfer.bake"), extension_module("addon.blender.transfer.relight")
    third = bpy.data.objects.new("Props 3", None)  # away from the others
    third.instance_type, third.instance_collection, third.location = "COLLECTION", first.instance_collection, (1.5, 1.6, 0)
    third.rotation_euler.z = np.pi  # turned: another instance's squares would light it from the wrong side
    bpy.context.scene.collection.objects.link(third)
    assert bpy.ops.basis_lighting.project_world(method="SH", bands=3) == {"FINISHED"}
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}  # the instances' meshes get it
    assert ball.material_slots[0].material.name.startswith("Basis Lighting Preview")

    shown, _ = render(str(tmp_path / "unshadowed.exr"))
    third.hide_render = True
    hidden, _ = render(str(tmp_path / "hidden.exr"))
    third.hide_render = False
    mask = np.abs(shown["Combined"] - hidden["Combined"]).max(axis=-1) > 0.05  # the third instance's pixels
    assert mask.sum() > 40
    unshadowed = shown["Combined"][mask][:, :3]
    assert bpy.ops.basis_lighting.bake_transfer(rays=64) == {"FINISHED"}  # the floor and the first two
    unbaked = render(str(tmp_path / "unbaked.exr"))[0]["Combined"][mask][:, :3]
    # Not another instance's squares: E itself, within what two EEVEE renders of one scene differ
    # by here (up to 0.18 % on pixels no edit touched: its jitter, in half floats).
    np.testing.assert_allclose(unbaked, unshadowed, rtol=2.5e-3, atol=1e-6)
    select_only(third)
    assert bpy.ops.basis_lighting.bake_transfer(rays=64) == {"FINISHED"}
    baked = render(str(tmp_path / "baked.exr"))[0]["Combined"][mask][:, :3]
    own_block = list(third[BLOCK])
    third[BLOCK] = first[BLOCK]  # the control: the first instance's squares on the third
    third.update_tag()
    borrowed = render(str(tmp_path / "borrowed.exr"))[0]["Combined"][mask][:, :3]
    third[BLOCK] = own_block
    white_diffuse([floor, ball, cage])
    truth = render(str(tmp_path / "cycles.exr"), "CYCLES", ("Diffuse Direct",))[0]["Diffuse Direct"][mask]
    errors = {k: rel_rms(v, truth) for k, v in (("baked", baked), ("unshadowed", unshadowed), ("borrowed", borrowed))}
    # Measured on 5.3.1 (48 px, SH 3, 64 rays): baked 6.8 %, unshadowed 7.0 % (little blocks its
    # sky), the first instance's squares 65 %: its own bake is within SH 3's error and the
    # Cycles noise of 80 pixels, and a borrowed one far outside it.
    assert errors["baked"] < 0.1 and errors["borrowed"] > 0.3, errors
    assert len({tuple(o[BLOCK]) for o in (first, second, third)}) == 3
    first.location.x -= 0.3
    bpy.context.view_layer.update()
    transfer.forget()
    assert "moved" in transfer.stale(first, "Sphere") and "moved" in transfer.stale(first, "Cube")
    assert "occluder 'Props 1 > Sphere' moved" in transfer.stale(second, "Sphere")
    assert "occluder 'Props 1 > Cube' moved" in transfer.stale(floor)
    path, floor_name = str(tmp_path / "instances.blend"), floor.name
    bpy.ops.wm.save_as_mainfile(filepath=path)
    pixels = np.array(atlas_of(bpy.context.scene.world).pixels[:])
    bpy.ops.wm.open_mainfile(filepath=path)
    relight.relight_all()
    np.testing.assert_allclose(np.array(atlas_of(bpy.context.scene.world).pixels[:]), pixels, rtol=0, atol=0)
    objects = {n: bpy.data.objects[n] for n in ("Props 1", "Props 2", "Props 3", "Sphere", "Cube", floor_name)}
    select_only(objects["Props 1"])
    assert bpy.ops.basis_lighting.remove_shadows() == {"FINISHED"}
    assert objects["Props 1"].get(INSTANCES) is None and objects["Props 1"][BLOCK][2] < 0
    assert objects["Sphere"].data.attributes.get("basis_lighting_lightmap") is not None  # the others still use it
    select_only(objects["Props 2"], objects["Props 3"], objects[floor_name])
    assert bpy.ops.basis_lighting.remove_shadows() == {"FINISHED"}
    for obj in objects.values():
        assert all(obj.get(k) is None for k in (KEY, INSTANCES, RECT, BLOCK)), obj.name
        if obj.type == "MESH":
            assert obj.data.attributes.get("basis_lighting_lightmap") is None, obj.name



def _sky_occlusion(points, boxes, n=4096):
    """Brute-force truth: the cosine-weighted share of the sky that floor points (z = 0) see past
    axis-aligned boxes standing on the floor [(min, max)]. Along an azimuth whose ray enters a
    box's footprint at a horizontal distance s, the box of height h blocks exactly the zenith
    angles past atan(s / h), a cosine-weighted share h^2 / (h^2 + s^2) of that azimuth (the
    largest over the boxes); a midpoint rule over n azimuths does the rest."""
    phi = 2 * np.pi * (np.arange(n) + 0.5) / n
    d = np.stack([np.cos(phi), np.sin(phi)], -1)
    blocked = np.zeros((len(points), n))
    with np.errstate(divide="ignore", invalid="ignore"):
        for lo, hi in boxes:
            t0 = (np.asarray(lo[:2])[None, None] - points[:, None, :2]) / d[None]
            t1 = (np.asarray(hi[:2])[None, None] - points[:, None, :2]) / d[None]
            near, far = np.nanmax(np.minimum(t0, t1), axis=2), np.nanmin(np.maximum(t0, t1), axis=2)
            h = hi[2] - lo[2]
            share = h * h / (h * h + np.maximum(near, 0.0) ** 2)
            blocked = np.maximum(blocked, np.where(far >= np.maximum(near, 0.0), share, 0.0))
    return 1.0 - blocked.mean(axis=1)


def _embedded(doc, k, kind="accessor"):
    """The bytes of an embedded glTF's accessor (float32 rows) or image (PNG) k."""
    blob = base64.b64decode(doc["buffers"][0]["uri"].split(",", 1)[1])
    item = doc["accessors" if kind == "accessor" else "images"][k]
    view = doc["bufferViews"][item["bufferView"]]
    start = view.get("byteOffset", 0) + item.get("byteOffset", 0)
    if kind == "image":
        return blob[start : start + view["byteLength"]]
    width = {"VEC2": 2, "VEC3": 3}[item["type"]]
    return np.frombuffer(blob, np.float32, item["count"] * width, start).reshape(-1, width)


# The exported floor's occlusion against the brute-force sky occlusion at each texel centre past the
# boxes: SH's 256 rays a texel leave a standard error of about 0.003 (measured: 0.0033 mean, 0.017
# the largest of 3,458 texels; Haar's one ray a cube texel 0.0019 and 0.009), and 8 bits round by
# up to 0.002.
OCCLUSION_MEAN, OCCLUSION_MAX = 0.01, 0.03


@pytest.mark.parametrize("method", ["SH", pytest.param("HAAR", marks=heavy_on((5, 0)))])
def test_texel_shadows_travel_in_blenders_gltf_as_occlusion_the_engines_read(extension, tmp_path, caplog, method):
    """File > Export > glTF 2.0 with the exporter's Basis Lighting shadows checkbox: under a
    uniform sky a 4-vertex floor's texel bake becomes its material's occlusion texture on a second
    UV set, which Babylon.js's and three.js's loaders take as their ambient occlusion and the
    Khronos validator passes, and whose values are the floor's sky occlusion past a box and its
    linked duplicate; each duplicate gets its own texture. The exporter's log names a stale
    bake (exported as baked) and a vertex bake (not exported: no UV set to carry it)."""
    clear_scene()
    sky = bpy.data.images.new("Sky", 64, 32, float_buffer=True)
    sky.pixels.foreach_set(np.ones(64 * 32 * 4, np.float32))
    environment_world(sky, name="Uniform sky")
    bpy.ops.mesh.primitive_plane_add(size=4)
    floor = bpy.context.object
    floor.data.attributes.new("_wetness", "FLOAT", "POINT")  # the artist's: exported only with the Attributes option
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(-0.4, 0.0, 0.5))
    box = bpy.context.object
    twin = bpy.data.objects.new("Twin", box.data)  # Alt+D
    bpy.context.scene.collection.objects.link(twin)
    twin.location = (1.1, 1.0, 0.5)
    assert bpy.ops.basis_lighting.project_world(method=method, bands=3) == {"FINISHED"}
    select_only(floor, box, twin)
    assert bpy.ops.basis_lighting.bake_transfer(rays=256, sampling="TEXELS", density=16) == {"FINISHED"}
    bpy.context.scene.basis_lighting_gltf_shadows = True
    bpy.context.preferences.addons["io_scene_gltf2"].preferences.allow_embedded_format = True
    path = str(tmp_path / "floor.gltf")
    assert bpy.ops.export_scene.gltf(filepath=path, export_format="GLTF_EMBEDDED") == {"FINISHED"}

    for form, suffix in (("GLTF_EMBEDDED", "gltf"), ("GLB", "glb"), ("GLTF_SEPARATE", "gltf")):  # each holds the PNGs
        each = path if form == "GLTF_EMBEDDED" else str(tmp_path / form / f"floor.{suffix}")
        if each != path:
            os.makedirs(os.path.dirname(each))
            assert bpy.ops.export_scene.gltf(filepath=each, export_format=form) == {"FINISHED"}
        issues = node("validate.mjs", each)
        assert issues["numErrors"] == 0, (form, issues["messages"][:5])
    three, babylon = node("occlusion.mjs", path), node("babylon.mjs", path, "right-handed")["occlusion"]
    for name in (floor.name, box.name, twin.name):
        assert three[name] == {"channel": 1, "uvs": True, "intensity": 1, "size": three[name]["size"]}, three
        assert babylon[name] == {"coordinatesIndex": 1, "grayscale": True, "strength": 1, "uvs": True}, babylon
    doc = json.load(open(path))
    nodes = {n["name"]: n for n in doc["nodes"]}
    textures = {name: doc["materials"][doc["meshes"][nodes[name]["mesh"]]["primitives"][0]["material"]]
                ["occlusionTexture"]["index"] for name in (box.name, twin.name)}
    assert textures[box.name] != textures[twin.name]  # one mesh, two objects, two shadows

    plane = doc["meshes"][nodes[floor.name]["mesh"]]["primitives"][0]
    assert sorted(plane["attributes"]) == ["NORMAL", "POSITION", "TEXCOORD_0", "TEXCOORD_1"]
    texture = doc["materials"][plane["material"]]["occlusionTexture"]
    png = _embedded(doc, doc["textures"][texture["index"]]["source"], "image")
    share = image_io.bytes_rgba8(png, "occlusion")[..., 0] / 255.0  # top row first, as glTF's v runs
    # The floor's one quad maps its lightmap UVs to the plane affinely: fitted on its 4 vertices.
    uv, xyz = _embedded(doc, plane["attributes"]["TEXCOORD_1"]), _embedded(doc, plane["attributes"]["POSITION"])
    fit, *_ = np.linalg.lstsq(np.column_stack([uv, np.ones(len(uv))]), xyz, rcond=None)
    n = share.shape[0]
    v, u = (np.mgrid[0:n, 0:n] + 0.5) / n
    at = np.column_stack([u.ravel(), v.ravel(), np.ones(n * n)]) @ fit  # glTF's axes: y up
    points = np.column_stack([at[:, 0], -at[:, 2], np.zeros(n * n)])  # Blender's
    boxes = [(np.add(o.location, (-0.5, -0.5, -0.5)), np.add(o.location, (0.5, 0.5, 0.5))) for o in (box, twin)]
    past = np.min([np.max(np.abs(points[:, :2] - o.location[:2]), axis=1) - 0.5 for o in (box, twin)], axis=0)
    keep = (past > 2.0 / n) & (np.max(np.abs(points[:, :2]), axis=1) < 2.0 - 2.0 / n)  # half a texel's clear
    error = share.ravel()[keep] - _sky_occlusion(points[keep], boxes)
    assert np.abs(error).mean() < OCCLUSION_MEAN and np.abs(error).max() < OCCLUSION_MAX, \
        (np.abs(error).mean(), np.abs(error).max())

    twin.location.x -= 0.2  # stale since its bake: exported as baked, and said
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.3, location=(-1.5, 1.5, 0.3))
    ball = bpy.context.object  # a vertex bake: the Export button's glTF carries those
    select_only(ball)
    assert bpy.ops.basis_lighting.bake_transfer(rays=32, sampling="VERTICES") == {"FINISHED"}
    other = bpy.data.scenes.new("Scene 2")  # gathered after this one (by name), its tree made anew
    again_floor = bpy.data.objects.new("Floor again", floor.data.copy())
    other.collection.objects.link(again_floor)
    caplog.clear()
    again = str(tmp_path / "again.gltf")
    try:
        with caplog.at_level(logging.WARNING):
            assert bpy.ops.export_scene.gltf(filepath=again, export_format="GLTF_EMBEDDED") == {"FINISHED"}
    finally:  # the later tests' exports hold one scene
        mesh = again_floor.data
        bpy.data.scenes.remove(other)
        bpy.data.objects.remove(again_floor)
        bpy.data.meshes.remove(mesh)
    said = caplog.text
    assert f"'{twin.name}': its bake is stale (moved" in said, said
    assert f"'{ball.name}': shadows not exported: glTF carries texel bakes" in said, said
    doc = json.load(open(again))
    assert node("validate.mjs", again)["numErrors"] == 0
    exported = {n["name"]: doc["meshes"][n["mesh"]]["primitives"][0] for n in doc["nodes"] if "mesh" in n}
    assert "TEXCOORD_1" in exported[twin.name]["attributes"]
    assert sorted(exported[ball.name]["attributes"]) == ["NORMAL", "POSITION", "TEXCOORD_0"]
    assert "material" not in exported[ball.name]
    assert not any("_WETNESS" in p["attributes"] for m in doc["meshes"] for p in m["primitives"])  # in either scene


def test_collection_instances_take_their_own_shadows_into_blenders_gltf(extension, tmp_path):
    """Two collection instances of a sphere and a cage, baked: in the glTF each instance's copies
    of the meshes carry their own occlusion texture, which the loaders take; each sphere's is dark
    where it touches the floor and open at its top."""
    world, (floor, ball, cage, first, second) = instances_scene("forest", "Texels instances glTF", size=32)
    assert bpy.ops.basis_lighting.project_world(method="SH", bands=3) == {"FINISHED"}
    assert bpy.ops.basis_lighting.bake_transfer(rays=64, sampling="TEXELS") == {"FINISHED"}
    bpy.context.scene.basis_lighting_gltf_shadows = True
    bpy.context.preferences.addons["io_scene_gltf2"].preferences.allow_embedded_format = True
    path = str(tmp_path / "instances.gltf")
    assert bpy.ops.export_scene.gltf(filepath=path, export_format="GLTF_EMBEDDED") == {"FINISHED"}
    assert node("validate.mjs", path)["numErrors"] == 0
    doc = json.load(open(path))

    def below(k):
        n = doc["nodes"][k]
        return ([k] if "mesh" in n else []) + [m for c in n.get("children", []) for m in below(c)]

    textures = {}
    for instancer in (first, second):
        k = next(i for i, n in enumerate(doc["nodes"]) if n["name"] == instancer.name)
        for m in below(k):
            primitive = doc["meshes"][doc["nodes"][m]["mesh"]]["primitives"][0]
            texture = doc["materials"][primitive["material"]]["occlusionTexture"]
            assert texture["texCoord"] == 1
            textures[instancer.name, doc["nodes"][m]["name"]] = texture["index"]
            if doc["nodes"][m]["name"] != ball.name:
                continue
            share = image_io.bytes_rgba8(_embedded(doc, doc["textures"][texture["index"]]["source"], "image"),
                                         "occlusion")[..., 0] / 255.0
            uv, xyz = _embedded(doc, primitive["attributes"]["TEXCOORD_1"]), _embedded(doc, primitive["attributes"]["POSITION"])
            n = share.shape[0]
            at = share[np.minimum((uv[:, 1] * n).astype(int), n - 1), np.minimum((uv[:, 0] * n).astype(int), n - 1)]
            # The lowest ring of vertices faces the floor (no bounce: little reaches it), the highest the sky.
            height = (xyz[:, 1] - xyz[:, 1].min()) / np.ptp(xyz[:, 1])
            low, high = np.median(at[height < 0.1]), np.median(at[height > 0.9])
            assert low < 0.3 and high > 0.9, (instancer.name, low, high)
    assert len(textures) == 4 and len(set(textures.values())) == 4, textures  # each instance its own
    three = node("occlusion.mjs", path)
    assert sum(v is not None and v["channel"] == 1 and v["uvs"] for v in three.values()) >= 5, three  # the floor too
