"""The SH node group: shader_program.build(bands) as Math nodes, its coefficients read live from
world["basis_lighting"]["sh"] by drivers with simple expressions (v*k). Blender evaluates those
without Python, so they work with Auto Run Python Scripts off and need no handler: editing a
stored coefficient changes the next render.

With SH specular, every band is evaluated twice, at the normal and at the reflection: each
coefficient is then one driven Vector Math node that both sums read, band by band, so that
diffuse weighs band l by A_l and specular by the lobe's factor f_l(roughness)."""
import numpy as np

from ...core.basis import irradiance, sh, shader_program
from ...core.record.storage import KEY, MODEL_TAG
from . import specular
from .common import built_for, drive, finish, live_key, reflection, start, tree_for

__all__ = ["build", "ensure"]


def _basis(tree, prog, direction, at):
    """The program's Math nodes at a direction: {name: socket}."""
    nodes, links = tree.nodes, tree.links
    separate = nodes.new("ShaderNodeSeparateXYZ")
    separate.location = at
    links.new(direction, separate.inputs[0])
    value = {"x": separate.outputs["X"], "y": separate.outputs["Y"], "z": separate.outputs["Z"]}
    for row, (name, op, *args) in enumerate(prog.ops):
        node = nodes.new("ShaderNodeMath")
        node.operation, node.label = op, name
        node.location = (at[0] + 20 + 180 * (row // 12), at[1] - 120 * (row % 12))
        for socket, arg in zip(node.inputs, args):
            if isinstance(arg, str):
                links.new(value[arg], socket)
            elif arg is not None:
                socket.default_value = arg
        value[name] = node.outputs[0]
    return value


def _sum(tree, terms, value, coefficient, at):
    """sum over terms of coefficient * basis: `coefficient(index, k, socket)` drives or links it."""
    acc = None
    for row, (index, basis, k) in enumerate(terms):
        node = tree.nodes.new("ShaderNodeVectorMath")
        node.operation, node.label = "MULTIPLY_ADD", f"L{index}"
        node.location = (at[0] + 180 * (row // 12), at[1] - 120 * (row % 12))
        if basis is None:
            node.inputs[1].default_value = (1.0, 1.0, 1.0)
        else:
            tree.links.new(value[basis], node.inputs[1])
        if acc is not None:
            tree.links.new(acc, node.inputs[2])
        coefficient(index, k, node.inputs[0])
        acc = node.outputs["Vector"]
    return acc


def _driven(world):
    def coefficient(index, k, socket):
        for channel in range(3):
            drive(socket, channel, world, f'["{KEY}"]["sh"][{3 * index + channel}]', k)
    return coefficient


def _diffuse_and_band_sums(tree, world, bands, normal, turned_reflection):
    """(irradiance, [S_l at the reflection]) from shared driven coefficient nodes."""
    prog = shader_program.build(bands, np.ones(bands))
    l_of, _ = sh.degrees(bands)
    nodes = {}
    for row, (index, _, k) in enumerate(prog.terms):
        node = tree.nodes.new("ShaderNodeVectorMath")  # driven + 0: a vector both sums read
        node.operation, node.label = "ADD", f"L{index}"
        node.location = (2200 + 150 * (row // 24), 3000 - 60 * (row % 24))
        _driven(world)(index, k, node.inputs[0])
        nodes[index] = node
    linked = lambda index, k, socket: tree.links.new(nodes[index].outputs[0], socket)
    at_normal, at_reflection = _basis(tree, prog, normal, (180, 0)), _basis(tree, prog, turned_reflection, (180, -3000))
    lambert = irradiance.lambert(bands)
    e, sums = None, []
    for l in range(bands):
        terms = [t for t in prog.terms if l_of[t[0]] == l]
        sums.append(_sum(tree, terms, at_reflection, linked, (3200 + 400 * l, -3000)))
        if lambert[l] == 0:
            continue
        d = _sum(tree, terms, at_normal, linked, (3200 + 400 * l, 0))
        node = tree.nodes.new("ShaderNodeVectorMath")
        node.operation, node.location = "MULTIPLY_ADD", (3400 + 400 * l, 300)
        tree.links.new(d, node.inputs[0])
        node.inputs[1].default_value = (float(lambert[l]),) * 3
        if e is not None:
            tree.links.new(e, node.inputs[2])
        e = node.outputs["Vector"]
    return e, sums


def build(tree, world, group):
    bands = int(group["bands"])
    inp, out, normal, raw_normal = start(tree, world)
    glossy = "specular_min_roughness" in group
    if glossy and group.get("specular_sh_from") is not None:
        turned = reflection(tree, world, raw_normal, inp.outputs["Roughness"])
        e, sums = _diffuse_and_band_sums(tree, world, bands, normal, turned)
    else:
        prog = shader_program.build(bands)
        e = _sum(tree, prog.terms, _basis(tree, prog, normal, (180, 0)), _driven(world), (2400, 0))
        sums = None
        turned = reflection(tree, world, raw_normal, inp.outputs["Roughness"]) if glossy else None
    finish(tree, world, group, inp, out, e, specular.build(tree, world, group, inp, raw_normal, turned, sums) if glossy else None)
    tree[MODEL_TAG] = dict(_wanted(world, group), world=world)


def _wanted(world, group):
    """What the group is built for: its tag."""
    return {"method": "SH", "bands": int(group["bands"]), "live": live_key(world, group),
            "specular": specular.key(group)}


def ensure(world, group):
    """The world's group, showing the stored group's SH model: (tree, rebuilt). Kept as is when it matches."""
    tree = tree_for(world)
    if built_for(tree, _wanted(world, group)):
        return tree, False
    build(tree, world, group)
    return tree, True
