"""What both node groups share: drivers that read the World without Python, the lookup normal
and reflection turned live by the world's Mapping rotation, the strength applied live, the
group's sockets, the lat-long lookups and float images they sample, and the tags that tie each
group to its world (names follow renames only loosely, so groups are found by tag).

Each world has one group whatever its model: its sockets are built once and kept, and a new
model rebuilds only the inside, so no projection can drop a link that a material made to it."""
import math

import bpy
import numpy as np

from ...core.basis import split_sum
from ...core.record.storage import (ATLAS, BAKED, BLOCK, KEY, LEVEL_KEY, LIGHTMAP, MAPPING_ROTATION, MODEL_TAG, RECT, SHADOWED,
                                    STRENGTH, SUNLIT)
from .. import world as world_io

__all__ = ["SOCKETS", "INSIDE", "interface", "driver_expression", "drive", "start", "reflection", "latlong",
           "finish", "sunlit", "live_key", "tag_of", "built_for", "model_group", "tree_for", "revalidate",
           "level_image", "float_image", "write_image", "atlas_image", "environment_brdf", "node", "mix"]

# The group's interface, what materials link to: (name, in_out, socket type).
# Occlusion scales the world's specular (maps and SH), not the sun's glint (1: nothing occluded).
SOCKETS = (("Normal", "INPUT", "NodeSocketVector"), ("Albedo", "INPUT", "NodeSocketColor"),
           ("Roughness", "INPUT", "NodeSocketFloat"), ("Irradiance", "OUTPUT", "NodeSocketColor"),
           ("Diffuse", "OUTPUT", "NodeSocketColor"), ("Specular", "OUTPUT", "NodeSocketColor"),
           ("Occlusion", "INPUT", "NodeSocketFloat"))
# A new socket's settings. A zero (unlinked) Normal stands for the shading normal; Specular is black
# without maps or SH.
_SETTINGS = {"Normal": {"default_value": (0.0, 0.0, 0.0), "hide_value": True},
             "Albedo": {"default_value": (1.0, 1.0, 1.0, 1.0)},
             "Roughness": {"default_value": 0.5, "min_value": 0.0, "max_value": 1.0},
             "Occlusion": {"default_value": 1.0, "min_value": 0.0, "max_value": 1.0}}

ATLAS_NODE = "Basis Lighting shadows"  # the group's Image Texture of the atlas, which relight.py fills in
_ON_ATLAS = "Basis Lighting texel baked"  # its node that is 1 on an object with a square in the atlas
SPLIT_SUM = "split_sum"  # LEVEL_KEY of the world's split-sum table image (R: A, G: B, B: M)
INSIDE = 7  # what groups are built like: a group built otherwise (an older version) is rebuilt


def driver_expression(k):
    """'v*k' with k as a plain Python float: repr() of a numpy 2 float reads 'np.float64(...)',
    which is not a simple expression, and with Auto Run off such a driver evaluates to 0."""
    k = float(k)
    return f"v*{k!r}" if k >= 0 else f"-v*{-k!r}"


def drive(socket, channel, world, data_path, k=1.0, per=None):
    """socket.default_value[channel] (channel None: a float socket) = k * (the World property at
    data_path), or with `per` that value over the World property at `per`, without Python."""
    fcurve = socket.driver_add("default_value") if channel is None else socket.driver_add("default_value", channel)
    driver = fcurve.driver
    driver.type = "SCRIPTED"
    driver.expression = "v/s" if per else driver_expression(k)
    for name, path in (("v", data_path), ("s", per)):
        if path:
            var = driver.variables.new()
            var.name, var.type = name, "SINGLE_PROP"
            var.targets[0].id_type = "WORLD"
            var.targets[0].id = world
            var.targets[0].data_path = path


def live_rotation(tree, world, normal, y=-250):
    """Turns a lookup direction with the world's Mapping rotation, so turning it needs no new
    projection: the stored lighting, rotated by M0 (mapping_rotation when projected), seen under
    the current M1 is the stored one at M0^T M1 n (POINT/VECTOR; M = R^T for TEXTURE)."""
    mapping = _mapping(world)
    if mapping is None:
        return normal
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
    return stored.outputs["Vector"]


def interface(tree):
    """Adds the sockets the group lacks (a new group, or one built before a socket was added) and
    keeps the others, and with them every link materials made; sockets of another making are
    built anew."""
    have = {(i.name, i.in_out, i.socket_type) for i in tree.interface.items_tree if i.item_type == "SOCKET"}
    if have == set(SOCKETS):  # in any order: Blender lists the outputs first
        return
    if not have <= set(SOCKETS):
        tree.interface.clear()
        have = set()
    users = [n for t in [m.node_tree for m in bpy.data.materials if m.node_tree] + list(bpy.data.node_groups)
             for n in t.nodes if n.type == "GROUP" and n.node_tree == tree]
    for name, io, kind in SOCKETS:
        if (name, io, kind) not in have:
            socket = tree.interface.new_socket(name, in_out=io, socket_type=kind)
            for setting, value in _SETTINGS.get(name, {}).items():
                setattr(socket, setting, value)
            for user in users if io == "INPUT" else ():  # Blender gives the nodes already there 0, not the default
                user.inputs[name].default_value = socket.default_value


def start(tree, world):
    """Clears the group's inside (not its sockets) and builds its inputs: (group input, group
    output, lookup normal, the shading normal before the world's rotation)."""
    tree.nodes.clear()
    tree.animation_data_clear()
    interface(tree)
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
    return inp, out, live_rotation(tree, world, normalize.outputs["Vector"]), normalize.outputs["Vector"]


def reflection(tree, world, normal, roughness):
    """The lookup direction of specular: the GGX lobe's dominant direction, the view's reflection
    about the (unit) shading normal r = reflect(-incoming, n) drawn towards n as the lobe widens,
    normalize(mix(n, r, (1 - a) (sqrt(1 - a) + a))), a = roughness^2 (Lagarde and de Rousiers
    2014: a rough surface seen at grazing reflects from nearer its normal than its mirror
    direction), turned like the normal."""
    geometry = node(tree, "ShaderNodeNewGeometry", at=(-300, -450))
    towards = node(tree, "ShaderNodeVectorMath", "SCALE", (-170, -450), i0=geometry.outputs["Incoming"], i3=-1.0)
    mirror = node(tree, "ShaderNodeVectorMath", "REFLECT", (-40, -450), i0=towards.outputs["Vector"], i1=normal)
    a = node(tree, "ShaderNodeMath", "MULTIPLY", (-300, -750), i0=roughness, i1=roughness)
    rest = node(tree, "ShaderNodeMath", "SUBTRACT", (-170, -750), i0=1.0, i1=a.outputs[0])
    rest.use_clamp = True  # a Roughness past 1 is 1
    root = node(tree, "ShaderNodeMath", "SQRT", (-40, -750), i0=rest.outputs[0])
    plus = node(tree, "ShaderNodeMath", "ADD", (90, -750), i0=root.outputs[0], i1=a.outputs[0])
    towards_r = node(tree, "ShaderNodeMath", "MULTIPLY", (220, -750), i0=rest.outputs[0], i1=plus.outputs[0])
    dominant = node(tree, "ShaderNodeVectorMath", "NORMALIZE", (220, -450),
                    i0=mix(tree, towards_r.outputs[0], normal, mirror.outputs["Vector"], (90, -450)))
    return live_rotation(tree, world, dominant.outputs["Vector"], y=-450)


def latlong(tree, image, direction, at):
    """The colour of a lat-long image along `direction` (an Environment Texture, bilinear). From
    Blender 5.0 a direction with an exactly zero component reads one wrong texel (any axis-aligned
    floor or wall), while 1e-30 reads right: adding 1e-20 to each component moves no component
    above 1e-13 in float32, and lifts the exact zeros off that case."""
    lift = tree.nodes.new("ShaderNodeVectorMath")
    lift.operation, lift.location = "ADD", (at[0] - 170, at[1])
    lift.inputs[1].default_value = (1e-20, 1e-20, 1e-20)
    tree.links.new(direction, lift.inputs[0])
    env = tree.nodes.new("ShaderNodeTexEnvironment")
    env.image, env.interpolation, env.projection, env.location = image, "Linear", "EQUIRECTANGULAR", at
    tree.links.new(lift.outputs["Vector"], env.inputs["Vector"])
    return env.outputs["Color"]


def _strength_factor(tree, world, group):
    """The world's strength now over the strength the stored model was projected under, as a
    socket (None when the strength is not live): a keyframed or edited strength needs no projection."""
    shader = world_io.live_strength(world) if STRENGTH in group else None
    if shader is None:
        return None
    value = tree.nodes.new("ShaderNodeValue")
    value.location, value.label = (2900, 400), "Strength now / projected"
    drive(value.outputs[0], None, world, f'node_tree.nodes["{shader.name}"].inputs["Strength"].default_value',
          per=f'["{KEY}"]["{STRENGTH}"]')
    return value.outputs[0]


def _scaled(tree, colour, factor, at):
    if factor is None:
        return colour
    node = tree.nodes.new("ShaderNodeVectorMath")
    node.operation, node.location = "SCALE", at
    tree.links.new(colour, node.inputs[0])
    tree.links.new(factor, node.inputs["Scale"])
    return node.outputs["Vector"]


def node(tree, kind, op=None, at=(0, 0), **inputs):
    """A new node with inputs given as i<index>=value: a socket links into it, anything else sets it."""
    made = tree.nodes.new(kind)
    if op:
        made.operation = op
    made.location = at
    for index, v in inputs.items():
        socket = made.inputs[int(index[1:])]
        if isinstance(v, bpy.types.NodeSocket):
            tree.links.new(v, socket)
        else:
            socket.default_value = v
    return made


def mix(tree, factor, a, b, at=(0, 0), label=""):
    """The vector mix(a, b, factor)."""
    made = tree.nodes.new("ShaderNodeMix")
    made.data_type, made.location, made.label = "VECTOR", at, label
    vector = lambda sockets, name: next(s for s in sockets if s.name == name and s.type == "VECTOR")
    for socket, v in ((made.inputs["Factor"], factor), (vector(made.inputs, "A"), a), (vector(made.inputs, "B"), b)):
        if isinstance(v, bpy.types.NodeSocket):
            tree.links.new(v, socket)
        else:
            socket.default_value = v
    return vector(made.outputs, "Result")


def _times_pi(tree, colour, at):
    node = tree.nodes.new("ShaderNodeVectorMath")
    node.operation, node.location = "SCALE", at
    node.inputs["Scale"].default_value = math.pi
    tree.links.new(colour, node.inputs[0])
    return node.outputs["Vector"]


def _texels(tree, world):
    """(the atlas's Image Texture node read at the object's texel, 1 on a texel-baked object),
    built once a tree: the lightmap (u, v) scaled into the object's square of the world's atlas,
    (u0, v0, size) read from the object plus the offset (du, dv, dsize) read through its
    instancer (a collection instance's copy of it, or the object's own), 0 where there are none
    (whatever shares the object's mesh or material, unbaked)."""
    nodes, links = tree.nodes, tree.links
    if nodes.get(ATLAS_NODE) is not None:
        return nodes[ATLAS_NODE], nodes[_ON_ATLAS].outputs["Value"]
    uv, rect, block = (nodes.new("ShaderNodeAttribute") for _ in range(3))
    uv.attribute_name, rect.attribute_type, rect.attribute_name = LIGHTMAP, "OBJECT", RECT
    block.attribute_type, block.attribute_name = "INSTANCER", BLOCK
    uv.location, rect.location, block.location = (2200, 1100), (2200, 900), (2200, 700)
    corner = nodes.new("ShaderNodeVectorMath")
    corner.operation, corner.location = "ADD", (2350, 900)
    links.new(rect.outputs["Vector"], corner.inputs[0])
    links.new(block.outputs["Vector"], corner.inputs[1])
    size = nodes.new("ShaderNodeSeparateXYZ")
    size.location = (2500, 900)
    links.new(corner.outputs["Vector"], size.inputs[0])
    place = nodes.new("ShaderNodeVectorMath")
    place.operation, place.location = "MULTIPLY_ADD", (2650, 1100)
    links.new(uv.outputs["Vector"], place.inputs[0])
    scale = nodes.new("ShaderNodeCombineXYZ")
    scale.location = (2650, 900)
    for k in range(3):  # uv * (size, size, size) + (u0, v0, size): the sum's Z is not read
        links.new(size.outputs["Z"], scale.inputs[k])
    links.new(scale.outputs[0], place.inputs[1])
    links.new(corner.outputs["Vector"], place.inputs[2])
    image = nodes.new("ShaderNodeTexImage")
    # Closest: EEVEE's mipmaps of a generated float image rewritten from Python stay those of its
    # first upload (seen here: scrambled texels under Linear), and at Auto a texel is half a pixel.
    image.image, image.interpolation, image.extension = level_image(world, ATLAS), "Closest", "EXTEND"
    image.name, image.location = ATLAS_NODE, (2800, 1100)
    links.new(place.outputs["Vector"], image.inputs["Vector"])
    baked = nodes.new("ShaderNodeMath")
    baked.operation, baked.location, baked.name = "GREATER_THAN", (2800, 900), _ON_ATLAS
    baked.inputs[1].default_value = 0.0
    links.new(size.outputs["Z"], baked.inputs[0])
    return image, baked.outputs["Value"]


def _shadowed(tree, world, irradiance):
    """E, or on a baked mesh pi times its relit value (relight.py), which is already at the live
    strength and rotation: per vertex mix(E, pi * shadowed, baked), baked being 0 on other
    meshes, and over that per texel where the object has a square in the atlas."""
    nodes = tree.nodes
    colour, baked = nodes.new("ShaderNodeAttribute"), nodes.new("ShaderNodeAttribute")
    colour.attribute_name, baked.attribute_name = SHADOWED, BAKED
    colour.location, baked.location = (2750, 700), (2750, 500)
    vertices = mix(tree, baked.outputs["Fac"], irradiance, _times_pi(tree, colour.outputs["Vector"], (2950, 700)),
                    (3100, 400), "Shadowed where baked")
    image, on = _texels(tree, world)
    return mix(tree, on, vertices, _times_pi(tree, image.outputs["Color"], (2950, 1100)), (3100, 800),
               "Shadowed per texel")


def sunlit(tree, world, at):
    """1 where the bake's ray to the sun got through (relight.py), 0 where it did not, 1 unbaked:
    per vertex 1 + baked (sunlit - 1), and over that the atlas's alpha per texel."""
    seen, baked = tree.nodes.new("ShaderNodeAttribute"), tree.nodes.new("ShaderNodeAttribute")
    seen.attribute_name, baked.attribute_name = SUNLIT, BAKED
    seen.location, baked.location = at, (at[0], at[1] - 200)
    less = node(tree, "ShaderNodeMath", "SUBTRACT", (at[0] + 150, at[1]), i0=seen.outputs["Fac"], i1=1.0)
    vertices = node(tree, "ShaderNodeMath", "MULTIPLY_ADD", (at[0] + 300, at[1]), i0=less.outputs[0],
                    i1=baked.outputs["Fac"], i2=1.0).outputs[0]
    image, on = _texels(tree, world)
    step = node(tree, "ShaderNodeMath", "SUBTRACT", (at[0] + 450, at[1]), i0=image.outputs["Alpha"], i1=vertices)
    return node(tree, "ShaderNodeMath", "MULTIPLY_ADD", (at[0] + 600, at[1]), i0=step.outputs[0], i1=on,
                i2=vertices).outputs[0]


def finish(tree, world, group, inp, out, irradiance, specular=None):
    """The outputs: Irradiance, Diffuse = albedo * E / pi and Specular, each times the live
    strength; a baked mesh's Irradiance and Diffuse are shadowed. Specular is not."""
    nodes, links = tree.nodes, tree.links
    factor = _strength_factor(tree, world, group)
    irradiance = _shadowed(tree, world, _scaled(tree, irradiance, factor, (3000, 200)))
    if specular is not None:
        links.new(_scaled(tree, specular, factor, (3000, -200)), out.inputs["Specular"])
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


def live_key(world, group):
    """What the live nodes of a group for `group` follow in this world (its Mapping node and the
    shader whose strength is applied live), and how groups are built (INSIDE), as a tag value."""
    mapping = _mapping(world)
    shader = world_io.live_strength(world) if STRENGTH in group else None
    return (f"{INSIDE}|" + (f"{mapping.name}:{mapping.vector_type}" if mapping else "")
            + (f"|{shader.name}" if shader else ""))


def tag_of(data):
    tag = data.get(MODEL_TAG)
    return tag.to_dict() if hasattr(tag, "to_dict") else {}


def built_for(tree, wanted):
    """Whether the group's inside was built for `wanted` (its tag's fields), so it can be kept."""
    tag = tag_of(tree)
    return len(tree.nodes) > 0 and all(tag.get(k) == v for k, v in wanted.items())


def model_group(world):
    """The world's existing node group, or None."""
    return next((g for g in bpy.data.node_groups if tag_of(g).get("world") == world), None)


def tree_for(world):
    """The world's node group, made (empty) if it has none."""
    return model_group(world) or bpy.data.node_groups.new(f"Basis Lighting ({world.name})", "ShaderNodeTree")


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


def _split_sum_image(world):
    """The world's split-sum texture image, written when it is made or holds a table of another
    size (an older version's 32^2 one)."""
    pixels = split_sum.texture()
    image = level_image(world, SPLIT_SUM)
    if image is None or tuple(image.size) != pixels.shape[1::-1]:
        image = float_image(f"Basis Lighting split sum ({world.name})", world, pixels.shape[1], pixels.shape[0],
                            level=SPLIT_SUM)
        write_image(image, pixels[::-1])  # rows: roughness 0 at the bottom
    return image


def environment_brdf(tree, world, n_v, roughness, at):
    """(A, B, M) of the split sum at (n.v, roughness) (core.basis.split_sum), from its texture
    image read Closest."""
    low = split_sum.LOWEST_NV
    u = node(tree, "ShaderNodeMath", "MULTIPLY_ADD", at, i0=n_v, i1=1 / (1 - low), i2=-low / (1 - low))
    where = node(tree, "ShaderNodeCombineXYZ", at=(at[0] + 150, at[1]), i0=u.outputs[0], i1=roughness)
    look = node(tree, "ShaderNodeTexImage", at=(at[0] + 300, at[1]), i0=where.outputs[0])
    look.image, look.interpolation, look.extension = _split_sum_image(world), "Closest", "EXTEND"
    abm = node(tree, "ShaderNodeSeparateXYZ", at=(at[0] + 550, at[1]), i0=look.outputs["Color"])
    return abm.outputs["X"], abm.outputs["Y"], abm.outputs["Z"]


def atlas_image(world):
    """The world's atlas of relit texels (relight.py), made on a first texel bake, and set in the
    world's group."""
    image = float_image(f"Basis Lighting shadows ({world.name})", world, 4, 4, level=ATLAS)
    if image.alpha_mode != "CHANNEL_PACKED":  # its alpha, the sun's share, must not touch the colour
        image.alpha_mode = "CHANNEL_PACKED"
    tree = model_group(world)
    node = tree.nodes.get(ATLAS_NODE) if tree is not None else None
    if node is not None and node.image != image:
        node.image = image
    return image
