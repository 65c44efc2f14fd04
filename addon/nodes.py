"""The node groups ("Basis Lighting SH/Haar (<world>)") and preview materials of each World.

Every world has its own group and preview material, found by a tag naming the world (names
follow renames only loosely), so two scenes with different worlds each preview their own.

SH: the group evaluates shader_program.build(bands) with Math nodes. Its coefficients are read
live from world["basis_lighting"]["sh"] by drivers with simple expressions (v*k), which Blender
evaluates without Python, so they work with Auto Run Python Scripts disabled and need no
handler: editing a stored coefficient changes the next render.

Haar: a term's irradiance has no closed form, so nodes cannot evaluate it cheaply. Instead a
128 x 128 float lat-long irradiance map is computed from the stored terms (inverse Haar, then a
brute-force cosine sum: 1.4 s at face size 64) and sampled by normal through an Environment
Texture node. sync_haar_maps() recomputes a map whenever its world's terms change; the extension
calls it before every render and after depsgraph updates.

Both groups turn their lookup normal with the world's Mapping rotation (see _live_rotation), so
turning the world needs no new projection.
"""
import math

import bpy
import numpy as np

from . import haar, properties, sh, shader_program, storage, versions
from . import world as world_io
from .storage import KEY

# (width, height): twice 2:1's rows, because irradiance bends most with elevation. Bilinear error
# at k = 128: forest 0.45 %, city 0.95 %, studio 1.7 % at the worst normal (p99 0.14-0.7 %);
# 128 x 64 gave up to 1.4-2.5 % for 0.6 s, 256 x 128 up to 0.4-1.7 % for 2.9 s.
HAAR_MAP_SIZE = (128, 128)
_TAG = "basis_lighting_model"  # on groups: {world, method, bands, mapping}; on images and materials: world


def driver_expression(k):
    """'v*k' with k as a plain Python float: repr() of a numpy 2 float reads 'np.float64(...)',
    which is not a simple expression, and with Auto Run off such a driver evaluates to 0."""
    k = float(k)
    return f"v*{k!r}" if k >= 0 else f"-v*{-k!r}"


def _drive(socket, channel, world, data_path, k=1.0):
    """socket.default_value[channel] = k * (the World property at data_path), without Python."""
    driver = socket.driver_add("default_value", channel).driver
    driver.type = "SCRIPTED"
    driver.expression = driver_expression(k)
    var = driver.variables.new()
    var.name, var.type = "v", "SINGLE_PROP"
    var.targets[0].id_type = "WORLD"
    var.targets[0].id = world
    var.targets[0].data_path = data_path


def _live_rotation(tree, world, normal):
    """Turns the lookup normal with the world's Mapping rotation, so turning it needs no new
    projection: the stored lighting, rotated by M0 (mapping_rotation when projected), seen under
    the current M1 is the stored one at M0^T M1 n (POINT/VECTOR; M = R^T for TEXTURE)."""
    mapping = _mapping(world)
    if mapping is None:
        return normal, ""
    texture = mapping.vector_type == "TEXTURE"
    current, stored = tree.nodes.new("ShaderNodeVectorRotate"), tree.nodes.new("ShaderNodeVectorRotate")
    for node, invert, x in ((current, texture, 0), (stored, not texture, 1)):
        node.rotation_type, node.invert = "EULER_XYZ", invert
        node.location = (50 + 150 * x, -250)
    tree.links.new(normal, current.inputs["Vector"])
    tree.links.new(current.outputs["Vector"], stored.inputs["Vector"])
    for i in range(3):
        _drive(current.inputs["Rotation"], i, world, f'node_tree.nodes["{mapping.name}"].inputs["Rotation"].default_value[{i}]')
        _drive(stored.inputs["Rotation"], i, world, f'["{KEY}"]["mapping_rotation"][{i}]')
    return stored.outputs["Vector"], f"{mapping.name}:{mapping.vector_type}"


def _interface(tree):
    tree.interface.clear()
    normal = tree.interface.new_socket("Normal", in_out="INPUT", socket_type="NodeSocketVector")
    normal.default_value = (0.0, 0.0, 0.0)  # zero (unlinked) stands for the shading normal
    normal.hide_value = True
    albedo = tree.interface.new_socket("Albedo", in_out="INPUT", socket_type="NodeSocketColor")
    albedo.default_value = (1.0, 1.0, 1.0, 1.0)
    tree.interface.new_socket("Irradiance", in_out="OUTPUT", socket_type="NodeSocketColor")
    tree.interface.new_socket("Diffuse", in_out="OUTPUT", socket_type="NodeSocketColor")


def _start(tree, world):
    """Clears the group and builds its inputs: (group input, group output, lookup normal, mapping)."""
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
    return (inp, out) + _live_rotation(tree, world, normalize.outputs["Vector"])


def _finish(tree, inp, out, irradiance):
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


def _build(tree, world, bands):
    inp, out, normal, mapping = _start(tree, world)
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
            _drive(coeff, channel, world, f'["{KEY}"]["sh"][{3 * index + channel}]', k)
        acc = node.outputs["Vector"]

    _finish(tree, inp, out, acc)
    tree[_TAG] = {"world": world, "method": "SH", "bands": bands, "mapping": mapping}


def _mapping(world):
    """The Mapping node turning the world's texture, or None (also when the setup is broken:
    the stored model still previews, only without live rotation)."""
    try:
        return world_io.mapping_node(world_io.find_environment(world)[0])
    except world_io.WorldError:
        return None


def _mapping_key(world):
    mapping = _mapping(world)
    return f"{mapping.name}:{mapping.vector_type}" if mapping else ""


def _tag(data):
    tag = data.get(_TAG)
    return tag.to_dict() if hasattr(tag, "to_dict") else {}


def model_group(world, method):
    """The world's existing node group for `method` ("SH" or "HAAR"), or None."""
    return next((g for g in bpy.data.node_groups
                 if _tag(g).get("world") == world and _tag(g).get("method") == method), None)


def _group(world, method):
    tree = model_group(world, method)
    if tree is None:
        tree = bpy.data.node_groups.new(f"Basis Lighting {'SH' if method == 'SH' else 'Haar'} ({world.name})",
                                        "ShaderNodeTree")
    return tree


def ensure_sh_group(world, bands):
    """The world's SH group for this band count: (tree, rebuilt). Kept as is when it matches."""
    tree = _group(world, "SH")
    tag = _tag(tree)
    if tag.get("bands") == bands and tag.get("mapping") == _mapping_key(world) and len(tree.nodes):
        return tree, False
    _build(tree, world, bands)
    return tree, True


def _map_name(world):
    return f"Basis Lighting Haar irradiance ({world.name})"


def haar_map(world):
    """The world's irradiance map image, created (empty) if missing."""
    image = next((im for im in bpy.data.images if im.get(_TAG) == world), None)
    if image is None:
        image = bpy.data.images.new(_map_name(world), *HAAR_MAP_SIZE, alpha=False, float_buffer=True)
        image.colorspace_settings.name = "Non-Color"  # irradiance values, no colour transform
        image.use_half_precision = False
        image[_TAG] = world
    return image


def sync_haar_map(world):
    """Recomputes the world's irradiance map if its stored terms changed; True if it did."""
    group = properties.read(world)
    n, index, rgb = storage.haar_terms(group)
    image = haar_map(world)
    digest = storage.model_digest(group)
    if image.get("basis_lighting_hash") == digest and image.has_data:
        return False
    width, height = image.size
    e = haar.irradiance_map(index, rgb, n, height, width)[::-1]  # Blender's rows run bottom first
    rgba = np.concatenate([e, np.ones(e.shape[:2] + (1,))], axis=-1).astype(np.float32)
    image.pixels.foreach_set(rgba.ravel())
    image.pack()  # generated pixels are otherwise lost on save
    image["basis_lighting_hash"] = digest
    image.update()
    return True


def sync_haar_maps():
    """Brings every world's Haar irradiance map up to date with its stored terms."""
    for world in bpy.data.worlds:
        group = world.get(KEY)
        if group is not None and group.get("method") == "HAAR":
            try:
                sync_haar_map(world)
            except storage.StorageError:
                pass  # inconsistent terms: keep the last good map; the panel reports it


def ensure_haar_group(world):
    """The Haar group sampling this world's irradiance map: (tree, rebuilt)."""
    tree = _group(world, "HAAR")
    image = haar_map(world)
    if _tag(tree).get("mapping") == _mapping_key(world) and len(tree.nodes):
        return tree, False
    inp, out, normal, mapping = _start(tree, world)
    env = tree.nodes.new("ShaderNodeTexEnvironment")
    env.image, env.interpolation, env.projection = image, "Linear", "EQUIRECTANGULAR"
    env.location = (250, 0)
    tree.links.new(normal, env.inputs["Vector"])
    _finish(tree, inp, out, env.outputs["Color"])
    tree[_TAG] = {"world": world, "method": "HAAR", "mapping": mapping}
    return tree, True


def store(world, group):
    """Writes a new property group and brings its node group live: (tree, rebuilt)."""
    if group["method"] == "HAAR":
        tree, rebuilt = ensure_haar_group(world)
        properties.write(world, group)
        sync_haar_map(world)
    else:
        tree, rebuilt = ensure_sh_group(world, group["bands"])
        properties.write(world, group)
        revalidate(tree)
    return tree, rebuilt


def ensure_model_group(world):
    """The node group of the world's stored model; a StorageError when nothing usable is stored."""
    group = properties.read(world)
    if group is not None and group.get("method") == "HAAR":
        storage.haar_terms(group)
        return ensure_haar_group(world)[0]
    return ensure_sh_group(world, sh.bands_of(len(storage.sh_coefficients(group))))[0]


def revalidate(tree):
    """Clears the invalid flag drivers get when evaluated before their property existed."""
    if tree.animation_data:
        for fcurve in tree.animation_data.drivers:
            fcurve.driver.is_valid = True


def preview_world(mat):
    """The World a preview material shows, or None when `mat` is not a preview material."""
    return mat.get(_TAG) if mat is not None else None


def preview_material(world):
    """The world's existing preview material, or None."""
    return next((m for m in bpy.data.materials if preview_world(m) == world), None)


def ensure_preview_material(tree):
    """The preview material of the group's world, showing its lighting through `tree`: emission
    of albedo * E / pi, what a white diffuse surface shows under the basis lighting."""
    world = _tag(tree)["world"]
    mat = preview_material(world) or bpy.data.materials.new(f"Basis Lighting Preview ({world.name})")
    mat[_TAG] = world
    shading = versions.node_tree(mat)
    nodes, links = shading.nodes, shading.links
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
