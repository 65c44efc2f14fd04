"""project_world under bpy: the contract, Mapping and strength, image kinds, and bad input."""
import math
import os

import bpy
import numpy as np
import pytest

from basis_lighting.addon.core.basis import projection, rotation
from basis_lighting.addon.core.image import pixels, sphere
from basis_lighting.addon.core.record import maps
from tests.blender.scene import (coefficients, environment_world, extension_module, load_bundled, model_group,
                                 preview_material, with_nodes)
from tests.data import read_exr, write_image
from tests.tolerances import FLOAT32_VALUE, SAME_SH


# Point samples vs exact pixel integrals differ by ~(pi/H)^2: 1e-4 of the largest coefficient.
POINT_SAMPLES = 1e-4
# A mirror ball resampled from lat-long: nearest-neighbour lookups and the singular rim cost about 1 % of L00.
MIRROR_BALL_RESAMPLING = 0.01
# Blender's 8-bit sRGB decode goes through a float32 lookup table: 1e-5 relative.
SRGB_DECODE = 1e-5


def project(**kw):
    return bpy.ops.basis_lighting.project_world(**kw)


def test_contract_properties(extension, hdris):
    world = environment_world(load_bundled("forest"))
    assert project(method="SH", bands=3) == {"FINISHED"}
    group = world["basis_lighting"].to_dict()
    assert group["method"] == "SH" and group["bands"] == 3 and len(group["sh"]) == 27
    assert all(isinstance(v, float) for v in group["sh"])
    # Radiance coefficients (not irradiance), coefficient-major RGB, checked against the core
    # projecting the same file read independently by OpenImageIO (clamped as the operator does).
    img, _ = pixels.sanitize(read_exr(hdris["forest"]))
    expected = projection.project_equirect(img, 3)
    np.testing.assert_allclose(np.reshape(group["sh"], (9, 3)), expected, **SAME_SH)
    assert 0.015 < group["error_rel_rms"] < 0.035  # DESIGN.md: 2.5 % for forest at 3 bands
    assert model_group(world)["basis_lighting_model"]["bands"] == 3


def test_mapping_rotation_and_strength(extension, hdris):
    angles = (0.3, -0.2, math.radians(90))
    world = environment_world(load_bundled("forest"), strength=2.5, rotation=angles)
    assert project(bands=5) == {"FINISHED"}
    # Independent route: a pixel at image direction w lights world direction M^T w.
    img, _ = pixels.sanitize(read_exr(hdris["forest"]))
    dirs, weights = sphere.equirect_grid(*img.shape[:2])
    m = rotation.euler_xyz(angles)
    direct = 2.5 * projection.project_samples(dirs.reshape(-1, 3) @ m, img, weights, 5)
    np.testing.assert_allclose(coefficients(world), direct, atol=POINT_SAMPLES * np.abs(direct).max())


def test_window_option_stores_weights(extension):
    world = environment_world(load_bundled("sunrise"))
    assert project(bands=3, window="AUTO") == {"FINISHED"}
    group = world["basis_lighting"].to_dict()
    assert group["window"] == "AUTO" and group["error_min_rel"] >= -1e-4
    assert group["window_weights"][0] == 1.0 and group["window_weights"][2] < 1.0


def test_generated_and_packed_images(extension, tmp_path):
    gen = bpy.data.images.new("Generated sky", 8, 4, float_buffer=True)
    gen.pixels.foreach_set(np.tile([0.5, 1.0, 2.0, 1.0], 32).astype(np.float32))
    world = environment_world(gen)
    assert project(bands=3) == {"FINISHED"}
    np.testing.assert_allclose(coefficients(world)[0], np.sqrt(4 * math.pi) * np.array([0.5, 1, 2]), rtol=FLOAT32_VALUE)
    np.testing.assert_allclose(coefficients(world)[1:], 0, atol=FLOAT32_VALUE)

    path = str(tmp_path / "packed.exr")
    write_image(path, np.full((4, 8, 3), 3.0, np.float32))
    img = bpy.data.images.load(path)
    img.pack()
    os.remove(path)
    world = environment_world(img)
    assert project(bands=2) == {"FINISHED"}
    np.testing.assert_allclose(coefficients(world)[0], np.sqrt(4 * math.pi) * 3.0, rtol=FLOAT32_VALUE)


def test_an_hdri_file_is_decoded_in_the_job_not_on_blenders_thread(extension, hdris):
    # What keeps a 4k HDRI from blocking the UI for 0.2-0.7 s: the panel's projection and Auto
    # Update leave Blender's image undecoded and read the file with OpenImageIO in the job.
    image = bpy.data.images.load(hdris["forest"], check_existing=False)
    world = environment_world(image)
    projecting = extension_module("addon.blender.projecting")
    reading = projecting.read(world, background=True)
    assert reading.light.pixels is None and not image.has_data
    job = projecting.start(reading, {"method": "SH", "bands": 3})
    assert job.wait(timeout=60) and job.error is None
    projecting.store(world, reading, job.result)
    assert not image.has_data
    file_pixels = pixels.sanitize(read_exr(hdris["forest"]))[0]
    np.testing.assert_allclose(coefficients(world), projection.project_equirect(file_pixels, 3), **SAME_SH)
    # The shortcut's premise: Blender's own decode of such a file is the file's pixels. Equal to
    # half-float rounding (2^-11 relative), as Blender keeps float images at half precision by default.
    buf = np.empty(len(image.pixels), np.float32)
    image.pixels.foreach_get(buf)
    blender_pixels = buf.reshape(image.size[1], image.size[0], -1)[::-1, :, :3]
    np.testing.assert_allclose(np.maximum(blender_pixels, 0), file_pixels, rtol=2.0**-11, atol=1e-7)


def test_mirror_ball(extension, hdris):
    # Resample forest into Blender's mirror-ball layout with the inverse map written here
    # (Cycles' direction_to_mirrorball, inverted), then compare with the equirect projection.
    size = 512
    x = (np.arange(size) + 0.5) / size * 2 - 1
    X, Z = np.meshgrid(x, -x)
    inside = X**2 + Z**2 < 1
    ny = -np.sqrt(np.clip(1 - X**2 - Z**2, 0, None))
    d = 2 * (-ny)[..., None] * np.stack([X, ny, Z], -1) + [0, 1, 0]
    eq = read_exr(hdris["forest"])
    u = 0.5 - np.arctan2(d[..., 1], d[..., 0]) / (2 * math.pi)
    v = 0.5 + np.arcsin(np.clip(d[..., 2], -1, 1)) / math.pi
    col = np.clip((u * eq.shape[1]).astype(int), 0, eq.shape[1] - 1)
    row = np.clip(((1 - v) * eq.shape[0]).astype(int), 0, eq.shape[0] - 1)
    ball = np.where(inside[..., None], eq[row, col], 0).astype(np.float32)
    img = bpy.data.images.new("ball", size, size, float_buffer=True)
    img.pixels.foreach_set(np.concatenate([ball[::-1], np.ones((size, size, 1), np.float32)], -1).ravel())
    world = environment_world(img, projection="MIRROR_BALL")
    assert project(bands=3) == {"FINISHED"}
    expected = projection.project_equirect(pixels.sanitize(eq)[0], 3)
    np.testing.assert_allclose(coefficients(world), expected, atol=MIRROR_BALL_RESAMPLING * expected[0].max())


# Energy-exact resampling into a 6x16x16 cube: the irradiance of all its terms is within 0.1 % of
# a constant world's (measured 0.05 %).
CUBE_RESAMPLING = 1e-3


def stored_or_none(world):
    return world["basis_lighting"].to_dict() if "basis_lighting" in world else None


@pytest.fixture
def projected_world(extension):
    world = environment_world(load_bundled("city"), name="Keeps its coefficients")
    assert project(bands=3) == {"FINISHED"}
    return world


def fails_and_keeps(world, match):
    before = stored_or_none(world)
    with pytest.raises(RuntimeError, match=match):
        project(bands=3)
    assert stored_or_none(world) == before


def test_no_world(extension):
    bpy.context.scene.world = None
    with pytest.raises(RuntimeError, match="The scene has no World"):
        project()


@pytest.mark.parametrize("kind, colour, strength", [("BACKGROUND", None, 1.0), ("BACKGROUND", (0.2, 0.3, 0.4), 2.5),
                                                    ("EMISSION", (1.0, 0.5, 0.25), 3.0)],
                         ids=["default world", "background colour", "emission"])
def test_plain_colour_world_is_a_constant_world(extension, kind, colour, strength):
    # Blender's default world is a Background of a plain grey: a constant radiance L = colour *
    # strength, which projects onto Y_00 alone as L sqrt(4 pi), with no image and no render.
    world = with_nodes(bpy.data.worlds.new("Plain"))
    tree = world.node_tree
    shader = tree.nodes["Background"]
    if kind == "EMISSION":
        tree.nodes.remove(shader)
        shader = tree.nodes.new("ShaderNodeEmission")
        tree.links.new(shader.outputs[0], tree.nodes["World Output"].inputs["Surface"])
    if colour is not None:
        shader.inputs["Color"].default_value = colour + (1.0,)
    shader.inputs["Strength"].default_value = strength
    bpy.context.scene.world = world
    colour = tuple(shader.inputs["Color"].default_value)[:3]
    label = "Emission" if kind == "EMISSION" else "Background"
    assert extension_module("ui.status").status_lines(world) == [
        f"Source: the {label} colour (%.3g, %.3g, %.3g), strength {strength:g}" % colour, "Not projected yet"]
    assert project(bands=3) == {"FINISHED"}
    c = coefficients(world)
    np.testing.assert_allclose(c[0], np.sqrt(4 * math.pi) * strength * np.array(colour), rtol=FLOAT32_VALUE)
    np.testing.assert_allclose(c[1:], 0, atol=FLOAT32_VALUE)
    assert world["basis_lighting"]["error_rel_rms"] < 1e-3  # the estimate knows it is exact (6e-5 measured)
    # Haar with every term kept is the resampled cube: its irradiance is the analytic pi L.
    assert project(method="HAAR", terms=6 * 16 * 16, face_size="16") == {"FINISHED"}
    e = maps.irradiance_at(world["basis_lighting"].to_dict(), sphere.fibonacci(256))
    np.testing.assert_allclose(e, np.tile(math.pi * strength * np.array(colour), (256, 1)), rtol=CUBE_RESAMPLING)


def test_missing_image_file(projected_world, tmp_path):
    env = next(n for n in projected_world.node_tree.nodes if n.type == "TEX_ENVIRONMENT")
    missing = bpy.data.images.new("missing", 4, 2, float_buffer=True)
    missing.source, missing.filepath = "FILE", str(tmp_path / "gone.exr")
    env.image = missing
    fails_and_keeps(projected_world, "file not found: .*gone.exr")


@pytest.mark.parametrize("pixels, kept", [(np.ones((64, 128, 3), np.float32), 1 / 3),  # cut in the header
                                           (np.random.default_rng(1).random((64, 128, 3), np.float32), 0.6)],
                         ids=["header", "pixels"])
def test_truncated_file(projected_world, tmp_path, pixels, kept):
    # The image datablock points at the file without decoding it, as in a saved .blend whose
    # HDRI was cut short since: Blender 4.2's own loader hangs on the header cut, so the
    # extension must name the problem before Blender touches the file.
    path = str(tmp_path / "truncated.exr")
    write_image(path, pixels)
    with open(path, "r+b") as f:
        f.truncate(int(os.path.getsize(path) * kept))
    env = next(n for n in projected_world.node_tree.nodes if n.type == "TEX_ENVIRONMENT")
    env.image = bpy.data.images.new("truncated", 4, 2, float_buffer=True)
    env.image.source, env.image.filepath = "FILE", path
    fails_and_keeps(projected_world, r"Image 'truncated[.0-9]*' could not be loaded: (truncated or corrupt|not a readable image)")


def test_nan_and_inf_pixels_are_reported_and_masked(extension, tmp_path):
    data = np.ones((16, 32, 3), np.float32)
    data[3, 4] = np.nan
    data[5, 6, 1] = np.inf
    path = str(tmp_path / "nan.exr")
    write_image(path, data)
    world = environment_world(bpy.data.images.load(path))
    assert project(bands=3) == {"FINISHED"}  # with a warning: 2 pixels treated as black
    expected = projection.project_equirect(np.nan_to_num(data, nan=0, posinf=0), 3)
    np.testing.assert_allclose(coefficients(world), expected, **SAME_SH)


def test_8bit_srgb_png_is_linearised(extension, tmp_path):
    import OpenImageIO as oiio
    path = str(tmp_path / "sky.png")
    write_image(path, np.full((8, 16, 3), 128, np.uint8), fmt=oiio.UINT8)
    world = environment_world(bpy.data.images.load(path))
    assert project(bands=3) == {"FINISHED"}
    linear = ((128 / 255 + 0.055) / 1.055) ** 2.4  # the sRGB transfer function, 0.2158605
    np.testing.assert_allclose(coefficients(world)[0], np.sqrt(4 * math.pi) * linear, rtol=SRGB_DECODE)


def test_one_pixel_image_is_a_constant_world(extension):
    img = bpy.data.images.new("one", 1, 1, float_buffer=True)
    img.pixels.foreach_set(np.array([1.0, 2.0, 3.0, 1.0], np.float32))
    world = environment_world(img)
    assert project(bands=3) == {"FINISHED"}
    c = coefficients(world)
    np.testing.assert_allclose(c[0], np.sqrt(4 * math.pi) * np.array([1, 2, 3]), rtol=FLOAT32_VALUE)
    np.testing.assert_allclose(c[1:], 0, atol=FLOAT32_VALUE)


@pytest.mark.skipif(bpy.app.version >= (5, 0, 0), reason="from 5.0 every World has a node tree")
def test_world_with_nodes_off_is_its_constant_colour(extension):
    # Before 5.0 a World may have nodes off (Blender's default in 4.x files): its plain colour lights it.
    world = bpy.data.worlds.new("Nodes off")
    world.color = (0.2, 0.3, 0.4)
    bpy.context.scene.world = world
    assert extension_module("ui.status").status_lines(world) == ["Source: the World colour (0.2, 0.3, 0.4), nodes off", "Not projected yet"]
    assert project(bands=3) == {"FINISHED"}
    c = coefficients(world)
    # A constant radiance L projects onto Y_00 alone, as L * sqrt(4 pi); float32 pixels: 1e-6.
    np.testing.assert_allclose(c[0], np.sqrt(4 * math.pi) * np.array(world.color), rtol=FLOAT32_VALUE)
    np.testing.assert_allclose(c[1:], 0, atol=FLOAT32_VALUE)


def test_undo_restores_previous_coefficients(extension):
    from tests.blender.scene import MODULE
    cls = __import__(MODULE + ".operators", fromlist=["x"]).BASISLIGHT_OT_project_world
    assert {"REGISTER", "UNDO"} <= cls.bl_options
    world = environment_world(load_bundled("courtyard"), name="Undo world")
    assert project(bands=3) == {"FINISHED"}
    first = world["basis_lighting"].to_dict()
    # Background mode pushes no undo steps for scripted calls; push them as the UI does
    # after an operator with UNDO in bl_options.
    bpy.ops.ed.undo_push(message="Project World Lighting")
    assert project(bands=5, window="HANN") == {"FINISHED"}
    bpy.ops.ed.undo_push(message="Project World Lighting")
    assert bpy.data.worlds["Undo world"]["basis_lighting"]["bands"] == 5
    bpy.ops.ed.undo()
    assert bpy.data.worlds["Undo world"]["basis_lighting"].to_dict() == first
    assert model_group(bpy.data.worlds["Undo world"])["basis_lighting_model"]["bands"] == 3
    bpy.ops.ed.redo()
    assert bpy.data.worlds["Undo world"]["basis_lighting"]["bands"] == 5


def test_add_preview_needs_coefficients(extension):
    from tests.blender.scene import preview_scene
    environment_world(load_bundled("forest"), name="Never projected")
    preview_scene()
    with pytest.raises(RuntimeError, match="no SH coefficients stored; run Project World Lighting first"):
        bpy.ops.basis_lighting.add_preview()


def test_panel_status_lines(extension):
    status = __import__("bl_ext.user_default.basis_lighting.ui.status", fromlist=["status_lines"])
    assert status.status_lines(None) == ["The scene has no World"]
    world = environment_world(load_bundled("sunset"), name="Status world", strength=2.0)
    assert status.status_lines(world) == ["Source: sunset.exr (Equirectangular, strength 2)", "Not projected yet"]
    assert project(bands=3) == {"FINISHED"}
    lines = status.status_lines(world)
    assert lines[1] == "Model: SH, 3 bands (9 coefficients), window None"
    group = world["basis_lighting"]
    assert lines[2] == (f"Irradiance error: {100 * group['error_rel_rms']:.2f} % RMS, "
                        f"max {100 * group['error_max_rel']:.1f} %")
    textured = with_nodes(bpy.data.worlds.new("Sky"))
    textured.node_tree.links.new(textured.node_tree.nodes.new("ShaderNodeTexSky").outputs[0],
                                 textured.node_tree.nodes["Background"].inputs["Color"])
    assert status.status_lines(textured)[0] == "Source: the node tree (Sky Texture), rendered by Cycles"


def test_node_group_has_only_what_the_model_needs(extension):
    from basis_lighting.addon.core.basis import shader_program
    world = environment_world(load_bundled("forest"), name="Sizes")
    # group in/out, normal selection and normalisation (7), albedo and 1/pi (2), live strength (2),
    # the vertex-baked meshes' shadows (2 attributes, times pi, the mix), the texel-baked objects'
    # (the lightmap, square and instancer's block attributes, their sum, the square's size, the
    # place in the atlas, its image, the baked test, times pi, the mix)
    fixed = 17 + 11
    for bands in (3, 4, 5, 9):
        assert project(bands=bands) == {"FINISHED"}
        tree = model_group(world)
        prog = shader_program.build(bands)
        assert len(tree.nodes) == fixed + len(prog.ops) + len(prog.terms)
        assert len(tree.animation_data.drivers) == 3 * len(prog.terms) + 1  # and the strength's
    assert len(shader_program.build(4).terms) == len(shader_program.build(3).terms)


def test_a_group_from_before_a_socket_was_added_gains_it_and_keeps_every_link(extension):
    """A group built by an older version lacks the Occlusion input: a twin or the next projection adds
    it, at its default in the nodes already using the group (Blender gives them 0, which would black
    out their reflections), and a material of the artist's linked to the group's other sockets keeps
    its links."""
    world = environment_world(load_bundled("forest"), name="Older group")
    assert project(bands=3) == {"FINISHED"}
    tree = model_group(world)
    tree.interface.remove(next(i for i in tree.interface.items_tree if i.name == "Occlusion"))
    mat = with_nodes(bpy.data.materials.new("Artist's own"))
    used = mat.node_tree.nodes.new("ShaderNodeGroup")
    used.node_tree = tree
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    mat.node_tree.links.new(used.outputs["Diffuse"], bsdf.inputs["Base Color"])
    mat.node_tree.links.new(mat.node_tree.nodes.new("ShaderNodeNewGeometry").outputs["Normal"], used.inputs["Normal"])
    assert "Occlusion" not in used.inputs
    # A twin built before the group is (a material edited in an older file) links to the new socket.
    plain = with_nodes(bpy.data.materials.new("Plain"))
    made = extension_module("addon.blender.nodes").materials.twin(plain, tree)
    assert made is not None and used.inputs["Occlusion"].default_value == 1.0
    bpy.data.materials.remove(made)
    # And the next projection, for a group no twin has met.
    tree.interface.remove(next(i for i in tree.interface.items_tree if i.name == "Occlusion"))
    assert "Occlusion" not in used.inputs
    assert project(bands=5) == {"FINISHED"}
    assert model_group(world) == tree and used.inputs["Occlusion"].default_value == 1.0
    assert used.outputs["Diffuse"].links[0].to_socket == bsdf.inputs["Base Color"] and used.inputs["Normal"].is_linked


def test_every_driver_is_a_simple_expression(extension):
    # Simple expressions are what Blender evaluates without Python, so with Auto Run off. numpy 2
    # prints its floats as 'np.float64(...)', which would make every SH coefficient read 0.
    common = extension_module("addon.blender.nodes").common
    assert common.driver_expression(np.float64(0.5)) == "v*0.5"
    assert common.driver_expression(np.float32(-2.0)) == "-v*2.0"
    world = environment_world(load_bundled("sunset"), name="Simple drivers", rotation=(0.1, 0.2, 0.3))
    from basis_lighting.addon.core.basis import shader_program
    coefficients = {"bands": 3 * len(shader_program.build(9).terms), "method": 0}
    for kw in ({"bands": 9}, {"method": "HAAR", "terms": 16, "face_size": "16"}):
        assert project(**kw) == {"FINISHED"}
        drivers = [fc.driver for fc in model_group(world).animation_data.drivers]  # the group is rebuilt in place
        assert len(drivers) == coefficients[next(iter(kw))] + 6 + 1  # coefficients, both turns, the strength
        for driver in drivers:
            assert driver.is_simple_expression and "np." not in driver.expression, driver.expression


def test_auto_size_stores_the_chosen_model(extension, hdris):
    from basis_lighting.addon.core.model import choose
    world = environment_world(load_bundled("forest"), name="Auto world")
    assert project(method="SH", auto=True, tolerance=0.01) == {"FINISHED"}
    group = world["basis_lighting"].to_dict()
    img, _ = pixels.sanitize(read_exr(hdris["forest"]))
    expected = choose.choose(img, method="SH", tolerance=0.01)
    assert group["method"] == "SH" and group["bands"] == expected.chosen.size
    assert group["error_rel_rms"] <= 0.01
    assert project(method="AUTO", tolerance=0.01) == {"FINISHED"}
    assert world["basis_lighting"]["error_rel_rms"] <= 0.01


def test_error_table_on_demand(extension, hdris):
    status = __import__("bl_ext.user_default.basis_lighting.ui.status", fromlist=["table_lines"])
    world = environment_world(load_bundled("forest"), name="Table world")
    assert status.table_lines(world) == []
    assert bpy.ops.basis_lighting.error_table() == {"FINISHED"}
    lines = status.table_lines(world)
    assert len(lines) == 10 + 8  # SH 1, 2, 3, 5 ... 17 bands and Haar k = 8 ... 1024
    three = next(line for line in lines if line.startswith("SH 3 bands"))
    # The same number the projection reports for 3 bands (both against the brute force).
    assert project(bands=3) == {"FINISHED"}
    assert three == f"SH 3 bands: {100 * world['basis_lighting']['error_rel_rms']:.2f} %"


def test_remove_and_toggle_preview_restore_own_materials(extension):
    from tests.blender.scene import preview_scene
    world = environment_world(load_bundled("forest"), name="Toggle world")
    assert project(bands=3) == {"FINISHED"}
    ball = preview_scene()
    own = with_nodes(bpy.data.materials.new("Own paint"))
    ball.data.materials.append(own)
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    preview = preview_material(world)
    assert ball.material_slots[0].material == preview
    assert bpy.ops.basis_lighting.toggle_preview() == {"FINISHED"}
    assert ball.material_slots[0].material == own  # real lighting, own material
    assert bpy.ops.basis_lighting.toggle_preview() == {"FINISHED"}
    assert ball.material_slots[0].material == preview
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}  # twice: still remembers "Own paint"
    assert bpy.ops.basis_lighting.remove_preview() == {"FINISHED"}
    assert ball.material_slots[0].material == own and "basis_lighting_materials" not in ball
    with pytest.raises(RuntimeError, match="No object in this scene has a Basis Lighting preview"):
        bpy.ops.basis_lighting.remove_preview()
