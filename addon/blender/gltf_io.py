"""Blender's own glTF exporter and importer carry the world's light as EXT_lights_image_based,
through their user-extension hooks: each asks every enabled add-on's module for a
glTF2ExportUserExtension or glTF2ImportUserExtension class (the extension's __init__ names
these), and the exporter's panel draws draw_export.

Export: each exported scene whose world has a stored model (and the panel's checkbox on) gets
the light exports.ibl_light makes, as the Export button's glTF has it: the model's irradiance and
the world's radiance prefiltered into specular mips. Import: a scene's light becomes a new world
with a Background of the specular level 0 and the light's 9 coefficients stored as a 3-band SH
model, so the preview works at once; a Haar or higher-band model travels as its 3-band SH.
"""
import bpy
import numpy as np

from ..core.basis import irradiance
from ..core.image import image_io
from ..core.model import reference, results
from ..core.record import conversion, exports, storage
from . import inputs, nodes, projecting, properties, versions
from .transfer import relight
from .nodes.common import write_image

__all__ = ["TOGGLE", "wanted", "draw_export", "Export", "Import", "register", "unregister"]

TOGGLE = "basis_lighting_gltf_light"  # Scene: whether glTF exports carry its world's light
BACKGROUND_HEIGHT = 256  # rows of the imported world's lat-long (specular level 0 is 128 a face)


def wanted(scene):
    """Whether exporting `scene` adds its world's light: the checkbox, and a stored model."""
    return getattr(scene, TOGGLE, False) and properties.read(scene.world) is not None


def draw_export(context, layout):
    """The exporter panel's section: the checkbox, and what it would write."""
    scene = context.scene
    header, body = layout.panel("BASISLIGHT_gltf_export", default_closed=True)
    header.use_property_split = False
    header.prop(scene, TOGGLE, text="Basis Lighting world light")
    if body is not None:
        group = properties.read(scene.world)
        body.active = getattr(scene, TOGGLE) and group is not None
        body.label(text=f"{exports.EXT}: {storage.describe(group)}" if group else "The world has no stored model")


def _log(export_settings, text):
    log = export_settings.get("log")
    (log.warning if log is not None else print)(f"Basis Lighting: {text}")


def light_of(world):
    """(light, images) of a world's stored model and radiance, as exports.ibl_light makes them;
    a WorldError or ImageError when the world cannot be read."""
    group = relight.lit_group(world)  # as the preview shows it now: a Mapping turned since is in it
    light = projecting.read(world).light  # renders a node-tree world here
    chain = conversion.specular_chain("gltf", light.pixels, light.layout, light.strength, light.image_from_world)
    return exports.ibl_light(dict(group, layout=light.layout), chain)


class Export:
    """The exporter's user extension: a light per exported world, referenced by its scenes."""

    def __init__(self):
        self._lights, self._worlds = [], {}

    def gather_scene_hook(self, gltf2_scene, blender_scene, export_settings):
        world = blender_scene.world
        if not wanted(blender_scene):
            return
        if world.name not in self._worlds:
            try:
                self._lights.append(light_of(world))
            except (ValueError, OSError) as err:  # the meshes still export; the log says why the light did not
                _log(export_settings, f"world '{world.name}' not exported: {err}")
                return
            self._worlds[world.name] = len(self._lights) - 1
        gltf2_scene.extensions = dict(gltf2_scene.extensions or {}, **{exports.EXT: {"light": self._worlds[world.name]}})

    def gather_gltf_extensions_hook(self, gltf2_plan, export_settings):
        if not self._lights:
            return
        from io_scene_gltf2.io.com.gltf2_io import Image
        from io_scene_gltf2.io.com.gltf2_io_extensions import Extension
        lights = []
        for light, images in self._lights:
            first = len(gltf2_plan.images)
            gltf2_plan.images += [Image(None, None, None, None, None, image["uri"]) for image in images]
            lights.append(dict(light, specularImages=[[first + i for i in mip] for mip in light["specularImages"]]))
        extension = Extension(name=exports.EXT, extension={"lights": lights}, required=False)
        gltf2_plan.extensions = dict(gltf2_plan.extensions or {}, **{exports.EXT: extension})


def _image_bytes(gltf, index):
    from io_scene_gltf2.io.imp.gltf2_io_binary import BinaryData
    data = BinaryData.get_image_data(gltf, index)
    if data is None:
        raise ValueError(f"glTF image {index} could not be read")
    return bytes(data)


def _background(gltf, light, name):
    """The light's specular level 0 as a packed float lat-long image."""
    level = light["specularImages"][0]
    faces = np.stack([image_io.bytes_rgba8(_image_bytes(gltf, i), f"glTF image {i}") for i in level])
    rgb = exports.gl_cube_lat_long(exports.from_rgbd(faces, float(light.get("intensity", 1.0))), BACKGROUND_HEIGHT)
    image = bpy.data.images.new(name, rgb.shape[1], rgb.shape[0], alpha=False, float_buffer=True)
    write_image(image, rgb)
    return image, rgb


def _world(image, name):
    world = bpy.data.worlds.new(name)
    tree = versions.node_tree(world)
    tree.nodes.clear()
    texture, background = tree.nodes.new("ShaderNodeTexEnvironment"), tree.nodes.new("ShaderNodeBackground")
    output = tree.nodes.new("ShaderNodeOutputWorld")
    texture.image, texture.location, output.location = image, (-300, 0), (200, 0)
    tree.links.new(texture.outputs["Color"], background.inputs["Color"])
    tree.links.new(background.outputs["Background"], output.inputs["Surface"])
    return world


def imported_world(gltf, light, name):
    """A new world of an EXT_lights_image_based light: the Background and the stored SH model."""
    coeffs = exports.gltf_radiance(light)
    image, rgb = _background(gltf, light, name)
    world = _world(image, name)
    errors = reference.estimate_errors(rgb, "EQUIRECTANGULAR", lambda n: irradiance.evaluate(coeffs, n))
    result = results.SHResult(coeffs, 3, "NONE", np.ones(3), errors, {"total_s": 0.0})
    group = dict(storage.sh_group(result, source=f"{name} ({exports.EXT})"), **{
        storage.MAPPING_ROTATION: [0.0, 0.0, 0.0], storage.STRENGTH: 1.0, storage.INPUTS: inputs.digests(world)})
    nodes.store(world, group)
    return world


class Import:
    """The importer's user extension: the scene's EXT_lights_image_based light as its world."""

    def __init__(self):
        from io_scene_gltf2.io.com.gltf2_io_extensions import Extension
        self.extensions = [Extension(name=exports.EXT, extension={}, required=False)]

    def gather_import_scene_before_hook(self, gltf_scene, blender_scene, gltf):
        lights = ((gltf.data.extensions or {}).get(exports.EXT) or {}).get("lights", [])
        ref = (gltf_scene.extensions or {}).get(exports.EXT)
        if ref is None or not 0 <= ref.get("light", -1) < len(lights):
            return
        light = lights[ref["light"]]
        name = light.get("name") or gltf_scene.name or "glTF light"
        try:
            blender_scene.world = imported_world(gltf, light, name)
        except (ValueError, KeyError, TypeError) as err:  # the meshes still import
            gltf.log.warning(f"Basis Lighting: {exports.EXT} light '{name}' not imported: {err}")


def register(package):
    """`package`: the extension's module name, the key under which Blender 4.2's exporter puts draw_export."""
    setattr(bpy.types.Scene, TOGGLE, bpy.props.BoolProperty(
        name="Basis Lighting world light", default=True,
        description=f"glTF export adds the world's stored model as {exports.EXT}: irradiance coefficients and "
                    "the world's prefiltered specular mips (when the world has a stored model)"))
    try:  # from 4.5 the exporter draws only what add-ons put here (4.2 fills the same key itself)
        from io_scene_gltf2 import exporter_extension_layout_draw
    except ImportError:
        return
    exporter_extension_layout_draw[package] = draw_export


def unregister(package):
    try:
        from io_scene_gltf2 import exporter_extension_layout_draw
        exporter_extension_layout_draw.pop(package, None)
    except ImportError:
        pass
    delattr(bpy.types.Scene, TOGGLE)
