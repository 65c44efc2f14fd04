"""The "Basis Lighting SH" node group and the preview material.

The group evaluates shader_program.build(bands) with Math nodes. Its coefficients are read live
from world["basis_lighting"]["sh"] by drivers with simple expressions (v*k), which Blender
evaluates without Python, so they work with Auto Run Python Scripts disabled and need no
handler: editing a stored coefficient changes the next render.
"""
import math

import bpy

from . import shader_program
from .storage import KEY

SH_GROUP = "Basis Lighting SH"
PREVIEW_MATERIAL = "Basis Lighting Preview"
_TAG = "basis_lighting_model"  # on the node tree: (world, bands) it was built for


def _driver_expression(k):
    return f"v*{k!r}" if k >= 0 else f"-v*{-k!r}"


def _drive(socket, channel, world, index, k):
    driver = socket.driver_add("default_value", channel).driver
    driver.type = "SCRIPTED"
    driver.expression = _driver_expression(k)
    var = driver.variables.new()
    var.name, var.type = "v", "SINGLE_PROP"
    var.targets[0].id_type = "WORLD"
    var.targets[0].id = world
    var.targets[0].data_path = f'["{KEY}"]["sh"][{3 * index + channel}]'


def _interface(tree):
    tree.interface.clear()
    normal = tree.interface.new_socket("Normal", in_out="INPUT", socket_type="NodeSocketVector")
    normal.default_value = (0.0, 0.0, 0.0)  # zero (unlinked) stands for the shading normal
    normal.hide_value = True
    albedo = tree.interface.new_socket("Albedo", in_out="INPUT", socket_type="NodeSocketColor")
    albedo.default_value = (1.0, 1.0, 1.0, 1.0)
    tree.interface.new_socket("Irradiance", in_out="OUTPUT", socket_type="NodeSocketColor")
    tree.interface.new_socket("Diffuse", in_out="OUTPUT", socket_type="NodeSocketColor")


def _build(tree, world, bands):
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
    separate = nodes.new("ShaderNodeSeparateXYZ")
    links.new(inp.outputs["Normal"], length.inputs[0])
    links.new(length.outputs["Value"], unset.inputs[0])
    links.new(geometry.outputs["Normal"], use_geometry.inputs[0])
    links.new(unset.outputs[0], use_geometry.inputs["Scale"])
    links.new(inp.outputs["Normal"], pick.inputs[0])
    links.new(use_geometry.outputs["Vector"], pick.inputs[1])
    links.new(pick.outputs["Vector"], normalize.inputs[0])
    links.new(normalize.outputs["Vector"], separate.inputs[0])
    for x, node in enumerate((length, unset, geometry, use_geometry, pick, normalize, separate)):
        node.location = (-600 + 130 * x, 200 if node is geometry else 0)
    value = {"x": separate.outputs["X"], "y": separate.outputs["Y"], "z": separate.outputs["Z"]}

    prog = shader_program.build(bands)
    for row, (name, op, *args) in enumerate(prog.ops):
        node = nodes.new("ShaderNodeMath")
        node.operation, node.label = op, name
        node.location = (200 + 180 * (row // 12), -120 * (row % 12))
        for socket, arg in zip(node.inputs, args):
            if isinstance(arg, str):
                links.new(value[arg], socket)
            elif arg is not None:
                socket.default_value = arg
        value[name] = node.outputs[0]

    acc = None
    for row, (index, basis, k) in enumerate(prog.terms):
        node = nodes.new("ShaderNodeVectorMath")
        node.operation, node.label = "MULTIPLY_ADD", f"L{index}"
        node.location = (2400 + 180 * (row // 12), -120 * (row % 12))
        coeff, factor, addend = node.inputs[0], node.inputs[1], node.inputs[2]
        if basis is None:
            factor.default_value = (1.0, 1.0, 1.0)
        else:
            links.new(value[basis], factor)
        if acc is not None:
            links.new(acc, addend)
        for channel in range(3):
            _drive(coeff, channel, world, index, k)
        acc = node.outputs["Vector"]

    diffuse = nodes.new("ShaderNodeVectorMath")
    diffuse.operation = "MULTIPLY"
    per_pi = nodes.new("ShaderNodeVectorMath")
    per_pi.operation = "SCALE"
    per_pi.inputs["Scale"].default_value = 1.0 / math.pi
    links.new(acc, diffuse.inputs[0])
    links.new(inp.outputs["Albedo"], diffuse.inputs[1])
    links.new(diffuse.outputs["Vector"], per_pi.inputs[0])
    links.new(acc, out.inputs["Irradiance"])
    links.new(per_pi.outputs["Vector"], out.inputs["Diffuse"])
    out.location = (3200, 0)
    tree[_TAG] = {"world": world, "bands": bands}


def ensure_sh_group(world, bands):
    """The group for this world and band count: (tree, rebuilt). Kept as is when it matches."""
    tree = bpy.data.node_groups.get(SH_GROUP)
    if tree is None or tree.bl_idname != "ShaderNodeTree":
        tree = bpy.data.node_groups.new(SH_GROUP, "ShaderNodeTree")
    tag = tree.get(_TAG)
    if tag is not None and tag.get("world") == world and tag.get("bands") == bands and len(tree.nodes):
        return tree, False
    _build(tree, world, bands)
    return tree, True


def revalidate(tree):
    """Clears the invalid flag drivers get when evaluated before their property existed."""
    if tree.animation_data:
        for fcurve in tree.animation_data.drivers:
            fcurve.driver.is_valid = True


def ensure_preview_material(tree):
    """Emission of albedo * E / pi: what a white diffuse surface shows under the basis lighting."""
    mat = bpy.data.materials.get(PREVIEW_MATERIAL) or bpy.data.materials.new(PREVIEW_MATERIAL)
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    nodes.clear()
    group = nodes.new("ShaderNodeGroup")
    group.node_tree = tree
    emission = nodes.new("ShaderNodeEmission")
    emission.inputs["Strength"].default_value = 1.0
    output = nodes.new("ShaderNodeOutputMaterial")
    links.new(group.outputs["Diffuse"], emission.inputs["Color"])
    links.new(emission.outputs["Emission"], output.inputs["Surface"])
    emission.location, output.location = (250, 0), (450, 0)
    return mat
