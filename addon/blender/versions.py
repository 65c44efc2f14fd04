"""What differs between the Blender lines the extension runs on (4.2 LTS to 5.3), in one place."""
import bpy

# 5.0 gave every World and Material a node tree (`use_nodes` is deprecated, always True) and
# renamed the EEVEE Next engine of 4.2 to 4.5 back to EEVEE.
FIVE = bpy.app.version >= (5, 0, 0)
EEVEE = "BLENDER_EEVEE" if FIVE else "BLENDER_EEVEE_NEXT"


def uses_nodes(data):
    """Whether a World or Material is shaded by its node tree; before 5.0 it may be off."""
    return FIVE or (data.use_nodes and data.node_tree is not None)


def node_tree(data):
    """The node tree of a World or Material the extension made: before 5.0 `worlds.new()` and
    `materials.new()` have none until `use_nodes` is switched on."""
    if not uses_nodes(data):
        data.use_nodes = True
    return data.node_tree


def raycast_nearest(node):
    """A Raycast node's Attribute from the target's element nearest the hit: a menu socket from
    5.0, the node's `mapping` before."""
    if "Interpolation" in node.inputs:
        node.inputs["Interpolation"].default_value = "Nearest"
    else:
        node.mapping = "NEAREST"
