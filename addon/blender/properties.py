"""The coefficient property group on the World, read and written whole (its layout: core.record.storage)."""
from ..core.record.storage import KEY, at_strength
from . import world as world_io


def read(world):
    """The stored group as a plain dict, or None."""
    group = world.get(KEY) if world is not None else None
    return group.to_dict() if hasattr(group, "to_dict") else None


def write(world, group):
    """Replaces the whole group at once, so a failure before this call leaves the old one intact."""
    world[KEY] = group
    world.update_tag()  # otherwise drivers keep reading the depsgraph's stale copy (DESIGN.md)


def current(world):
    """The stored group as the world lights now (None when nothing is stored): the node group
    applies a changed strength live, and so do exports through this."""
    group, shader = read(world), world_io.live_strength(world)
    return group and at_strength(group, shader.inputs["Strength"].default_value if shader else None)
