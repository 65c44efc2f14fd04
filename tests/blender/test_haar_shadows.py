"""All-frequency shadows with Haar wavelets (Ng, Ramamoorthi and Hanrahan 2003), as an artist gets
them: the issue's scene (a plane, a sphere resting on it, a monkey) under a Haar world, baked on
cube texels and relit from sparse terms; a half-degree sun whose shadow Haar keeps sharp where SH
of the same stored size blurs it, against Cycles; term edits and turns of the world without a new
bake; Auto choosing the basis; a million vertices told before they are baked."""
import math

import bpy
import numpy as np

from basis_lighting.addon.core.basis import haar
from tests.blender.scene import (clear_scene, environment_world, extension_module, load_bundled, look_along,
                                 preview_scene, render, reopened_without_auto_run, select_only, shadow_scene,
                                 with_mapping)
from tests.blender.lines import heavy
from tests.blender.test_shadows import BAKED, KEY, SHADOWED, rel_rms, shown, white_diffuse

# The relight multiplies float16 terms in float32: what the test computes in float64 from the
# same stored words agrees to float32 rounding of a sum of a few hundred products.
FLOAT32_SUM = dict(rtol=2e-5, atol=2e-6)


def terms_of(obj):
    """The stored Haar transfer, decoded here from the record's words: (face size, index (V, K), value (V, K))."""
    rec = obj.data[KEY]
    word = np.array(rec["haar"], np.int64) & 0xFFFFFFFF
    index, bits = (word >> 16).reshape(rec["vertices"], -1), (word & 0xFFFF).astype(np.uint16)
    return rec["face_size"], index, bits.view(np.float16).astype(np.float64).reshape(rec["vertices"], -1)


def haar_lit(obj, world):
    """What a Haar-baked vertex shows, written out here: the brute-force unshadowed diffuse of
    the world's kept terms at its normal, less what its occluders block: the sum over its terms
    of value x the world's kept term at the same face position (the world's terms on its own
    face size)."""
    n, index, value = terms_of(obj)
    group = world["basis_lighting"].to_dict()
    m, where, rgb = group["face_size"], np.array(group["haar_index"]), np.array(group["haar_rgb"]).reshape(-1, 3)
    face, rest = np.divmod(where, m * m)
    row, col = np.divmod(rest, m)
    dense = np.zeros((6 * n * n, 3))
    inside = (row < n) & (col < n)
    dense[(face * n * n + row * n + col)[inside]] = rgb[inside]
    normals = np.array(obj.data[KEY]["normals"]).reshape(-1, 3)
    open_ = haar.irradiance_of(where, rgb, m, normals) / math.pi * np.any(normals != 0, axis=1, keepdims=True)
    return np.maximum(open_ - np.einsum("vk,vkc->vc", value, dense[index]), 0.0)


def bake_haar(objects, terms=64, face_size=32, transfer_terms=256):
    assert bpy.ops.basis_lighting.project_world(method="HAAR", terms=terms, face_size=str(face_size)) == {"FINISHED"}
    select_only(*objects)
    assert bpy.ops.basis_lighting.bake_transfer(sampling="VERTICES", face_size=str(face_size), terms=transfer_terms) == {"FINISHED"}
    return shown(objects)


def sharp_scene(hdri, name):
    """A sphere on a finely divided floor (1.6 x 1.6, 97 x 97 vertices: a half-degree sun's
    shadow edge is sharper than the vertex spacing of the issue's scene), seen from above."""
    clear_scene()
    world = environment_world(load_bundled(hdri), name=name)
    bpy.data.objects.remove(preview_scene(64))
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=96, y_subdivisions=96, size=1.6)
    plane = bpy.context.object
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.25, location=(0.25, -0.25, 0.25), segments=32, ring_count=16)
    ball = bpy.context.object
    bpy.ops.object.shade_smooth()
    camera = bpy.context.scene.camera
    camera.data.type = "ORTHO"
    look_along(camera, (0.0, 0.0, -1.0), scale=1.6)
    bpy.context.scene.eevee.taa_render_samples = 1
    return world, (plane, ball)


def test_a_haar_bake_stores_sparse_terms_and_relights_them(extension):
    world, objects = shadow_scene("sunrise", "Haar shadows")
    plane, ball, monkey = objects
    got = bake_haar((plane, ball), face_size=16, transfer_terms=128)
    rec = plane.data[KEY]
    assert rec["method"] == "HAAR" and rec["face_size"] == 16 and rec["terms"] == 128
    assert rec["bytes_per_vertex"] == 4 * 128 + 12 and len(rec["haar"]) == 128 * len(plane.data.vertices)
    # 128 of 1,536 terms hold most of what a vertex's occluders block; the record says how much.
    assert 0.9 < rec["energy_min"] <= rec["energy"] <= 1.0
    np.testing.assert_allclose(got, np.concatenate([haar_lit(o, world) for o in (plane, ball)]), **FLOAT32_SUM)
    # The sphere's contact darkens the plane under it: a vertex at the contact gets far less than an open one.
    points = np.array([v.co for v in plane.data.vertices])
    under = np.linalg.norm(points[:, :2] - (-0.7, 0.3), axis=1).argmin()
    corner = np.linalg.norm(points[:, :2] - (2.5, 2.5), axis=1).argmin()
    assert got[under].sum() < 0.3 * got[corner].sum()


def test_term_edits_and_turns_relight_without_a_new_bake(extension):
    world, objects = sharp_scene("sunrise", "Haar live")
    bake_haar(objects, terms=1536, face_size=16, transfer_terms=256)  # every term: a turn's truth is exact
    words = [np.array(o.data[KEY]["haar"]) for o in objects]
    # A term's edit from a script: live, as for the unshadowed map.
    group = world["basis_lighting"]
    biggest = int(np.argmax(np.abs(np.array(group["haar_rgb"]))))
    group["haar_rgb"][biggest] = 3.0 * group["haar_rgb"][biggest]
    world.update_tag()
    bpy.context.evaluated_depsgraph_get()
    np.testing.assert_allclose(shown(objects), np.concatenate([haar_lit(o, world) for o in objects]), **FLOAT32_SUM)
    assert bpy.ops.basis_lighting.project_world(method="HAAR", terms=1536, face_size="16") == {"FINISHED"}
    # Turns of the Mapping against a projection of the image at the same turn (the truth of a
    # turn when every term is kept). 90 degrees about Z maps texels onto texels: the same to
    # float32 (1e-4 measured). 30 degrees resamples the cube of the terms: it blurs by about a
    # 5.6 degree texel at face 16, 4.8 % RMS measured on this sun's shadows; 7 % bounds it.
    mapping = with_mapping(world)
    for degrees, within in ((90.0, 1e-3), (30.0, 0.07)):
        mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(degrees))
        bpy.context.evaluated_depsgraph_get()
        turned = shown(objects)
        assert bpy.ops.basis_lighting.project_world(method="HAAR", terms=1536, face_size="16") == {"FINISHED"}
        assert rel_rms(turned, shown(objects)) < within, degrees
        mapping.inputs["Rotation"].default_value = (0.0, 0.0, 0.0)
        assert bpy.ops.basis_lighting.project_world(method="HAAR", terms=1536, face_size="16") == {"FINISHED"}
    # None of it baked again.
    assert all(np.array_equal(np.array(o.data[KEY]["haar"]), w) for o, w in zip(objects, words))


def test_saving_and_reopening_keep_the_haar_bake(extension, tmp_path):
    world, objects = sharp_scene("forest", "Haar saved")
    colours = bake_haar(objects, terms=64, face_size=16, transfer_terms=64)
    names, words = [o.name for o in objects], [np.array(o.data[KEY]["haar"]) for o in objects]
    with reopened_without_auto_run(str(tmp_path / "haar.blend")):
        objects = [bpy.data.objects[n] for n in names]
        assert all(np.array_equal(np.array(o.data[KEY]["haar"]), w) for o, w in zip(objects, words))
        np.testing.assert_allclose(shown(objects), colours, **FLOAT32_SUM)
        assert all(extension_module("addon.blender.transfer.bake").stale(o) == [] for o in objects)
        lines = dict(extension_module("ui.status").shadow_lines(bpy.context.scene))
        assert any("Haar 64 terms on 6x16^2" in line for line in lines)
    # The world projected with SH instead: the Haar bake no longer fits, and says so.
    assert bpy.ops.basis_lighting.project_world(method="SH", bands=3) == {"FINISHED"}
    plane = bpy.data.objects[names[0]]
    assert extension_module("addon.blender.transfer.bake").stale(plane)[0] == "the world has no Haar model"
    assert plane.data.attributes.get(SHADOWED) is None and plane.data.attributes.get(BAKED) is None


def sky_world(world):
    """A Sky Texture with its default half-degree sun, 40 degrees up, behind the Background."""
    tree = world.node_tree
    sky = tree.nodes.new("ShaderNodeTexSky")
    sky.sun_elevation, sky.sun_rotation = math.radians(40), math.radians(135)
    tree.links.new(sky.outputs["Color"], tree.nodes["Background"].inputs["Color"])
    tree.nodes["Background"].inputs["Strength"].default_value = 0.05
    return sky


def penumbra_metrics(image, truth, mask, edge):
    """(RMS off Cycles over the covered pixels, over the shadow's edge, and the edge's mean
    luminance gradient over Cycles'): sharper is nearer 1."""
    lum = lambda rgb: rgb @ np.array([0.2126, 0.7152, 0.0722])
    grad = lambda rgb: np.hypot(*np.gradient(lum(rgb)))
    return (rel_rms(image[mask], truth[mask]), rel_rms(image[edge], truth[edge]),
            float(grad(image)[edge].mean() / grad(truth)[edge].mean()))


@heavy
def test_a_half_degree_sun_shadow_is_sharper_with_haar_than_sh_of_the_same_size(extension, tmp_path):
    # Haar at k = 128 (512 stored numbers) against SH at 13 bands (507), both shadowed, on the
    # same floor and sphere under a Sky Texture's 0.5 degree sun, each against Cycles' Diffuse
    # Direct. Measured on 5.3.1: SH 6.9 % RMS, 17.5 % on the shadow's edge (the 10 % of pixels
    # where Cycles' gradient is largest), gradient 0.78 of Cycles'; Haar 3.4 %, 11.2 %, 1.09.
    # Cycles at 256 samples adds about 1.5 % RMS of noise to every figure.
    world, objects = sharp_scene("forest", "Haar sharp sun")
    sky_world(world)
    white_diffuse(objects)
    truth, traced = render(str(tmp_path / "cycles.exr"), "CYCLES", ("Diffuse Direct",))
    t = truth["Diffuse Direct"]
    grad = np.hypot(*np.gradient(t @ np.array([0.2126, 0.7152, 0.0722])))
    measured = {}
    for label, projection, size in (("SH", dict(method="SH", bands=13), 3 * 13 * 13),
                                    ("HAAR", dict(method="HAAR", terms=128, face_size="32"), 4 * 128)):
        assert bpy.ops.basis_lighting.project_world(**projection) == {"FINISHED"}
        select_only(*objects)
        assert bpy.ops.basis_lighting.bake_transfer(sampling="VERTICES", face_size="32") == {"FINISHED"}
        for slot in (s for obj in objects for s in obj.material_slots):
            slot.material = None  # Add Preview gives each its preview material again
        assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
        preview, covered = render(str(tmp_path / f"{label}.exr"))
        mask = covered & traced
        edge = mask & (grad > np.quantile(grad[mask], 0.9))
        measured[label] = penumbra_metrics(preview["Combined"][..., :3], t, mask, edge)
        print(f"{label} ({size} numbers): {100 * measured[label][0]:.2f} % RMS, edge {100 * measured[label][1]:.2f} %, "
              f"gradient {measured[label][2]:.2f} of Cycles'")
        white_diffuse(objects)
    sh, haar_ = measured["SH"], measured["HAAR"]
    assert haar_[0] < 0.05 and haar_[0] < 0.7 * sh[0]  # nearer Cycles overall
    assert haar_[1] < 0.8 * sh[1]  # and on the shadow's edge
    assert haar_[2] > sh[2] + 0.15 and 0.8 < haar_[2] < 1.3  # sharper, about as sharp as Cycles


@heavy
def test_auto_with_shadows_takes_the_cheaper_basis_and_says_why(extension):
    # One texel bake gives both bases; at 5 % the soft forest needs SH 3 bands (27 numbers,
    # measured 4.6 % at the vertices), where sunrise's sun shadow needs Haar (32 terms, 128
    # numbers, 5.0 %; no SH up to 9 bands meets it, SH 9 is 8.2 %).
    for hdri, method in (("forest", "SH"), ("sunrise", "HAAR")):
        world, objects = sharp_scene(hdri, f"Auto {hdri}")
        assert bpy.ops.basis_lighting.project_world(method="SH", bands=3) == {"FINISHED"}
        select_only(*objects)
        assert bpy.ops.basis_lighting.bake_transfer(sampling="VERTICES", basis="AUTO", tolerance=0.05) == {"FINISHED"}
        rec = objects[0].data[KEY]
        auto, group = rec["auto"].to_dict(), world["basis_lighting"].to_dict()
        assert (auto["method"], rec["method"], group["method"]) == (method, method, method), auto["why"]
        chosen = f"{method} {auto['size']}"
        assert auto["errors"][chosen] <= 0.05 and auto["met"] and chosen.split()[1] in auto["why"]
        size = group["bands"] if method == "SH" else len(group["haar_index"])
        assert size == auto["size"]
        # Nothing cheaper in stored numbers met it.
        cost = lambda key: 3 * int(key.split()[1]) ** 2 if key.startswith("SH") else 4 * int(key.split()[1])
        assert all(cost(k) >= cost(chosen) for k, e in auto["errors"].items() if e <= 0.05)
        assert objects[0].data.attributes.get(SHADOWED) is not None  # relit with the chosen model


def test_a_million_vertices_are_estimated_before_the_bake_and_can_be_cancelled(extension):
    world, objects = sharp_scene("forest", "Haar million")
    bake_haar(objects[1:], terms=64, face_size=16, transfer_terms=64)
    kept = np.array(objects[1].data[KEY]["haar"])
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=999, y_subdivisions=999, size=4, location=(0, 0, -0.01))
    big = bpy.context.object
    assert len(big.data.vertices) == 1_000_000
    job = extension_module("addon.blender.transfer.bake").Bake(bpy.context.scene, [big, objects[1]], face_size=32,
                                                                 sampling="VERTICES")
    seconds, size = job.estimate()
    # 3,072 rays a vertex at the measured 1.6 M rays/s (32 min), and 1,036 + 48 bytes a vertex
    # besides a chunk's 110 MB: what the bake says before it starts.
    assert 1800 < seconds < 2000 and 1.1e9 < size < 1.3e9
    told = job.estimate_text()
    assert f"{1_000_000 + len(objects[1].data.vertices):,} vertices x 3,072 rays: about" in told and " min and " in told
    steps = extension_module("addon.core.progress").Steps(job.steps())
    steps.advance(0.0)  # one chunk, as one timer tick of the operator's modal loop, then Esc
    assert 0.0 < steps.fraction < 0.01 and not steps.done
    steps.cancel()
    assert steps.done and steps.cancelled and steps.result is None
    assert big.data.get(KEY) is None and np.array_equal(np.array(objects[1].data[KEY]["haar"]), kept)


def test_a_world_that_no_longer_reads_still_bakes_along_the_texels_centres(extension):
    """Haar rays aim at the world's light, read when the bake starts; a world whose image is gone
    since it was projected bakes from the stored model all the same (rays along the texels'
    centres, or at the light Blender renders of it), and relights exactly as the record says."""
    world, objects = shadow_scene("sunrise", "Haar image gone")
    plane, ball, _ = objects
    assert bpy.ops.basis_lighting.project_world(method="HAAR", terms=64, face_size="16") == {"FINISHED"}
    next(n for n in world.node_tree.nodes if n.type == "TEX_ENVIRONMENT").image = None
    select_only(plane, ball)
    assert bpy.ops.basis_lighting.bake_transfer(sampling="VERTICES", face_size="16", terms=128) == {"FINISHED"}
    np.testing.assert_allclose(shown((plane, ball)), np.concatenate([haar_lit(o, world) for o in (plane, ball)]),
                               **FLOAT32_SUM)
