"""Blender's own glTF exporter and importer with the extension enabled: File > Export > glTF 2.0
carries the world's light (EXT_lights_image_based), and File > Import turns it back into a world.
What reads the exports is the engines' own code: the Khronos validator, Babylon.js's glTF loader,
three.js's GLTFLoader, and Blender's importer."""
import json
import math

import bpy
import numpy as np
import pytest

from basis_lighting.addon.core.basis import irradiance
from basis_lighting.addon.core.image import sphere
from basis_lighting.addon.core.record import exports
from tests.blender.scene import (clear_scene, coefficients, environment_world, extension_module, load_bundled,
                                 shadow_scene, with_mapping)
from tests.engines import node, sh9_terms

# Babylon's harmonics through its own code, float64 on our float64 coefficients: 0.1 % is loose
# and catches any sign, axis, scale or order slip (as tests/core/test_consumers.py).
ENGINE = 1e-3
# The glTF's JSON holds the coefficients as decimal float64: a round trip keeps them to float32.
FLOAT32 = 1e-6
# The imported Background is the specular level 0 as RGBD bytes (8 bits in gamma 2.2: up to 1.5 % a
# texel, unbiased, so it averages out over the sphere) resampled energy-exactly from 128^2 faces:
# its own 3-band irradiance agrees with the stored model to well within 1 % (0.06 % measured).
BACKGROUND = 0.01


def _export(path, **options):
    if path.endswith(".gltf"):  # the embedded format the loaders read as one data: document
        bpy.context.preferences.addons["io_scene_gltf2"].preferences.allow_embedded_format = True
        options.setdefault("export_format", "GLTF_EMBEDDED")
    assert bpy.ops.export_scene.gltf(filepath=path, **options) == {"FINISHED"}
    return path


def babylon_irradiance(path, d_yup):
    """Irradiance at Y-up directions as Babylon's loader reads the file: its PBR shader's pre-scaled
    harmonics give E / pi in the scene's frame (right-handed, so the glTF's axes)."""
    got = node("babylon.mjs", path, "right-handed")
    return math.pi * sh9_terms(d_yup) @ np.asarray(got["harmonics"]), got


def _document(path):
    with open(path) as f:
        return json.load(f)


@pytest.fixture
def forest_scene(extension):
    world, meshes = shadow_scene("forest", "Forest")
    assert bpy.ops.basis_lighting.project_world(bands=3) == {"FINISHED"}
    return world, meshes


def test_blenders_exporter_writes_the_light_the_engines_read(forest_scene, tmp_path):
    world, meshes = forest_scene
    gltf = _export(str(tmp_path / "scene.gltf"))
    glb = _export(str(tmp_path / "scene.glb"))
    doc = _document(gltf)
    assert exports.EXT in doc["extensionsUsed"] and exports.EXT not in doc.get("extensionsRequired", [])
    scene = doc["scenes"][doc.get("scene", 0)]
    assert scene["extensions"][exports.EXT] == {"light": 0}
    light = doc["extensions"][exports.EXT]["lights"][0]
    assert all(0 <= i < len(doc["images"]) for mip in light["specularImages"] for i in mip)
    for path in (gltf, glb):
        issues = node("validate.mjs", path)
        assert issues["numErrors"] == 0, issues["messages"][:5]

    # Babylon: the meshes and the light together, the light's harmonics those of the stored model.
    d = sphere.fibonacci(100)
    babylon, got = babylon_irradiance(gltf, d)
    counts = {obj.name: len(obj.data.vertices) for obj in meshes}
    assert set(got["meshes"]) >= set(counts), got["meshes"]
    want = irradiance.evaluate(coefficients(world), d @ exports.Y_UP.T)
    np.testing.assert_allclose(babylon, want, atol=ENGINE * np.abs(want).max())
    assert got["size"] == exports.SPECULAR_SIZE

    # three.js's GLTFLoader reads the same file's meshes (glTF splits vertices at seams: at least as many).
    three = node("shadows.mjs", gltf)
    for name, count in counts.items():
        assert three[name + ":count"] >= count


def test_the_checkbox_and_a_world_without_a_model(forest_scene, tmp_path):
    world, _ = forest_scene
    bpy.context.scene.basis_lighting_gltf_light = False
    assert exports.EXT not in _document(_export(str(tmp_path / "off.gltf"))).get("extensionsUsed", [])
    bpy.context.scene.basis_lighting_gltf_light = True
    del world["basis_lighting"]  # no stored model: the scene exports as Blender's exporter alone writes it
    doc = _document(_export(str(tmp_path / "none.gltf")))
    assert exports.EXT not in doc.get("extensionsUsed", []) and len(doc["meshes"]) == 3


def test_a_missing_image_exports_the_meshes_and_says_why(forest_scene, tmp_path):
    world, _ = forest_scene
    image = next(n for n in world.node_tree.nodes if n.type == "TEX_ENVIRONMENT").image
    image.filepath = str(tmp_path / "gone.exr")
    doc = _document(_export(str(tmp_path / "missing.gltf")))
    assert exports.EXT not in doc.get("extensionsUsed", []) and len(doc["meshes"]) == 3
    assert world["basis_lighting"]["sh"]  # the stored model is untouched


def _import(path):
    before = set(bpy.data.worlds)
    assert bpy.ops.import_scene.gltf(filepath=path) == {"FINISHED"}
    (world,) = set(bpy.data.worlds) - before
    assert bpy.context.scene.world == world
    return world


@pytest.mark.parametrize("bands", [3, 5])
def test_round_trip_through_blenders_importer(extension, tmp_path, bands):
    world, _ = shadow_scene("sunrise", "Sunrise")
    assert bpy.ops.basis_lighting.project_world(bands=bands) == {"FINISHED"}
    path = _export(str(tmp_path / "sunrise.glb"))
    stored = coefficients(world)
    clear_scene()
    imported = _import(path)
    group = imported["basis_lighting"].to_dict()
    assert group["method"] == "SH" and group["bands"] == 3  # what glTF carries: bands 0-2, the rest is lost
    np.testing.assert_allclose(coefficients(imported), stored[:9], atol=FLOAT32 * np.abs(stored).max())
    assert len(bpy.context.scene.objects) >= 3  # the meshes came too

    # The preview works at once, and nothing says the world changed since its model.
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    inputs = extension_module("addon.blender.inputs")
    assert not inputs.changed(imported, group["inputs"], inputs.digests(imported))

    # The Background matches the model: projected again, its irradiance is the stored one's.
    before = coefficients(imported)
    assert bpy.ops.basis_lighting.project_world(bands=3) == {"FINISHED"}
    d = sphere.fibonacci(200)
    want = irradiance.evaluate(before, d)
    got = irradiance.evaluate(coefficients(imported), d)
    rms = np.sqrt(np.mean((got - want) ** 2)) / np.sqrt(np.mean(want ** 2))
    print(f"imported Background against its stored model: {100 * rms:.2f} % RMS")
    assert rms < BACKGROUND


def test_a_haar_model_travels_as_its_sh_projection(extension, tmp_path):
    clear_scene()
    world = environment_world(load_bundled("studio"), name="Studio")
    assert bpy.ops.basis_lighting.project_world(method="HAAR", terms=128) == {"FINISHED"}
    bpy.ops.mesh.primitive_cube_add()
    path = _export(str(tmp_path / "studio.glb"))
    want = exports.radiance_sh9(world["basis_lighting"].to_dict(), np.eye(3))
    clear_scene()
    imported = _import(path)
    assert imported["basis_lighting"]["method"] == "SH"
    np.testing.assert_allclose(coefficients(imported), want, atol=FLOAT32 * np.abs(want).max())


def test_the_exporters_panel_has_the_checkbox_while_enabled(extension):
    from io_scene_gltf2 import exporter_extension_layout_draw
    draw = extension_module("addon.blender.gltf_io").draw_export
    assert draw in exporter_extension_layout_draw.values()
    assert bpy.context.scene.basis_lighting_gltf_light  # on by default


def test_a_world_turned_since_its_projection_exports_as_the_preview_shows_it(extension, tmp_path):
    # SH turns exactly and live: the Mapping turned after projecting, nothing projected again.
    world, _ = shadow_scene("sunrise", "Turned")
    mapping = with_mapping(world)
    assert bpy.ops.basis_lighting.project_world(bands=3) == {"FINISHED"}
    stored = coefficients(world)
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(90))
    # The image looked up at Rz(90) d: the light seen along d is the stored light along Rz(90) d.
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    d = sphere.fibonacci(100)  # Y-up, as Babylon reads the file
    blender = d @ exports.Y_UP.T
    want = irradiance.evaluate(stored, blender @ turn.T)
    babylon, _ = babylon_irradiance(_export(str(tmp_path / "turned.gltf")), d)
    np.testing.assert_allclose(babylon, want, atol=ENGINE * np.abs(want).max())
    assert np.abs(irradiance.evaluate(stored, blender) - want).max() > 0.1 * np.abs(want).max()  # the turn matters


def test_the_export_buttons_gltf_imports_too(extension, tmp_path):
    # Another writer of the same extension: the Export button's .gltf (the core's own writer, one node,
    # its images inline) rather than Blender's exporter. No other tool writes EXT_lights_image_based
    # that the suite can run (Babylon's serializer has no writer for it).
    clear_scene()
    world = environment_world(load_bundled("forest"), name="Button")
    assert bpy.ops.basis_lighting.project_world(bands=3) == {"FINISHED"}
    base = str(tmp_path / "forest")
    assert bpy.ops.basis_lighting.export(filepath=base + ".json", kind="GLTF") == {"FINISHED"}
    stored = coefficients(world)
    imported = _import(base + ".gltf")
    np.testing.assert_allclose(coefficients(imported), stored, atol=FLOAT32 * np.abs(stored).max())
