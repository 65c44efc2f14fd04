"""Helpers for tests under bpy: the built extension, worlds, a preview sphere, renders and what
they can be compared with."""
import contextlib
import os
import subprocess
import sys

import bpy
import numpy as np
import OpenImageIO as oiio

from basis_lighting.addon.blender import stage, versions
from basis_lighting.addon.core.record import storage
from tests.data import ROOT

MODULE = "bl_ext.user_default.basis_lighting"
BLENDER_EXT = os.path.join(bpy.utils.system_resource("SCRIPTS", path="addons_core/bl_pkg/cli"),
                           "blender_ext.py")


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def fp16_normal_budget(model, normals):
    """How far model(normals) can move when each normal component is off by half a float16 step.

    EEVEE stores its Normal pass as half floats (spacing 2^-12 near 0.5, seen in the pass), so
    the normals we reconstruct at are only that exact; the shader itself saw exact normals.
    """
    e0 = model(unit(normals))
    half_ulp = np.spacing(np.abs(normals).astype(np.float16)).astype(np.float64) / 2
    h = 1e-4
    return sum(np.abs(model(unit(normals + h * np.eye(3)[k])) - e0) / h * half_ulp[:, k : k + 1]
               for k in range(3))


PLATFORM = "linux_x64"  # the machines the suite runs on


def build_zips(out_dir):
    """{platform: zip path}: one zip per platform, as Blender's own tool builds them."""
    os.makedirs(out_dir, exist_ok=True)
    subprocess.run([sys.executable, BLENDER_EXT, "validate", ROOT], check=True)
    subprocess.run([sys.executable, BLENDER_EXT, "build", "--split-platforms", "--source-dir", ROOT,
                    "--output-dir", out_dir], check=True, stdout=subprocess.DEVNULL)
    return {f[:-4].rsplit("-", 1)[1]: os.path.join(out_dir, f) for f in os.listdir(out_dir) if f.endswith(".zip")}


def install_extension(out_dir):
    zip_path = build_zips(out_dir)[PLATFORM]
    result = bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                                      enable_on_install=True)
    assert result == {"FINISHED"}
    return zip_path


def with_nodes(data):
    """A new World or Material with its node tree, as the UI makes them on every line."""
    versions.node_tree(data)
    return data


def disable_extension():
    if MODULE in bpy.context.preferences.addons:
        bpy.ops.preferences.addon_disable(module=MODULE)


def environment_world(image, name="Test World", strength=1.0, projection="EQUIRECTANGULAR",
                      rotation=None):
    """A World with image -> Environment Texture [-> Mapping] -> Background, as a user builds it."""
    world = with_nodes(bpy.data.worlds.new(name))
    tree = world.node_tree
    background = tree.nodes["Background"]
    background.inputs["Strength"].default_value = strength
    env = tree.nodes.new("ShaderNodeTexEnvironment")
    env.image, env.projection = image, projection
    reroute = tree.nodes.new("NodeReroute")
    tree.links.new(env.outputs["Color"], reroute.inputs[0])
    tree.links.new(reroute.outputs[0], background.inputs["Color"])
    if rotation is not None:
        with_mapping(world).inputs["Rotation"].default_value = rotation
    bpy.context.scene.world = world
    return world


@contextlib.contextmanager
def reopened_without_auto_run(path):
    """Saves the session to path and reopens it with Auto Run Python Scripts disabled."""
    bpy.ops.wm.save_as_mainfile(filepath=path)
    prefs = bpy.context.preferences.filepaths
    prefs.use_scripts_auto_execute = False
    try:
        bpy.ops.wm.open_mainfile(filepath=path)
        yield
    finally:
        prefs.use_scripts_auto_execute = True


def load_bundled(name):
    folder = bpy.utils.system_resource("DATAFILES", path="studiolights/world")
    return bpy.data.images.load(os.path.join(folder, name + ".exr"), check_existing=True)


def preview_scene(size=96):
    """The extension's preview stage, set up to render exact linear values and normals."""
    scene = bpy.context.scene
    sphere = stage.build(scene, size)
    r = scene.render
    r.filter_size = 0.0
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure, scene.view_settings.gamma = 0.0, 1.0
    if hasattr(r.image_settings, "media_type"):  # 5.0 and later
        r.image_settings.media_type = "MULTI_LAYER_IMAGE"
    r.image_settings.file_format = "OPEN_EXR_MULTILAYER"
    r.image_settings.color_depth = "32"
    scene.view_layers[0].use_pass_normal = True
    return sphere


def look_along(camera, view, target=(0.0, 0.0, 0.0), distance=20.0, scale=None):
    """Points an orthographic camera along the unit direction `view` at `target`."""
    import mathutils
    view = mathutils.Vector(view).normalized()
    camera.location = mathutils.Vector(target) - distance * view
    camera.rotation_euler = view.to_track_quat("-Z", "Y").to_euler()
    if scale is not None:
        camera.data.ortho_scale = scale


def plane_facing(normal, location, size=1.0, name="Plane"):
    """A plane object whose face normal is `normal`, linked to the scene."""
    import mathutils
    bpy.ops.mesh.primitive_plane_add(size=size, location=location)
    plane = bpy.context.active_object
    plane.name = name
    plane.rotation_mode = "QUATERNION"
    plane.rotation_quaternion = mathutils.Vector((0.0, 0.0, 1.0)).rotation_difference(mathutils.Vector(normal))
    return plane


def select_only(*objects):
    for obj in bpy.context.scene.objects:
        obj.select_set(obj in objects)
    if objects:
        bpy.context.view_layer.objects.active = objects[0]


def camera_view(scene):
    """The unit direction an orthographic camera looks along (camera to scene)."""
    m = np.array(scene.camera.matrix_world)[:3, :3]
    return unit(-m[:, 2])


def white_diffuse_sphere():
    """The preview stage with a white Lambert sphere, set for a Cycles Diffuse Direct pass: the
    irradiance / pi at each pixel, ground truth for the world's lighting."""
    ball = preview_scene()
    mat = with_nodes(bpy.data.materials.new("White diffuse"))
    tree = mat.node_tree
    tree.nodes.remove(tree.nodes["Principled BSDF"])
    bsdf = tree.nodes.new("ShaderNodeBsdfDiffuse")  # Lambert: roughness 0
    bsdf.inputs["Color"].default_value = (1, 1, 1, 1)
    tree.links.new(bsdf.outputs[0], tree.nodes["Material Output"].inputs["Surface"])
    ball.data.materials.clear()
    ball.data.materials.append(mat)
    scene = bpy.context.scene
    scene.cycles.device, scene.cycles.samples, scene.cycles.seed = "CPU", 256, 1
    scene.cycles.use_denoising = False
    scene.view_layers[0].use_pass_diffuse_direct = True


def read_parts(path):
    """{channel name: (H, W) array} over every part of a multilayer EXR."""
    inp = oiio.ImageInput.open(path)
    assert inp, oiio.geterror()
    out, i = {}, 0
    while inp.seek_subimage(i, 0):
        spec = inp.spec()
        pixels = np.asarray(inp.read_image(i, 0, 0, spec.nchannels, oiio.FLOAT))
        for c, name in enumerate(spec.channelnames):
            out[name] = pixels[..., c]
        i += 1
    inp.close()
    return out


SHORT_PASS_NAMES = {"Diffuse Direct": "DiffDir", "Diffuse Indirect": "DiffInd"}  # as multilayer EXRs name passes before 5.0


def render(path, engine="EEVEE", passes=("Combined",)):
    """Renders the scene with EEVEE or CYCLES; returns {pass: (H, W, C)} and the covered-pixel mask."""
    scene = bpy.context.scene
    scene.render.engine = versions.EEVEE if engine == "EEVEE" else engine
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    parts = read_parts(path)
    out = {}
    for name in passes + ("Normal",):
        names = {name, SHORT_PASS_NAMES.get(name)}
        keys = sorted((k for k in parts if k.split(".")[-2] in names), key=lambda k: "RGBXYZ".find(k[-1]))
        out[name] = np.stack([parts[k] for k in keys if k[-1] != "A"], -1)
    alpha = parts["ViewLayer.Combined.A"]
    length = np.linalg.norm(out["Normal"], axis=-1)
    return out, (alpha > 0.999) & (length > 0.5)


def render_animation(path, seen):
    """Renders the scene's frames as an animation headless into `path` (frame_####), calling
    seen(scene) after each frame's render; {frame: what it returned}."""
    out = {}

    def record(scene, *_):
        out[scene.frame_current] = seen(scene)
    bpy.app.handlers.render_post.append(record)
    bpy.context.scene.render.filepath = path
    try:
        assert bpy.ops.render.render(animation=True) == {"FINISHED"}
    finally:
        bpy.app.handlers.render_post.remove(record)
    return out


def coefficients(world):
    return storage.sh_coefficients(world["basis_lighting"].to_dict())


def extension_module(name):
    """A module of the installed extension, e.g. "addon.blender.nodes"."""
    import importlib
    return importlib.import_module(f"{MODULE}.{name}")


def model_group(world):
    return extension_module("addon.blender.nodes").common.model_group(world)


def preview_material(world):
    return extension_module("addon.blender.nodes").preview.material(world)


def group_node(world):
    """The preview material's node of the world's group."""
    return next(n for n in preview_material(world).node_tree.nodes if n.type == "GROUP")


def clear_scene():
    for obj in list(bpy.context.scene.objects):
        if obj.type != "CAMERA":
            bpy.data.objects.remove(obj)


def with_mapping(world):
    """A Mapping node (Generated coordinates) turning the world's Environment Texture."""
    tree = world.node_tree
    coords, mapping = tree.nodes.new("ShaderNodeTexCoord"), tree.nodes.new("ShaderNodeMapping")
    tree.links.new(coords.outputs["Generated"], mapping.inputs["Vector"])
    tree.links.new(mapping.outputs["Vector"], next(n for n in tree.nodes if n.type == "TEX_ENVIRONMENT").inputs["Vector"])
    return mapping


def shadow_scene(hdri, name):
    """The issue's test scene under `hdri`: a 5 x 5 plane (65 x 65 vertices), a sphere resting on it
    and a subdivided monkey, seen from above at an angle by an orthographic camera."""
    clear_scene()
    world = environment_world(load_bundled(hdri), name=name)
    bpy.data.objects.remove(preview_scene(64))
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=64, y_subdivisions=64, size=5)
    plane = bpy.context.object
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.5, location=(-0.7, 0.3, 0.5), segments=48, ring_count=24)
    ball = bpy.context.object
    bpy.ops.object.shade_smooth()
    bpy.ops.mesh.primitive_monkey_add(size=1.0, location=(0.8, -0.2, 0.45), rotation=(0.5, 0.0, 0.6))
    monkey = bpy.context.object
    monkey.modifiers.new("Subdivision", "SUBSURF").levels = 2
    bpy.ops.object.modifier_apply(modifier="Subdivision")
    bpy.ops.object.shade_smooth()
    camera = bpy.context.scene.camera
    camera.data.type = "ORTHO"
    look_along(camera, (-1.0, 1.0, -1.1), scale=5.0)
    bpy.context.scene.eevee.taa_render_samples = 1
    select_only(plane, ball, monkey)
    return world, (plane, ball, monkey)
