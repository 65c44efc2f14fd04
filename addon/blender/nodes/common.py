"""What both node groups share: drivers that read the World without Python, the lookup normal
and reflection turned live by the world's Mapping rotation, the group's sockets, the float
images they sample, and the tags that tie each group to its world (names follow renames only
loosely, so groups are found by tag)."""
import math

import bpy
import numpy as np

from ...core.record.storage import KEY, LEVEL_KEY, MAPPING_ROTATION, MODEL_TAG
from .. import world as world_io

__all__ = ["driver_expression", "drive", "start", "reflection", "finish", "mapping_key", "tag_of", "model_group",
           "tree_for", "revalidate", "level_image", "float_image", "write_image"]


def driver_expression(k):
    """'v*k' with k as a plain Python float: repr() of a numpy 2 float reads 'np.float64(...)',
    which is not a simple expression, and with Auto Run off such a driver evaluates to 0."""
    k = float(k)
    return f"v*{k!r}" if k >= 0 else f"-v*{-k!r}"


def drive(socket, channel, world, data_path, k=1.0):
    """socket.default_value[channel] = k * (the World property at data_path), without Python."""
    driver = socket.driver_add("default_value", channel).driver
    driver.type = "SCRIPTED"
    driver.expression = driver_expression(k)
    var = driver.variables.new()
    var.name, var.type = "v", "SINGLE_PROP"
    var.targets[0].id_type = "WORLD"
    var.targets[0].id = world
    var.targets[0].data_path = data_path


def _live_rotation(tree, world, normal, y=-250):
    """Turns a lookup direction with the world's Mapping rotation, so turning it needs no new
    projection: the stored lighting, rotated by M0 (mapping_rotation when projected), seen under
    the current M1 is the stored one at M0^T M1 n (POINT/VECTOR; M = R^T for TEXTURE)."""
    mapping = _mapping(world)
    if mapping is None:
        return normal, ""
    texture = mapping.vector_type == "TEXTURE"
    current, stored = tree.nodes.new("ShaderNodeVectorRotate"), tree.nodes.new("ShaderNodeVectorRotate")
    for node, invert, x in ((current, texture, 0), (stored, not texture, 1)):
        node.rotation_type, node.invert = "EULER_XYZ", invert
        node.location = (50 + 150 * x, y)
    tree.links.new(normal, current.inputs["Vector"])
    tree.links.new(current.outputs["Vector"], stored.inputs["Vector"])
    for i in range(3):
        drive(current.inputs["Rotation"], i, world, f'node_tree.nodes["{mapping.name}"].inputs["Rotation"].default_value[{i}]')
        drive(stored.inputs["Rotation"], i, world, f'["{KEY}"]["{MAPPING_ROTATION}"][{i}]')
    return stored.outputs["Vector"], f"{mapping.name}:{mapping.vector_type}"


def _interface(tree):
    tree.interface.clear()
    normal = tree.interface.new_socket("Normal", in_out="INPUT", socket_type="NodeSocketVector")
    normal.default_value = (0.0, 0.0, 0.0)  # zero (unlinked) stands for the shading normal
    normal.hide_value = True
    albedo = tree.interface.new_socket("Albedo", in_out="INPUT", socket_type="NodeSocketColor")
    albedo.default_value = (1.0, 1.0, 1.0, 1.0)
    roughness = tree.interface.new_socket("Roughness", in_out="INPUT", socket_type="NodeSocketFloat")
    roughness.default_value, roughness.min_value, roughness.max_value = 0.5, 0.0, 1.0
    tree.interface.new_socket("Irradiance", in_out="OUTPUT", socket_type="NodeSocketColor")
    tree.interface.new_socket("Diffuse", in_out="OUTPUT", socket_type="NodeSocketColor")
    tree.interface.new_socket("Specular", in_out="OUTPUT", socket_type="NodeSocketColor")  # black without maps or SH


def start(tree, world):
    """Clears the group and builds its inputs: (group input, group output, lookup normal, mapping
    key, the shading normal before the world's rotation)."""
    tree.nodes.clear()
    tree.animation_data_clear()
    _interface(tree)
    nodes, links = tree.nodes, tree.links
    inp, out = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")
    inp.location = (-800, 0)
    # Shader groups cannot default a socket to the shading normal, so a zero Normal selects it:
    # n = normalize(input + geometry normal * (|input| < 1e-6)).
    math_nodes = [nodes.new("ShaderNodeVectorMath") for _ in range(4)]
    length, use_geometry, pick, normalize = math_nodes
    for node, op in zip(math_nodes, ("LENGTH", "SCALE", "ADD", "NORMALIZE")):
        node.operation = op
    unset = nodes.new("ShaderNodeMath")
    unset.operation = "LESS_THAN"
    unset.inputs[1].default_value = 1e-6
    geometry = nodes.new("ShaderNodeNewGeometry")
    links.new(inp.outputs["Normal"], length.inputs[0])
    links.new(length.outputs["Value"], unset.inputs[0])
    links.new(geometry.outputs["Normal"], use_geometry.inputs[0])
    links.new(unset.outputs[0], use_geometry.inputs["Scale"])
    links.new(inp.outputs["Normal"], pick.inputs[0])
    links.new(use_geometry.outputs["Vector"], pick.inputs[1])
    links.new(pick.outputs["Vector"], normalize.inputs[0])
    for x, node in enumerate((length, unset, geometry, use_geometry, pick, normalize)):
        node.location = (-600 + 130 * x, 200 if node is geometry else 0)
    return (inp, out) + _live_rotation(tree, world, normalize.outputs["Vector"]) + (normalize.outputs["Vector"],)


def reflection(tree, world, normal):
    """The lookup direction of specular: the view's reflection about the shading normal,
    reflect(-incoming, n), turned like the normal."""
    nodes = tree.nodes
    geometry, towards, mirror = nodes.new("ShaderNodeNewGeometry"), nodes.new("ShaderNodeVectorMath"), \
        nodes.new("ShaderNodeVectorMath")
    towards.operation, mirror.operation = "SCALE", "REFLECT"
    towards.inputs["Scale"].default_value = -1.0
    tree.links.new(geometry.outputs["Incoming"], towards.inputs[0])
    tree.links.new(towards.outputs["Vector"], mirror.inputs[0])
    tree.links.new(normal, mirror.inputs[1])
    for x, node in enumerate((geometry, towards, mirror)):
        node.location = (-300 + 130 * x, -450)
    return _live_rotation(tree, world, mirror.outputs["Vector"], y=-450)[0]


def finish(tree, inp, out, irradiance):
    """Irradiance and Diffuse = albedo * E / pi outputs."""
    nodes, links = tree.nodes, tree.links
    diffuse = nodes.new("ShaderNodeVectorMath")
    diffuse.operation = "MULTIPLY"
    per_pi = nodes.new("ShaderNodeVectorMath")
    per_pi.operation = "SCALE"
    per_pi.inputs["Scale"].default_value = 1.0 / math.pi
    links.new(irradiance, diffuse.inputs[0])
    links.new(inp.outputs["Albedo"], diffuse.inputs[1])
    links.new(diffuse.outputs["Vector"], per_pi.inputs[0])
    links.new(irradiance, out.inputs["Irradiance"])
    links.new(per_pi.outputs["Vector"], out.inputs["Diffuse"])
    out.location = (3200, 0)


def _mapping(world):
    """The Mapping node turning the world's texture, or None (also when the setup is broken:
    the stored model still previews, only without live rotation)."""
    try:
        found = world_io.direct(world)
    except world_io.WorldError:
        return None
    return found[2] if found else None


def mapping_key(world):
    mapping = _mapping(world)
    return f"{mapping.name}:{mapping.vector_type}" if mapping else ""


def tag_of(data):
    tag = data.get(MODEL_TAG)
    return tag.to_dict() if hasattr(tag, "to_dict") else {}


def model_group(world, method):
    """The world's existing node group for `method` ("SH" or "HAAR"), or None."""
    return next((g for g in bpy.data.node_groups
                 if tag_of(g).get("world") == world and tag_of(g).get("method") == method), None)


def tree_for(world, method):
    tree = model_group(world, method)
    if tree is None:
        tree = bpy.data.node_groups.new(f"Basis Lighting {'SH' if method == 'SH' else 'Haar'} ({world.name})",
                                        "ShaderNodeTree")
    return tree


def revalidate(tree):
    """Clears the invalid flag drivers get when evaluated before their property existed."""
    if tree.animation_data:
        for fcurve in tree.animation_data.drivers:
            fcurve.driver.is_valid = True


def level_image(world, level=None):
    """The world's float image for `level` (None: the Haar irradiance map; k: specular map k), or None."""
    return next((im for im in bpy.data.images if im.get(MODEL_TAG) == world and im.get(LEVEL_KEY) == level), None)


def float_image(name, world, width, height, level=None):
    """level_image(world, level), created or resized to width x height, holding plain values
    (Non-Color) at full precision."""
    image = level_image(world, level)
    if image is not None and tuple(image.size) != (width, height):
        image.scale(width, height)
    if image is None:
        image = bpy.data.images.new(name, width, height, alpha=False, float_buffer=True)
        image.colorspace_settings.name = "Non-Color"
        image.use_half_precision = False
        image[MODEL_TAG] = world
        if level is not None:
            image[LEVEL_KEY] = level
    return image


def write_image(image, rgb):
    """Writes RGB rows (H, W, 3), top row first, into the image and packs it (generated pixels
    are otherwise lost on save)."""
    rgb = np.asarray(rgb)[::-1]  # Blender's rows run bottom first
    rgba = np.concatenate([rgb, np.ones(rgb.shape[:2] + (1,))], axis=-1).astype(np.float32)
    image.pixels.foreach_set(rgba.ravel())
    image.pack()
    image.update()
