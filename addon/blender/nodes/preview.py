"""Each World's preview material: emission of albedo * E / pi through the world's node group,
what a white diffuse surface shows under the basis lighting, or of its Specular output (the
prefiltered radiance along the reflection at the material's Roughness), or of both added. Under
the Materials shading it is the clay of the slots whose own material the preview cannot read
(materials.py gives the others twins)."""
import bpy

from ...core.record.storage import MODEL_TAG
from .. import versions
from .common import tag_of

__all__ = ["SHADINGS", "SHADING_KEY", "world_of", "material", "shading_of", "group_node", "ensure", "follow"]

SHADINGS = (("DIFFUSE", "Diffuse", "albedo * E / pi: a white diffuse surface"),
            ("SPECULAR", "Specular", "The prefiltered radiance along the reflection, at the Roughness"),
            ("BOTH", "Both", "Diffuse plus Specular"),
            ("MATERIALS", "Materials", "Each object's own materials (base colour, metallic, roughness, normal and "
                                       "emission, textured or not) lit by the basis lighting; clay where unreadable"))
SHADING_KEY = "basis_lighting_shading"  # preview materials: which output they show


def world_of(mat):
    """The World a preview material shows, or None when `mat` is not a preview material."""
    return mat.get(MODEL_TAG) if mat is not None else None


def material(world):
    """The world's existing preview material, or None."""
    return next((m for m in bpy.data.materials if world_of(m) == world), None)


def shading_of(mat):
    """Which output a preview material shows (SHADINGS), DIFFUSE by default."""
    return mat.get(SHADING_KEY, "DIFFUSE") if mat is not None else "DIFFUSE"


def group_node(mat):
    """The preview material's group node, or None."""
    tree = versions.node_tree(mat) if mat is not None else None
    return next((n for n in tree.nodes if n.type == "GROUP"), None) if tree else None


def ensure(tree, shading=None):
    """The preview material of the group's world, showing its lighting through `tree` as emission
    of `shading` (default: what it showed, else DIFFUSE), keeping the Roughness it had."""
    world = tag_of(tree)["world"]
    mat = material(world) or bpy.data.materials.new(f"Basis Lighting Preview ({world.name})")
    mat[MODEL_TAG] = world
    mat[SHADING_KEY] = shading = shading or shading_of(mat)
    old = group_node(mat)
    roughness = old.inputs["Roughness"].default_value if old is not None and "Roughness" in old.inputs else 0.5
    nodes, links = versions.node_tree(mat).nodes, versions.node_tree(mat).links
    nodes.clear()
    group = nodes.new("ShaderNodeGroup")
    group.node_tree = tree
    group.inputs["Roughness"].default_value = roughness
    emission = nodes.new("ShaderNodeEmission")
    emission.inputs["Strength"].default_value = 1.0
    output = nodes.new("ShaderNodeOutputMaterial")
    if shading == "BOTH":
        both = nodes.new("ShaderNodeVectorMath")
        both.operation, both.location = "ADD", (200, -150)
        links.new(group.outputs["Diffuse"], both.inputs[0])
        links.new(group.outputs["Specular"], both.inputs[1])
        links.new(both.outputs["Vector"], emission.inputs["Color"])
    else:
        links.new(group.outputs["Specular" if shading == "SPECULAR" else "Diffuse"], emission.inputs["Color"])
    links.new(emission.outputs["Emission"], output.inputs["Surface"])
    emission.location, output.location = (350, 0), (550, 0)
    return mat


def follow(tree):
    """Points the world's preview material at `tree` when it shows another group (a file saved
    before each world had one group), keeping its shading and Roughness."""
    mat = material(tag_of(tree)["world"])
    node = group_node(mat)
    if mat is not None and (node is None or node.node_tree != tree):
        ensure(tree)
