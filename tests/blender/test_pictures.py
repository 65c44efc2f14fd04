"""Pictures, Export... and the panel's lines for each method (under bpy)."""
import json
import math

import bpy
import numpy as np
import OpenImageIO as oiio

from basis_lighting.addon.core.basis import irradiance, sh
from basis_lighting.addon.core.image import pixels
from basis_lighting.addon.core.record import maps
from tests.blender.scene import coefficients, environment_world, extension_module, load_bundled, with_nodes
from tests.data import read_exr
from tests.engines import babylon_irradiance
from tests.tolerances import FLOAT32_IMAGE


def pixel_directions(height):
    """World directions of lat-long pixel centres, top row first, from the Cycles mapping."""
    v = 1.0 - (np.arange(height) + 0.5) / height
    u = (np.arange(2 * height) + 0.5) / (2 * height)
    el, phi = math.pi * (v - 0.5), 2 * math.pi * (0.5 - u)
    el, phi = np.meshgrid(el, phi, indexing="ij")
    return np.stack([np.cos(el) * np.cos(phi), np.cos(el) * np.sin(phi), np.sin(el)], -1)


def image_rgb(image):
    """An image's pixels as (H, W, 3), top row first."""
    w, h = image.size
    buf = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(buf)
    return buf.reshape(h, w, 4)[::-1, :, :3]


def true_irradiance(hdri, dirs, matrix=np.eye(3), strength=1.0):
    """Brute force over every pixel of the file (read by OpenImageIO): the independent truth."""
    from basis_lighting.addon.core.image import sphere
    img, _ = pixels.sanitize(read_exr(hdri))
    src, w = sphere.equirect_grid(*img.shape[:2])
    e = irradiance.brute_force(src.reshape(-1, 3) @ matrix, img, w, dirs.reshape(-1, 3))
    return strength * e.reshape(dirs.shape)


def test_pictures_of_an_sh_model(extension, hdris):
    world = environment_world(load_bundled("forest"), name="Pictured SH")
    assert bpy.ops.basis_lighting.project_world(bands=3) == {"FINISHED"}
    status = extension_module("ui.status")
    assert status.picture_thumbnails(world) == []
    assert bpy.ops.basis_lighting.make_pictures(height=32) == {"FINISHED"}
    found = extension_module("addon.blender.pictures").find(world)
    assert sorted(found) == ["error", "error shown", "irradiance", "irradiance shown", "radiance", "radiance shown"]
    assert all(tuple(im.size) == (64, 32) for im in found.values())
    d = pixel_directions(32)
    c = coefficients(world)
    np.testing.assert_allclose(image_rgb(found["radiance"]), (sh.evaluate(d.reshape(-1, 3), 3) @ c).reshape(d.shape),
                               **FLOAT32_IMAGE)
    model = irradiance.evaluate(c, d.reshape(-1, 3)).reshape(d.shape)
    np.testing.assert_allclose(image_rgb(found["irradiance"]), model, **FLOAT32_IMAGE)
    truth = true_irradiance(hdris["forest"], d)
    lum = truth @ pixels.LUMINANCE
    expected = (model - truth) / np.maximum(lum, 1e-3 * lum.mean())[..., None]
    # The picture's truth is the image merged into 16k blocks, the test's all 512k pixels:
    # measured 0.8 % of the true luminance apart at worst (the darkest normals), 0.04 % RMS,
    # where the errors themselves reach 30 %; the bounds leave room for other HDRI content.
    diff = image_rgb(found["error"]) - expected
    assert np.abs(diff).max() < 0.02 and np.sqrt(np.mean(diff ** 2)) < 0.002
    assert [label for label, _ in status.picture_thumbnails(world)] == ["Radiance", "Irradiance", "Error"]


def test_pictures_of_a_haar_model_and_regeneration(extension):
    world = environment_world(load_bundled("city"), name="Pictured Haar")
    assert bpy.ops.basis_lighting.project_world(method="HAAR", terms=64, face_size="32") == {"FINISHED"}
    assert bpy.ops.basis_lighting.make_pictures(height=16) == {"FINISHED"}
    pictures = extension_module("addon.blender.pictures")
    group = world["basis_lighting"].to_dict()
    d = pixel_directions(16)
    got = image_rgb(pictures.find(world)["irradiance"])
    np.testing.assert_allclose(got, maps.irradiance_at(group, d.reshape(-1, 3)).reshape(d.shape),
                               **FLOAT32_IMAGE)
    # Edited terms: the panel says the pictures are stale; made again from the stored terms
    # alone, the same images are updated.
    status = extension_module("ui.status")
    stale = "Pictures show an earlier projection: Make Pictures to refresh them"
    assert stale not in status.picture_lines(world)
    images = pictures.find(world)
    world["basis_lighting"]["haar_rgb"] = [2 * v for v in group["haar_rgb"]]
    assert stale in status.picture_lines(world)
    assert bpy.ops.basis_lighting.make_pictures(height=16) == {"FINISHED"}
    assert stale not in status.picture_lines(world)
    again = pictures.find(world)
    assert again == images  # the same images, updated
    np.testing.assert_allclose(image_rgb(again["irradiance"]), 2 * got, **FLOAT32_IMAGE)


def test_export_every_format(extension, hdris, tmp_path):
    # A turned, brightened world: the exports and the error map must see it as the projection did.
    world = environment_world(load_bundled("forest"), name="Exported", strength=2.0, rotation=(0.0, 0.0, math.pi / 2))
    assert bpy.ops.basis_lighting.project_world(bands=3) == {"FINISHED"}
    group = world["basis_lighting"].to_dict()
    base = str(tmp_path / "forest")
    for kind in ("JSON", "GLTF", "THREEJS", "FILAMENT", "KTX", "EXR"):
        assert bpy.ops.basis_lighting.export(filepath=base + ".json", kind=kind) == {"FINISHED"}
    assert json.loads(open(base + ".json").read()) == json.loads(json.dumps(group))
    d_yup = np.random.default_rng(3).normal(size=(200, 3))
    d_yup /= np.linalg.norm(d_yup, axis=1, keepdims=True)
    blender = np.stack([d_yup[:, 0], -d_yup[:, 2], d_yup[:, 1]], -1)
    np.testing.assert_allclose(babylon_irradiance(json.load(open(base + ".gltf")), d_yup),
                               irradiance.evaluate(coefficients(world), blender), **FLOAT32_IMAGE)
    assert len(open(base + ".sh.txt").read().splitlines()) == 9
    assert open(base + "_ibl.ktx", "rb").read(12) == b"\xabKTX 11\xbb\r\n\x1a\n"  # Filament reads it: test_consumers
    assert json.load(open(base + ".lightprobe.json"))["object"]["type"] == "LightProbe"
    inp = oiio.ImageInput.open(base + ".error.exr")
    assert json.loads(inp.spec().getattribute("basis_lighting"))["sh"] == group["sh"]
    error = np.asarray(inp.read_image(oiio.FLOAT))
    d = pixel_directions(error.shape[0])
    error, d = error[::8, ::8], d[::8, ::8]  # 512 of its pixels: the full-size truth is slow
    model = irradiance.evaluate(coefficients(world), d.reshape(-1, 3)).reshape(d.shape)

    def relative(truth):
        lum = truth @ pixels.LUMINANCE
        return (model - truth) / np.maximum(lum, 1e-3 * lum.mean())[..., None]

    # The world as the projection saw it: image direction = Rz(90) world direction, doubled.
    turned = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    expected = relative(true_irradiance(hdris["forest"], d, turned, 2.0))
    assert np.sqrt(np.mean((error - expected) ** 2)) < 0.002  # coarsened truth, as above
    assert np.sqrt(np.mean((error - relative(true_irradiance(hdris["forest"], d))) ** 2)) > 0.1  # unturned


def test_panel_lines_for_each_method(extension):
    status = extension_module("ui.status")
    world = environment_world(load_bundled("sunset"), name="Methods world")
    assert bpy.ops.basis_lighting.project_world(method="HAAR", terms=64, face_size="32") == {"FINISHED"}
    assert status.status_lines(world)[1] == "Model: Haar, 64 terms on 6x32x32, rule Irradiance"
    assert bpy.ops.basis_lighting.project_world(method="AUTO", tolerance=0.02) == {"FINISHED"}
    lines = status.status_lines(world)
    group = world["basis_lighting"]
    assert lines[1].startswith("Model: SH" if group["method"] == "SH" else "Model: Haar")
    assert float(lines[2].split(":")[1].split("%")[0]) <= 2.0  # the tolerance it met
    no_env = with_nodes(bpy.data.worlds.new("No texture"))
    no_env.node_tree.nodes["Background"].inputs["Color"].default_value = (0.2, 0.3, 0.4, 1)
    assert status.status_lines(no_env) == ["Source: the Background colour (0.2, 0.3, 0.4), strength 1",
                                           "Not projected yet"]


def test_pictures_as_seen_are_blenders_own_view_and_the_colour_map(extension, tmp_path):
    world = environment_world(load_bundled("sunrise"), name="Seen")
    assert bpy.ops.basis_lighting.project_world(bands=3) == {"FINISHED"}
    scene = bpy.context.scene
    scene.view_settings.view_transform, scene.view_settings.look = "AgX", "None"
    scene.view_settings.exposure, scene.view_settings.gamma = -1.0, 1.0
    assert bpy.ops.basis_lighting.make_pictures(height=32) == {"FINISHED"}
    found = extension_module("addon.blender.pictures").find(world)
    shown = found["radiance shown"]
    assert shown.name == "Basis Lighting radiance AgX (Seen)" and not shown.is_float

    # Blender's own view transform: the float picture saved as a render is saved through it.
    settings = scene.render.image_settings
    if hasattr(settings, "media_type"):  # 5.0 and later: a PNG is an image, not a multilayer one
        settings.media_type = "IMAGE"
    settings.file_format, settings.color_mode, settings.color_depth = "PNG", "RGB", "8"
    path = str(tmp_path / "blender.png")
    found["radiance"].save_render(path, scene=scene)
    blender = np.asarray(oiio.ImageInput.open(path).read_image(oiio.UINT8), np.int64)[..., :3]
    ours = np.round(image_rgb(shown) * 255).astype(np.int64)
    assert np.abs(ours - blender).max() <= 1  # one byte: the same OCIO transform, rounded apart

    error = found["error shown"]
    limit = error["basis_lighting_shown"]["range"]
    assert error.name == f"Basis Lighting error \u00b1{100 * limit:g} % (Seen)"
    lines = extension_module("ui.status").picture_lines(world)
    assert f"Error colour map \u00b1{100 * limit:g} %: blue too dark, red too bright" in lines
