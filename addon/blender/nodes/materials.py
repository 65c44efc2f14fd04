"""The Materials shading: the artist's own materials under the basis lighting. Each material gets
a twin once, a copy in which every BSDF the preview reads becomes the emission of what it
reflects of the world's group:

- diffuse = base (1 - metallic) E(n) / pi (the group's Diffuse: shadowed where baked), less what
  a dielectric's specular layer reflects first (as Cycles' Principled BSDF keeps energy);
- specular = the prefiltered radiance along the reflection at the pixel's roughness (the group's
  Specular) x the split-sum environment BRDF F0 A + B (core.basis.split_sum, read from a small
  table image at (n.v, roughness)), x 1 + F0 (1 / (A + B) - 1) for the light that multiple
  scattering between microfacets adds back (Fdez-Aguera 2019), as Cycles' Multiscatter GGX does;
  the world's part (not the sun's glint) x the specular occlusion of EEVEE's Ambient Occlusion
  node (_occlusion, the group's Occlusion input): the basis lighting knows nothing of the scene's
  geometry, and a bake shadows the diffuse and the sun's glint only;
- emission added, alpha through a Transparent BSDF as the material blends.

Textures, Normal Map and Bump nodes stay wired as the artist wired them, so they drive the group's
Albedo, Roughness and Normal per pixel; the images behind normals are read at level 0, bilinearly
(texels), so a pixel's samples shade its texels' own normals. Mix and Add Shader mix the emissions.
A tree with a shader the preview cannot read (an OSL script, a group that makes shaders,
Subsurface, ...) gets no twin: that material shows the clay, and unreadable() says why. The
artist's material is never edited; a twin is rebuilt when its material changes (follow_all)."""
import hashlib

import bpy

from ...core.record.storage import MODEL_TAG
from .. import versions
from . import preview
from .common import environment_brdf, interface, mix, model_group, node, tag_of

__all__ = ["TWIN_OF", "unreadable", "signature", "texels", "twin", "twins", "follow_all", "remove_unused"]

TWIN_OF = "basis_lighting_twin_of"  # twin material: the artist's material it shows
_BUILT_FROM = "basis_lighting_built_from"  # twin material: signature() of the material when built
_READ = {"BSDF_PRINCIPLED", "BSDF_DIFFUSE", "BSDF_GLOSSY"}
_KEPT = {"EMISSION", "MIX_SHADER", "ADD_SHADER", "BSDF_TRANSPARENT", "HOLDOUT"}
_BUILT = 6  # how twins are built (in their signature): a twin built otherwise (an older version) is rebuilt


def _output(tree):
    """The material output EEVEE renders, or None."""
    outputs = [n for n in tree.nodes if n.type == "OUTPUT_MATERIAL" and n.target in ("ALL", "EEVEE")]
    return next((n for n in outputs if n.is_active_output), outputs[0] if outputs else None)


def _upstream(node_):
    """Every node that feeds `node_`, itself included."""
    seen, todo = set(), [node_]
    while todo:
        n = todo.pop()
        if n.name not in seen:
            seen.add(n.name)
            todo += [link.from_node for socket in n.inputs for link in socket.links]
    return [n for n in node_.id_data.nodes if n.name in seen]


def unreadable(mat):
    """Why the preview cannot read the material's tree, in words naming it, or None."""
    tree = mat.node_tree if versions.uses_nodes(mat) else None
    if tree is None:
        return f"'{mat.name}' uses no nodes"
    output = _output(tree)
    if output is None or not output.inputs["Surface"].is_linked:
        return f"'{mat.name}' has no Material Output with a Surface"
    for n in _upstream(output):
        makes_shader = any(s.type == "SHADER" for s in n.outputs)
        if n.type == "SCRIPT":
            return f"'{mat.name}': '{n.name}' is an OSL script"
        if makes_shader and n.type == "GROUP":
            return f"'{mat.name}': the group '{n.node_tree.name if n.node_tree else n.name}' makes shaders"
        if makes_shader and n.type not in _READ | _KEPT:
            return f"'{mat.name}': '{n.name}' is a {n.bl_label} shader, which the preview does not read"
    return None


def signature(mat):
    """A digest of what a twin is built from: the material's nodes, values, links and blending."""
    tree = mat.node_tree if versions.uses_nodes(mat) else None
    parts = [_BUILT, getattr(mat, "blend_method", ""), getattr(mat, "surface_render_method", "")]
    if tree is None:
        return hashlib.sha1(repr(parts).encode()).hexdigest()[:16]
    for n in sorted(tree.nodes, key=lambda n: n.name):
        parts.append((n.name, n.bl_idname, getattr(n, "image", None) and n.image.name,
                      getattr(n, "interpolation", None),
                      getattr(n, "node_tree", None) and n.node_tree.name,
                      [repr(getattr(s, "default_value", None)) if not s.is_linked else "linked" for s in n.inputs]))
    parts += sorted((l.from_node.name, l.from_socket.identifier, l.to_node.name, l.to_socket.identifier)
                    for l in tree.links)
    return hashlib.sha1(repr(parts).encode()).hexdigest()[:16]


def _value(socket):
    """What feeds an input socket: the socket linked into it, or its value (a colour's RGB)."""
    if socket.is_linked:
        return socket.links[0].from_socket
    v = socket.default_value
    return tuple(v)[:3] if hasattr(v, "__len__") else v


def _dielectric_f0(tree, ior, level, tint, at):
    """A dielectric's F0: ((ior - 1) / (ior + 1))^2 x 2 level (Principled's Specular IOR Level, 0.5
    neutral), tinted."""
    minus = node(tree, "ShaderNodeMath", "SUBTRACT", at, i0=ior, i1=1.0)
    plus = node(tree, "ShaderNodeMath", "ADD", (at[0], at[1] - 150), i0=ior, i1=1.0)
    ratio = node(tree, "ShaderNodeMath", "DIVIDE", (at[0] + 150, at[1]), i0=minus.outputs[0], i1=plus.outputs[0])
    square = node(tree, "ShaderNodeMath", "POWER", (at[0] + 300, at[1]), i0=ratio.outputs[0], i1=2.0)
    scaled = node(tree, "ShaderNodeMath", "MULTIPLY", (at[0] + 450, at[1]), i0=square.outputs[0], i1=level)
    doubled = node(tree, "ShaderNodeMath", "MULTIPLY", (at[0] + 600, at[1]), i0=scaled.outputs[0], i1=2.0)
    f0 = node(tree, "ShaderNodeMath", "MINIMUM", (at[0] + 750, at[1]), i0=doubled.outputs[0], i1=1.0)
    tinted = node(tree, "ShaderNodeVectorMath", "SCALE", (at[0] + 900, at[1]), i0=tint, i3=f0.outputs[0])
    return f0.outputs[0], tinted.outputs["Vector"]


def _occlusion(tree, normal, facing, roughness, at):
    """Specular occlusion from ambient occlusion (Lagarde and de Rousiers 2014):
    clamp((max(n.v, 0) + AO)^(2^(-16 roughness - 1)) - 1 + AO), so a rough lobe loses what AO
    does and a smooth one only where AO is deep or n.v grazing. AO is EEVEE's Ambient Occlusion
    node, the screen-space horizon scan EEVEE's own world lighting is occluded by (measured on the
    imported DamagedHelmet against Cycles under sunset, preview at 128 px: 17.1 % without, 16.5 %
    with AO itself, 16.0 % with this; EEVEE's own 16.7 %)."""
    x, y = at
    ao = node(tree, "ShaderNodeAmbientOcclusion", at=(x, y))
    if isinstance(normal, bpy.types.NodeSocket):
        tree.links.new(normal, ao.inputs["Normal"])
    power = node(tree, "ShaderNodeMath", "MULTIPLY_ADD", (x, y - 200), i0=roughness, i1=-16.0, i2=-1.0)
    power = node(tree, "ShaderNodeMath", "POWER", (x + 150, y - 200), i0=2.0, i1=power.outputs[0])
    open_ = node(tree, "ShaderNodeMath", "MAXIMUM", (x + 150, y), i0=facing, i1=0.0)
    base = node(tree, "ShaderNodeMath", "ADD", (x + 300, y), i0=open_.outputs[0], i1=ao.outputs["AO"])
    raised = node(tree, "ShaderNodeMath", "POWER", (x + 450, y), i0=base.outputs[0], i1=power.outputs[0])
    less = node(tree, "ShaderNodeMath", "ADD", (x + 600, y), i0=raised.outputs[0], i1=ao.outputs["AO"])
    occlusion = node(tree, "ShaderNodeMath", "SUBTRACT", (x + 750, y), i0=less.outputs[0], i1=1.0)
    occlusion.use_clamp = True
    return occlusion.outputs[0]


def _lit(tree, world, group, base, metallic, roughness, normal, f0=None, dielectric=None, at=(0, 0)):
    """The colour a BSDF reflects of the group's lighting: diffuse of base (1 - metallic) (none
    without `dielectric`, a Glossy), specular of F0 = mix(dielectric's, base, metallic) (none
    without `f0`, a Diffuse BSDF); `dielectric` is the scalar F0 its diffuse loses light to."""
    x, y = at
    g = tree.nodes.new("ShaderNodeGroup")
    g.node_tree, g.location = group, (x + 900, y)
    if isinstance(normal, bpy.types.NodeSocket):
        tree.links.new(normal, g.inputs["Normal"])
    if isinstance(roughness, bpy.types.NodeSocket):
        tree.links.new(roughness, g.inputs["Roughness"])
    else:
        g.inputs["Roughness"].default_value = roughness
    keep = node(tree, "ShaderNodeMath", "SUBTRACT", (x, y), i0=1.0, i1=metallic)
    albedo = node(tree, "ShaderNodeVectorMath", "SCALE", (x + 150, y), i0=base, i3=keep.outputs[0])
    tree.links.new(albedo.outputs["Vector"], g.inputs["Albedo"])
    geometry = node(tree, "ShaderNodeNewGeometry", at=(x, y - 300))
    shading = normal if isinstance(normal, bpy.types.NodeSocket) else geometry.outputs["Normal"]
    facing = node(tree, "ShaderNodeVectorMath", "DOT_PRODUCT", (x + 150, y - 300), i0=shading,
                  i1=geometry.outputs["Incoming"])
    a, b, _ = environment_brdf(tree, world, facing.outputs["Value"], roughness, (x + 300, y - 300))
    diffuse = g.outputs["Diffuse"]
    if dielectric is not None and f0 is not None:  # the diffuse under a dielectric's specular layer
        layer = node(tree, "ShaderNodeMath", "MULTIPLY_ADD", (x + 1100, y + 200), i0=dielectric, i1=a, i2=b)
        left = node(tree, "ShaderNodeMath", "SUBTRACT", (x + 1250, y + 200), i0=1.0, i1=layer.outputs[0])
        diffuse = node(tree, "ShaderNodeVectorMath", "SCALE", (x + 1400, y + 200), i0=diffuse,
                       i3=left.outputs[0]).outputs["Vector"]
    if f0 is None:
        return diffuse
    f0 = mix(tree, metallic, f0, base, (x + 900, y - 450)) if dielectric is not None else f0
    brdf = node(tree, "ShaderNodeVectorMath", "MULTIPLY_ADD", (x + 1100, y - 300), i0=f0, i1=a, i2=b)
    white = node(tree, "ShaderNodeMath", "ADD", (x + 1100, y - 450), i0=a, i1=b)
    gain = node(tree, "ShaderNodeMath", "DIVIDE", (x + 1250, y - 450), i0=1.0, i1=white.outputs[0])
    lost = node(tree, "ShaderNodeMath", "SUBTRACT", (x + 1400, y - 450), i0=gain.outputs[0], i1=1.0)
    back = node(tree, "ShaderNodeVectorMath", "MULTIPLY_ADD", (x + 1550, y - 450), i0=f0, i1=lost.outputs[0],
                i2=(1.0, 1.0, 1.0))
    both = node(tree, "ShaderNodeVectorMath", "MULTIPLY", (x + 1700, y - 300), i0=brdf.outputs["Vector"],
                i1=back.outputs["Vector"])
    specular = node(tree, "ShaderNodeVectorMath", "MULTIPLY", (x + 1850, y - 300), i0=g.outputs["Specular"],
                    i1=both.outputs["Vector"])
    tree.links.new(_occlusion(tree, normal, facing.outputs["Value"], roughness, (x + 1100, y - 700)),
                   g.inputs["Occlusion"])
    if dielectric is None:
        return specular.outputs["Vector"]
    return node(tree, "ShaderNodeVectorMath", "ADD", (x + 2000, y), i0=diffuse,
                i1=specular.outputs["Vector"]).outputs["Vector"]


def _emission(tree, colour, alpha, at):
    """An Emission shader of `colour`, over a Transparent BSDF by `alpha` where it is not 1."""
    shader = node(tree, "ShaderNodeEmission", at=at, i0=colour, i1=1.0).outputs[0]
    if not isinstance(alpha, bpy.types.NodeSocket) and alpha >= 1.0:
        return shader
    clear = node(tree, "ShaderNodeBsdfTransparent", at=(at[0], at[1] - 150))
    return node(tree, "ShaderNodeMixShader", at=(at[0] + 200, at[1]), i0=alpha, i1=clear.outputs[0],
                i2=shader).outputs[0]


def _replace(tree, world, group, bsdf):
    """Puts the emission of what `bsdf` reflects in its place."""
    at = (bsdf.location[0] - 2200, bsdf.location[1] - 600)
    inputs = bsdf.inputs
    normal = _value(inputs["Normal"])
    if bsdf.type == "BSDF_PRINCIPLED":
        base, metallic, roughness = _value(inputs["Base Color"]), _value(inputs["Metallic"]), _value(inputs["Roughness"])
        dielectric, f0 = _dielectric_f0(tree, _value(inputs["IOR"]), _value(inputs["Specular IOR Level"]),
                                        _value(inputs["Specular Tint"]), (at[0], at[1] + 400))
        colour = _lit(tree, world, group, base, metallic, roughness, normal, f0, dielectric, at)
        glow = node(tree, "ShaderNodeVectorMath", "SCALE", (at[0] + 2000, at[1] + 300),
                    i0=_value(inputs["Emission Color"]), i3=_value(inputs["Emission Strength"]))
        colour = node(tree, "ShaderNodeVectorMath", "ADD", (at[0] + 2150, at[1]), i0=colour,
                      i1=glow.outputs["Vector"]).outputs["Vector"]
        alpha = _value(inputs["Alpha"])
    elif bsdf.type == "BSDF_DIFFUSE":
        colour = _lit(tree, world, group, _value(inputs["Color"]), 0.0, 1.0, normal, at=at)
        alpha = 1.0
    else:  # Glossy: a metal of its colour
        colour = _lit(tree, world, group, _value(inputs["Color"]), 1.0, _value(inputs["Roughness"]), normal,
                      f0=_value(inputs["Color"]), at=at)
        alpha = 1.0
    shader = _emission(tree, colour, alpha, (bsdf.location[0], bsdf.location[1]))
    for link in list(bsdf.outputs[0].links):
        tree.links.new(shader, link.to_socket)
    tree.nodes.remove(bsdf)


def twins(world):
    """The world's twin materials."""
    return [m for m in bpy.data.materials if m.get(TWIN_OF) is not None and m.get(MODEL_TAG) == world]


def texels(tree, image_node):
    """Reads `image_node`'s image at level 0, bilinearly: four Closest taps at the texels around
    the point, mixed by its place between them. So each of a pixel's samples shades its own
    texels' normals, and the pixel is the mean of their shading, as a path tracer's is. EEVEE's
    Linear reads a minified image's mipmap, which shades the mean normal: a normal-mapped surface
    seen small turns smooth and its glints gather into a pixel or two. Its Cubic reads a B-spline,
    which blurs features a few texels wide. Measured on 5.3.1 against Cycles (the materials
    bench's assets at 128 px; Cubic / Linear / these taps, EEVEE's own):
    the BoomBox (256-texel maps) under city 33.4 / 13.4 / 12.8 % (17.2), under sunrise
    25.7 / 19.8 / 16.0 % (18.3); the DamagedHelmet (2048-texel maps) under forest
    18.4 / 26.9 / 17.3 % (96.9), under sunset 14.9 / 15.2 / 15.4 % (16.7). An image it cannot tap
    (not flat, tiled, a movie, no texels) keeps its own read."""
    image = image_node.image
    if image is None or image_node.projection != "FLAT" or image.source not in ("FILE", "GENERATED") \
            or 0 in image.size[:]:
        return
    x, y = image_node.location
    size = (float(image.size[0]), float(image.size[1]), 1.0)
    where = image_node.inputs["Vector"].links[0].from_socket if image_node.inputs["Vector"].is_linked \
        else node(tree, "ShaderNodeTexCoord", at=(x - 900, y)).outputs["UV"]
    place = node(tree, "ShaderNodeVectorMath", "MULTIPLY_ADD", (x - 750, y), i0=where, i1=size,
                 i2=(-0.5, -0.5, 0.0)).outputs["Vector"]
    corner = node(tree, "ShaderNodeVectorMath", "FLOOR", (x - 600, y), i0=place).outputs["Vector"]
    between = node(tree, "ShaderNodeSeparateXYZ", at=(x - 450, y + 200),
                   i0=node(tree, "ShaderNodeVectorMath", "FRACTION", (x - 600, y + 200), i0=place).outputs["Vector"])
    taps = []
    for k, offset in enumerate(((0.5, 0.5), (1.5, 0.5), (0.5, 1.5), (1.5, 1.5))):
        at = node(tree, "ShaderNodeVectorMath", "ADD", (x - 450, y - 150 * k), i0=corner, i1=(*offset, 0.0))
        at = node(tree, "ShaderNodeVectorMath", "DIVIDE", (x - 300, y - 150 * k), i0=at.outputs["Vector"], i1=size)
        tap = node(tree, "ShaderNodeTexImage", at=(x - 150, y - 300 * k), i0=at.outputs["Vector"])
        tap.image, tap.extension, tap.interpolation = image, image_node.extension, "Closest"
        taps.append(tap.outputs["Color"])
    across = [mix(tree, between.outputs["X"], a, b, (x + 100, y - 300 * k)) for k, (a, b) in
              enumerate((taps[:2], taps[2:]))]
    read = mix(tree, between.outputs["Y"], *across, (x + 250, y))
    for link in list(image_node.outputs["Color"].links):
        tree.links.new(read, link.to_socket)


def _normals_at_level_0(bsdfs):
    """The images behind the BSDFs' normals read at level 0 (texels); colours and roughness keep
    their mipmaps, as shading is linear in colour and a roughness map read at full resolution
    moved the assets both ways (5.3.1, through Cubic: the helmet under sunset 16.6 to 17.1 %, the
    BoomBox under studio 64.5 to 60.1 %)."""
    images = {n.name: n for bsdf in bsdfs for socket in bsdf.inputs if socket.name == "Normal" and socket.is_linked
              for n in _upstream(socket.links[0].from_node) if n.type == "TEX_IMAGE" and n.interpolation == "Linear"}
    for n in images.values():
        texels(n.id_data, n)


def _build(mat, world, group):
    made = mat.copy()
    made.name = f"{mat.name} (Basis Lighting)"
    made[TWIN_OF], made[MODEL_TAG], made[_BUILT_FROM] = mat, world, signature(mat)
    tree = made.node_tree
    bsdfs = [n for n in _upstream(_output(tree)) if n.type in _READ]
    _normals_at_level_0(bsdfs)
    for bsdf in bsdfs:
        _replace(tree, world, group, bsdf)
    return made


def twin(mat, group):
    """The twin of `mat` under the world of `group` (made once, rebuilt when `mat` changed since),
    or None where unreadable() says why not."""
    if mat is None or unreadable(mat):
        return None
    world = tag_of(group)["world"]
    found = next((m for m in twins(world) if m[TWIN_OF] == mat), None)
    if found is not None and found.get(_BUILT_FROM) == signature(mat):
        return found
    interface(group)  # a group from an older version gains the sockets the twin links to (until rebuilt)
    made = _build(mat, world, group)
    if found is not None:  # every slot showing the old twin shows the new one, under its name
        found.user_remap(made)
        name = found.name
        bpy.data.materials.remove(found)
        made.name = name
    return made


def follow_all(depsgraph):
    """After updates that touch materials: rebuilds each twin whose material changed, and puts
    the clay in the place of one whose material the preview can no longer read."""
    if not any(isinstance(u.id, (bpy.types.Material, bpy.types.ShaderNodeTree)) for u in depsgraph.updates):
        return
    for made in [m for m in bpy.data.materials if m.get(TWIN_OF) is not None]:
        own, world = made[TWIN_OF], made.get(MODEL_TAG)
        group = model_group(world)
        if group is None or own.get(TWIN_OF) is not None or made.get(_BUILT_FROM) == signature(own):
            continue
        clay = preview.material(world)
        if unreadable(own) and clay is not None:
            made.user_remap(clay)
            bpy.data.materials.remove(made)
        elif not unreadable(own):
            twin(own, group)


def remove_unused():
    """Drops the twins that no object of a scene shows (those of deleted objects' meshes too)."""
    shown = {slot.material for o in bpy.data.objects if o.users_scene for slot in o.material_slots}
    for made in [m for m in bpy.data.materials if m.get(TWIN_OF) is not None and m not in shown]:
        bpy.data.materials.remove(made)

