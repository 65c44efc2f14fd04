"""Each World's preview material: emission of albedo * E / pi through the world's node group,
what a white diffuse surface shows under the basis lighting."""
import bpy

from ...core.record.storage import MODEL_TAG
from .. import versions
from .common import tag_of

__all__ = ["world_of", "material", "ensure"]


def world_of(mat):
    """The World a preview material shows, or None when `mat` is not a preview material."""
    return mat.get(MODEL_TAG) if mat is not None else None


def material(world):
    """The world's existing preview material, or None."""
    return next((m for m in bpy.data.materials if world_of(m) == world), None)


def ensure(tree):
    """The preview material of the group's world, showing its lighting through `tree`: emission
    of albedo * E / pi, what a white diffuse surface shows under the basis lighting."""
    world = tag_of(tree)["world"]
    mat = material(world) or bpy.data.materials.new(f"Basis Lighting Preview ({world.name})")
    mat[MODEL_TAG] = world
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
