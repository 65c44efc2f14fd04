"""The SH node group: shader_program.build(bands) as Math nodes, its coefficients read live from
world["basis_lighting"]["sh"] by drivers with simple expressions (v*k). Blender evaluates those
without Python, so they work with Auto Run Python Scripts off and need no handler: editing a
stored coefficient changes the next render."""
from ...core.basis import shader_program
from ...core.record.storage import KEY, MODEL_TAG
from .common import drive, finish, mapping_key, start, tag_of, tree_for

__all__ = ["build", "ensure"]


def build(tree, world, bands):
    inp, out, normal, mapping = start(tree, world)
    nodes, links = tree.nodes, tree.links
    separate = nodes.new("ShaderNodeSeparateXYZ")
    separate.location = (180, 0)
    links.new(normal, separate.inputs[0])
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
            drive(coeff, channel, world, f'["{KEY}"]["sh"][{3 * index + channel}]', k)
        acc = node.outputs["Vector"]

    finish(tree, inp, out, acc)
    tree[MODEL_TAG] = {"world": world, "method": "SH", "bands": bands, "mapping": mapping}


def ensure(world, bands):
    """The world's SH group for this band count: (tree, rebuilt). Kept as is when it matches."""
    tree = tree_for(world, "SH")
    tag = tag_of(tree)
    if tag.get("bands") == bands and tag.get("mapping") == mapping_key(world) and len(tree.nodes):
        return tree, False
    build(tree, world, bands)
    return tree, True
