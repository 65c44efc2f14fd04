"""Every world lights the preview: node trees other than one Environment Texture are rendered by
Cycles into a lat-long image, checked against brute force, analytic values and Cycles itself."""
import math
import os
import time

import bpy
import numpy as np
import pytest

from basis_lighting.addon.core.basis import irradiance, projection
from basis_lighting.addon.core.image import pixels, sphere
from basis_lighting.addon.core.model import metrics, reference
from basis_lighting.addon.core.record import maps
from tests.blender.scene import (coefficients, environment_world, extension_module, load_bundled,
                                 render, unit, white_diffuse_sphere, with_nodes)
from tests.data import read_exr, write_image
from tests.tolerances import FLOAT32_VALUE, SAME_SH

# The bound on the evaluated image: its irradiance within 0.5 % RMS of brute-force truth.
EVALUATION = 5e-3
# The median of Cycles' Diffuse Direct over the evaluated image's brute-force irradiance: noise
# averages out over ~5,000 pixels, so a bias in axes or scale shows above 0.5 % (as for HDRIs).
CYCLES_BIAS = 5e-3
# Cycles' own noise at 256 samples on the 96 x 96 sphere: 0.8-3.4 % RMS measured over the sky types,
# with and without a sun; a sun lost by the evaluation shows as 28 %.
CYCLES_NOISE = 0.05
# A Haar model with all its terms is the image resampled into its cube: energy-exact, with the
# irradiance map's own sampling on top: 0.04 % measured here.
HAAR_CUBE = 2e-3


def project(**kw):
    return bpy.ops.basis_lighting.project_world(**kw)


def world_of(build, name="Node tree"):
    """A new World whose node tree `build(tree, background)` sets up, made the scene's world."""
    world = with_nodes(bpy.data.worlds.new(name))
    build(world.node_tree, world.node_tree.nodes["Background"])
    bpy.context.scene.world = world
    return world


def environment(tree, name):
    node = tree.nodes.new("ShaderNodeTexEnvironment")
    node.image = load_bundled(name)
    return node


def evaluated(world):
    """The lat-long image the extension renders for the world."""
    return extension_module("addon.blender.evaluate").radiance(world)[0]


def irradiance_of(rgb, normals):
    return reference.reference(pixels.sanitize(rgb)[0], "EQUIRECTANGULAR", normals=normals)[1]


def test_evaluation_reproduces_an_hdri_with_its_sun(extension, hdris):
    """The render path on a world whose truth is known: forest's pixels, sun included."""
    world = environment_world(load_bundled("forest"))
    rgb = evaluated(world)
    normals = sphere.fibonacci(400)
    truth = irradiance_of(read_exr(hdris["forest"]), normals)
    assert metrics.errors(irradiance_of(rgb, normals), truth)["rel_rms"] < EVALUATION
    # The axes are Cycles' own: the same image turned 180 degrees is far off.
    assert metrics.errors(irradiance_of(rgb[:, ::-1], normals), truth)["rel_rms"] > 0.2
    # Nothing the render used is left behind in the file.
    assert len(bpy.data.scenes) == 1 and "Basis Lighting evaluation" not in bpy.data.cameras
    assert not any(w.name.startswith(world.name + ".") for w in bpy.data.worlds)


def test_two_mixed_hdris(extension, hdris):
    def build(tree, background):
        second = tree.nodes.new("ShaderNodeBackground")
        mix = tree.nodes.new("ShaderNodeMixShader")
        mix.inputs["Fac"].default_value = 0.25
        tree.links.new(environment(tree, "forest").outputs["Color"], background.inputs["Color"])
        tree.links.new(environment(tree, "sunset").outputs["Color"], second.inputs["Color"])
        second.inputs["Strength"].default_value = 2.0
        tree.links.new(background.outputs[0], mix.inputs[1])
        tree.links.new(second.outputs[0], mix.inputs[2])
        tree.links.new(mix.outputs[0], tree.nodes["World Output"].inputs["Surface"])
    world = world_of(build, "Mixed")
    assert "rendered by Cycles" in extension_module("ui.status").status_lines(world)[0]
    assert project(bands=9) == {"FINISHED"}
    truth = 0.75 * read_exr(hdris["forest"]) + 0.25 * 2.0 * read_exr(hdris["sunset"])
    check_model(world, truth, 9)
    # Haar reads the same rendered image: with every term of a 6 x 32 x 32 cube kept, its map's
    # irradiance is the cube's, within HAAR_CUBE of the true image's.
    assert project(method="HAAR", terms=6 * 32 * 32, face_size="32") == {"FINISHED"}
    normals = sphere.fibonacci(400)
    got = maps.irradiance_at(world["basis_lighting"].to_dict(), normals)
    assert metrics.errors(got, irradiance_of(truth, normals))["rel_rms"] < HAAR_CUBE


def check_model(world, truth_rgb, bands):
    """The stored model against the same model projected from the true image: only the
    evaluation differs, within EVALUATION at 400 normals."""
    normals = sphere.fibonacci(400)
    expected = irradiance.evaluate(projection.project_equirect(pixels.sanitize(truth_rgb)[0], bands), normals)
    got = irradiance.evaluate(coefficients(world), normals)
    assert metrics.errors(got, expected)["rel_rms"] < EVALUATION


def test_an_exposure_and_gamma_graded_hdri(extension, hdris):
    def build(tree, background):
        gamma = tree.nodes.new("ShaderNodeGamma")
        gamma.inputs["Gamma"].default_value = 1.2
        env = environment(tree, "sunset")
        env.interpolation = "Closest"  # the power of interpolated pixels is not the power of pixels
        tree.links.new(env.outputs["Color"], gamma.inputs["Color"])
        tree.links.new(gamma.outputs[0], background.inputs["Color"])
        background.inputs["Strength"].default_value = 0.5
    world = world_of(build, "Graded")
    assert project(bands=5) == {"FINISHED"}
    check_model(world, 0.5 * np.maximum(read_exr(hdris["sunset"]), 0) ** 1.2, 5)


def test_light_path_backplate_is_not_what_lights(extension):
    # Red for camera rays, blue for every other ray: what lights a diffuse object is blue.
    def build(tree, background):
        red = tree.nodes.new("ShaderNodeBackground")
        red.inputs["Color"].default_value = (1, 0, 0, 1)
        background.inputs["Color"].default_value = (0, 0, 1, 1)
        mix, path = tree.nodes.new("ShaderNodeMixShader"), tree.nodes.new("ShaderNodeLightPath")
        tree.links.new(path.outputs["Is Camera Ray"], mix.inputs["Fac"])
        tree.links.new(background.outputs[0], mix.inputs[1])
        tree.links.new(red.outputs[0], mix.inputs[2])
        tree.links.new(mix.outputs[0], tree.nodes["World Output"].inputs["Surface"])
    world = world_of(build, "Backplate")
    assert project(bands=3) == {"FINISHED"}
    c = coefficients(world)
    # FLOAT32_VALUE is relative: Cycles films a constant 1.0 as 1.0000005 here (4.8e-7, 8 float32 steps).
    np.testing.assert_allclose(c[0], [0, 0, math.sqrt(4 * math.pi)], rtol=FLOAT32_VALUE, atol=FLOAT32_VALUE)
    np.testing.assert_allclose(c[1:], 0, atol=FLOAT32_VALUE)
    # The world itself is untouched: its Light Path still feeds the mix.
    assert world.node_tree.nodes["Light Path"].outputs["Is Camera Ray"].is_linked


def sky_types():
    return [item.identifier for item in bpy.types.ShaderNodeTexSky.bl_rna.properties["sky_type"].enum_items]


def sky_cases():
    """Every sky type of the line at the default sun, and the sun discs also at 0.05 degrees:
    far smaller than a pixel, so that the first render's samples may all miss it and only the
    node's own sun position finds it."""
    kinds = sky_types()
    small = [(k, 0.05) for k in kinds if k not in {"PREETHAM", "HOSEK_WILKIE"}]  # these have no disc
    return [(k, None) for k in kinds] + small


@pytest.mark.parametrize("sky_type, sun_size", sky_cases(),
                         ids=[f"{k}{'' if s is None else f' sun {s} deg'}" for k, s in sky_cases()])
def test_sky_texture_against_a_cycles_white_sphere(extension, sky_type, sun_size, tmp_path):
    def build(tree, background):
        sky = tree.nodes.new("ShaderNodeTexSky")
        sky.sky_type = sky_type
        if hasattr(sky, "sun_elevation"):
            sky.sun_elevation = math.radians(25)
        if sun_size is not None:
            sky.sun_size = math.radians(sun_size)
        tree.links.new(sky.outputs[0], background.inputs["Color"])
        background.inputs["Strength"].default_value = 0.1
    world = world_of(build, f"Sky {sky_type}")
    white_diffuse_sphere()
    passes, mask = render(str(tmp_path / "cycles.exr"), engine="CYCLES", passes=("Diffuse Direct",))
    normals = unit(passes["Normal"][mask].astype(np.float64))
    cycles = passes["Diffuse Direct"][mask]
    truth = irradiance_of(evaluated(world), normals) / math.pi
    ratio, rms = np.median(cycles / truth, axis=0), metrics.errors(truth, cycles)["rel_rms"]
    print(f"\n{sky_type}: Cycles / evaluated {ratio}, rel RMS {rms:.4f}")
    np.testing.assert_allclose(ratio, 1.0, atol=CYCLES_BIAS)
    assert rms < CYCLES_NOISE
    assert project(bands=9) == {"FINISHED"}
    assert world["basis_lighting"]["source"] == f"World '{world.name}' (rendered)"
    render_s = world["basis_lighting"]["render_time_s"]
    assert extension_module("ui.status").status_lines(world)[-1].endswith(
        f", after a {render_s:.2f} s Cycles render of the world")


def shader_on_surface(tree, background):
    bsdf = tree.nodes.new("ShaderNodeBsdfDiffuse")
    bsdf.name = "Lambert"
    tree.links.new(bsdf.outputs[0], tree.nodes["World Output"].inputs["Surface"])


def volume_only(tree, background):
    out = tree.nodes["World Output"]
    tree.links.remove(out.inputs["Surface"].links[0])
    tree.links.new(tree.nodes.new("ShaderNodeVolumePrincipled").outputs[0], out.inputs["Volume"])


def glossy_rays(tree, background):
    path = tree.nodes.new("ShaderNodeLightPath")
    path.name = "Rays"
    tree.links.new(path.outputs["Is Glossy Ray"], background.inputs["Strength"])


def missing_image(tree, background):
    env = tree.nodes.new("ShaderNodeTexImage")
    env.image = bpy.data.images.new("gone", 4, 2, float_buffer=True)
    env.image.source, env.image.filepath = "FILE", "/nonexistent/sky.exr"
    gamma = tree.nodes.new("ShaderNodeGamma")
    tree.links.new(env.outputs["Color"], gamma.inputs["Color"])
    tree.links.new(gamma.outputs[0], background.inputs["Color"])


@pytest.mark.parametrize("build, match", [
    (shader_on_surface, "the 'Lambert' node lights the Surface"),
    (volume_only, "has only a Volume"),
    (glossy_rays, "the Light Path node 'Rays' uses 'Is Glossy Ray'"),
    (missing_image, "file not found: /nonexistent/sky.exr"),
], ids=["BSDF on the Surface", "volume only", "glossy-ray trick", "missing image"])
def test_worlds_that_cannot_be_projected_say_why_and_keep_the_model(extension, build, match):
    world = environment_world(load_bundled("city"), name="Keeps its coefficients")
    assert project(bands=3) == {"FINISHED"}
    before = world["basis_lighting"].to_dict()
    tree = world.node_tree
    for link in list(tree.links):
        tree.links.remove(link)
    tree.links.new(tree.nodes["Background"].outputs[0], tree.nodes["World Output"].inputs["Surface"])
    build(tree, tree.nodes["Background"])
    with pytest.raises(RuntimeError, match=match):
        project(bands=3)
    assert world["basis_lighting"].to_dict() == before
    assert match in extension_module("ui.status").status_lines(world)[0]


def test_a_sky_edit_is_followed(extension):
    """Auto Update treats a procedural world like any other: the sun moves, the model follows."""
    def build(tree, background):
        tree.links.new(tree.nodes.new("ShaderNodeTexSky").outputs[0], background.inputs["Color"])
        background.inputs["Strength"].default_value = 0.1
    world = world_of(build, "Moving sun")
    assert project(bands=3) == {"FINISHED"}
    before = coefficients(world)
    sky = next(n for n in world.node_tree.nodes if n.type == "TEX_SKY")
    sky.sun_rotation += math.radians(90)
    updater = extension_module("addon.blender.auto_update")
    assert updater.stale(world) == ["nodes"]
    updater.flush()  # rendered by Cycles in a process of its own, in the background job
    assert updater.stale(world) == []
    assert world["basis_lighting"]["render_time_s"] > 0
    # The same pixels as a render in this process: Cycles is deterministic at a fixed seed.
    here = extension_module("addon.blender.world").read_world(world)
    np.testing.assert_allclose(coefficients(world), projection.project_equirect(here.pixels, 3), **SAME_SH)
    # Turning the sun a quarter about Z turns the 3-band model's linear lobe with it.
    after = coefficients(world)
    # The m = 0 terms stay, to the render's pixel grid (a turned sun lands differently on it: 0.5 %
    # bounds that, the evaluation's own budget); the m = +-1 lobe must move by far more.
    np.testing.assert_allclose(after[[0, 2, 6]], before[[0, 2, 6]], rtol=5e-3)
    assert np.linalg.norm(after[[1, 3]] - before[[1, 3]]) > 0.1 * np.linalg.norm(before[[1, 3]])


def test_a_background_render_can_be_cancelled(extension):
    world = world_of(lambda tree, background: tree.links.new(tree.nodes.new("ShaderNodeTexSky").outputs[0],
                                                              background.inputs["Color"]), "Cancelled sky")
    projecting = extension_module("addon.blender.projecting")
    reading = projecting.read(world, background=True)
    assert reading.light.pixels is None  # nothing rendered on this thread
    folder = reading.light.pending.folder
    job = projecting.start(reading, {"method": "SH", "bands": 3})
    time.sleep(0.5)  # the other process is starting
    job.cancel()
    assert job.wait(timeout=30)  # liveness: the process is killed, not waited for
    assert job.cancelled and job.result is None
    assert not os.path.exists(folder)  # its temporary .blend and image are gone


def test_a_rendered_worlds_image_files_are_checked_in_the_job(extension, tmp_path):
    # A graded HDRI needs a render; its file is decoded whole to check it, which at 4k would
    # block Blender's thread for 0.2-0.7 s, so the background job does it, and a broken file
    # fails the job by name with nothing left behind.
    path = write_image(tmp_path / "cut.exr", np.random.default_rng(2).random((64, 128, 3), np.float32))
    with open(path, "r+b") as f:
        f.truncate(os.path.getsize(path) // 2)
    image = bpy.data.images.load(path)

    def graded(tree, background):
        env = tree.nodes.new("ShaderNodeTexEnvironment")
        env.image = image
        gamma = tree.nodes.new("ShaderNodeGamma")
        tree.links.new(env.outputs[0], gamma.inputs[0])
        tree.links.new(gamma.outputs[0], background.inputs["Color"])
    world = world_of(graded, "Graded, cut short")
    projecting = extension_module("addon.blender.projecting")
    reading = projecting.read(world, background=True)
    assert reading.light.pixels is None and not image.has_data  # nothing decoded on this thread
    folder = reading.light.pending.folder
    job = projecting.start(reading, {"method": "SH", "bands": 3})
    assert job.wait(timeout=60)
    assert "Image 'cut.exr' could not be loaded: truncated or corrupt" in str(job.error)
    assert not os.path.exists(folder)
