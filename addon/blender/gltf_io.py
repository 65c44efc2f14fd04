"""Blender's own glTF exporter and importer carry the world's light as EXT_lights_image_based,
through their user-extension hooks: each asks every enabled add-on's module for a
glTF2ExportUserExtension or glTF2ImportUserExtension class (the extension's __init__ names
these), and the exporter's panel draws draw_export.

Export: each exported scene whose world has a stored model (and the panel's checkbox on) gets
the light exports.ibl_light makes, as the Export button's glTF has it: the model's irradiance and
the world's radiance prefiltered into specular mips. With the second checkbox (off by default,
so that a bake changes nothing in the artist's export) each object's own texel bake travels as
its materials' occlusion texture (transfer.occlusion) on its lightmap, a TEXCOORD set after the
mesh's own: the exporter is let keep the lightmap attribute, and each baked object's node gets
its own copy of the mesh, since linked duplicates share one. Import: a scene's light becomes a new world
with a Background of the specular level 0 and the light's 9 coefficients stored as a 3-band SH
model, so the preview works at once; a Haar or higher-band model travels as its 3-band SH.
"""
import copy

import bpy
import numpy as np

from ..core.basis import irradiance
from ..core.image import image_io
from ..core.model import reference, results
from ..core.record import conversion, exports, storage
from . import inputs, nodes, projecting, properties, versions
from ..core.record.storage import LIGHTMAP
from .transfer import bake, instances, lightmap, occlusion, relight
from .nodes.common import write_image

__all__ = ["TOGGLE", "SHADOWS", "wanted", "draw_export", "Export", "Import", "register", "unregister"]

TOGGLE = "basis_lighting_gltf_light"  # Scene: whether glTF exports carry its world's light
SHADOWS = "basis_lighting_gltf_shadows"  # Scene: whether they carry texel bakes as occlusion textures
EXPORTED_LIGHTMAP = "_BASIS_LIGHTMAP"  # the lightmap in the exporter's primitives, until it becomes a TEXCOORD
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
        row = body.row()
        row.active = getattr(scene, TOGGLE) and group is not None
        row.label(text=f"{exports.EXT}: {storage.describe(group)}" if group else "The world has no stored model")
        body.prop(scene, SHADOWS)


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


def _lightmap_uv(accessor):
    """The exported lightmap attribute (VEC3 float) as a TEXCOORD accessor: glTF's v runs down."""
    xyz = np.frombuffer(accessor.buffer_view.data, np.float32).reshape(-1, 3)
    uv = np.column_stack([xyz[:, 0], 1.0 - xyz[:, 1]]).astype(np.float32)
    out = copy.copy(accessor)
    out.buffer_view = type(accessor.buffer_view)(uv.tobytes(), accessor.buffer_view.bufferViewTarget)
    out.type, out.min, out.max = "VEC2", None, None
    return out


def _occluded(material, texture, tex_coord):
    """A copy of an exported material (None: Blender's default grey) with `texture` as its occlusion."""
    from io_scene_gltf2.io.com import gltf2_io
    if material is None:
        pbr = gltf2_io.MaterialPBRMetallicRoughness(base_color_factor=[0.8, 0.8, 0.8, 1.0], base_color_texture=None,
                                                    extensions=None, extras=None, metallic_factor=0.0,
                                                    metallic_roughness_texture=None, roughness_factor=0.5)
        material = gltf2_io.Material(alpha_cutoff=None, alpha_mode=None, double_sided=None, emissive_factor=None,
                                     emissive_texture=None, extensions=None, extras=None, name="Material",
                                     normal_texture=None, occlusion_texture=None, pbr_metallic_roughness=pbr)
    out = copy.copy(material)
    out.occlusion_texture = gltf2_io.MaterialOcclusionTextureInfoClass(extensions=None, extras=None, index=texture,
                                                                       strength=1.0, tex_coord=tex_coord)
    return out


def _texture(binary, png, name):
    """A glTF texture of PNG bytes, the image in a buffer view (which every glTF form may hold);
    `binary`: the exporter's BinaryData class."""
    from io_scene_gltf2.io.com import gltf2_io
    image = gltf2_io.Image(buffer_view=binary(png), extensions=None, extras=None, mime_type="image/png", name=name,
                           uri=None)
    return gltf2_io.Texture(extensions=None, extras=None, name=name, sampler=None, source=image)


def _shadowed(mesh, share, name, export_settings):
    """A copy of an exported mesh for one object: its lightmap as the next TEXCOORD set, and the
    object's shares (occlusion.shares) as its materials' occlusion texture."""
    out = copy.copy(mesh)
    out.primitives, texture, materials = [], None, {}
    for p in mesh.primitives:
        q = copy.copy(p)
        q.attributes = dict(p.attributes)
        found = q.attributes.pop(EXPORTED_LIGHTMAP, None)
        if found is not None:
            k = sum(key.startswith("TEXCOORD_") for key in q.attributes)
            q.attributes[f"TEXCOORD_{k}"] = _lightmap_uv(found)
            if texture is None:
                texture = _texture(type(found.buffer_view), occlusion.texture(share), f"{name} shadows")
            if p.material is not None and p.material.occlusion_texture is not None:
                _log(export_settings, f"'{name}': its material's own occlusion texture gives way to its shadows")
            if (id(p.material), k) not in materials:
                materials[id(p.material), k] = _occluded(p.material, texture, k)
            q.material = materials[id(p.material), k]
        out.primitives.append(q)
    return out


class Export:
    """The exporter's user extension: a light per exported world, referenced by its scenes, and
    with SHADOWS on, each texel-baked object's shadows as its materials' occlusion texture."""

    def __init__(self):
        self._lights, self._worlds = [], {}
        self._shadows, self._attributes, self._stripped, self._waiting = False, None, {}, {}

    def vtree_before_filter_hook(self, vtree, export_settings):
        """Before any mesh is gathered: with SHADOWS on, the exporter keeps custom attributes, the
        artist's only where its own Attributes option asks (gather_attribute_keep)."""
        self._shadows = bool(getattr(bpy.context.scene, SHADOWS, False))
        if self._attributes is None:  # the artist's option, read before the first scene's tree turns it on
            self._attributes = export_settings["gltf_attributes"]
        if self._shadows:
            export_settings["gltf_attributes"] = True

    def gather_attribute_keep(self, keep_attribute, export_settings):
        if keep_attribute.attr_name == LIGHTMAP:
            keep_attribute.keep, keep_attribute.attr_name = self._shadows, EXPORTED_LIGHTMAP
        elif not self._attributes:
            keep_attribute.keep = False

    def gather_node_hook(self, gltf2_node, blender_object, export_settings):
        """A node of an object with a texel bake of its own gets its shadows; any other node whose
        mesh holds the lightmap loses it and waits: a collection instance's node (gathered after
        its children) gives the meshes it holds bakes of their shadows back."""
        if not self._shadows:
            return
        if instances.records(blender_object):
            self._instanced(gltf2_node, blender_object, export_settings)
        mesh = gltf2_node.mesh
        if mesh is None or blender_object.type != "MESH":
            return
        if not any(EXPORTED_LIGHTMAP in p.attributes for p in mesh.primitives):
            if bake.record_of(blender_object) is not None:
                _log(export_settings, f"'{blender_object.name}': shadows not exported: glTF carries texel bakes "
                                      "(bake it with Sampling Texels; the Export button's glTF carries vertex bakes)")
            return
        own = bake.record(blender_object)
        if own is not None and self._shadow(gltf2_node, mesh, bake.TexelBake(blender_object, blender_object.name, own),
                                            export_settings):
            return
        gltf2_node.mesh = self._without_lightmap(mesh)
        if own is None:
            self._waiting[id(gltf2_node)] = (gltf2_node, mesh, blender_object)

    def _shadow(self, node, mesh, texel_bake, export_settings):
        """Gives the node a copy of `mesh` with the TexelBake's shadows; whether it could (the log says why not)."""
        try:
            share = occlusion.shares(texel_bake)
        except ValueError as err:
            _log(export_settings, f"'{texel_bake.name}': shadows not exported: {err}")
            return False
        holder, name = texel_bake.holder, texel_bake.obj_name
        why = bake.stale(holder) if holder.name == name else bake.stale(holder, name)
        if why:
            _log(export_settings, f"'{texel_bake.name}': its bake is stale ({', '.join(why)}); its shadows export as baked")
        node.mesh = _shadowed(mesh, share, texel_bake.name, export_settings)
        return True

    def _instanced(self, node, instancer, export_settings):
        """The waiting nodes below a collection instance's that it holds bakes of get their shadows."""
        bakes = {b.obj_name: b for b in bake.texel_bakes(instancer) if b.name != b.obj_name}
        below = list(node.children or [])
        while below:
            child = below.pop()
            below += list(child.children or [])
            waiting = self._waiting.get(id(child))
            if waiting is not None and waiting[2].name in bakes and \
                    self._shadow(child, waiting[1], bakes[waiting[2].name], export_settings):
                del self._waiting[id(child)]

    def _without_lightmap(self, mesh):
        """The mesh without the lightmap attribute (one copy, shared by every node showing no shadows)."""
        if id(mesh) not in self._stripped:
            out = copy.copy(mesh)
            out.primitives = [copy.copy(p) for p in mesh.primitives]
            for p in out.primitives:
                p.attributes = {k: v for k, v in p.attributes.items() if k != EXPORTED_LIGHTMAP}
            self._stripped[id(mesh)] = (mesh, out)  # the original kept alive, so that its id stays its own
        return self._stripped[id(mesh)][1]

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
        for name in sorted({obj.name for _, _, obj in self._waiting.values() if lightmap.has(obj.data)}):
            _log(export_settings, f"'{name}': shadows not exported: neither it nor a collection instance "
                                  "placing it holds a texel bake of it")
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
    setattr(bpy.types.Scene, SHADOWS, bpy.props.BoolProperty(
        name="Basis Lighting shadows", default=False,
        description="glTF export gives each object with a texel bake of its own its shadows under the world's stored "
                    "model, as its materials' occlusion texture on its lightmap (a UV set after its own)"))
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
    delattr(bpy.types.Scene, SHADOWS)
