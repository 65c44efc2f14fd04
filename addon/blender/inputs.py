"""What a projection read from the world, as one short digest per aspect (image, colour space,
strength, mapping, projection, colour, nodes), so a stored model can say what changed since.

The digests describe the nodes that feed the World Output's Surface: each one's settings,
unlinked input values and links, and each image's source, file (size and modification time),
packed size, generated settings and, while it has unsaved edits, its pixels. The Mapping
rotation of an Environment Texture read directly is left out: the node group follows it live.
"""
import hashlib
import os

import bpy
import numpy as np

from . import versions
from . import world as world_io

__all__ = ["ASPECTS", "digests", "changed"]

ASPECTS = ("image", "colour space", "strength", "mapping", "projection", "colour", "nodes")  # in the order named
_LAYOUT_PROPS = {"location", "location_absolute", "width", "height", "name", "label", "parent", "use_custom_color",
                 "color", "select", "show_options", "show_preview", "hide", "mute", "show_texture",
                 "warning_propagation"}


def _image_items(image):
    if image is None:
        yield "image", None
        return
    path = os.path.normpath(bpy.path.abspath(image.filepath, library=image.library)) if image.source == "FILE" else ""
    stat = os.stat(path) if path and os.path.isfile(path) else None
    packed = image.packed_file.size if image.packed_file else None
    size = () if path and not packed else tuple(image.size)  # a file's is in its stat, and asking would decode it
    yield "image", (image.name, image.source, path, stat and (stat.st_size, stat.st_mtime_ns), packed, size)
    if image.source == "GENERATED":
        yield "image", (image.generated_type, image.generated_width, image.generated_height,
                        tuple(image.generated_color), image.use_generated_float)
    if image.is_dirty:  # painted or edited in Blender and not saved: only its pixels say how
        buf = np.empty(len(image.pixels), np.float32)
        image.pixels.foreach_get(buf)
        yield "image", hashlib.sha1(buf.tobytes()).hexdigest()
    yield "colour space", (image.colorspace_settings.name, image.alpha_mode)


def _plain(value):
    return tuple(value) if hasattr(value, "__len__") and not isinstance(value, str) else value


def _node_items(node, live_mapping):
    """(aspect, part) pairs describing one node: a Mapping node is all "mapping", a shader's
    Color and Strength are "colour" and "strength", and the rest is "nodes"."""
    where, base = f"{node.id_data.name}/{node.name}", "mapping" if node.type == "MAPPING" else "nodes"
    shader = {"Color": "colour", "Strength": "strength"} if node.type in world_io.SHADERS else {}
    yield base, (where, node.bl_idname, node.mute)
    for prop in node.bl_rna.properties:
        name = prop.identifier
        if prop.is_readonly or name in _LAYOUT_PROPS or name.startswith("bl_"):
            continue
        if prop.type == "POINTER":
            if name == "image":
                yield from _image_items(node.image)
        else:
            yield ("projection" if name == "projection" else base), (where, name, _plain(getattr(node, name)))
    for socket in node.inputs:
        if socket.is_linked:
            link = socket.links[0]
            yield base, (where, socket.identifier, link.from_node.name, link.from_socket.identifier, link.is_muted)
        elif hasattr(socket, "default_value") and not (node == live_mapping and socket.name == "Rotation"):
            yield shader.get(socket.name, base), (where, socket.identifier, _plain(socket.default_value))


def digests(world):
    """{aspect: 12 hex digits} of what lights the world now; a WorldError when it cannot be read."""
    if not versions.uses_nodes(world):
        items = [("colour", tuple(world.color))]
    else:
        found = world_io.direct(world)
        live_mapping = found[2] if found else None
        nodes = sorted(world_io.feeding(world), key=lambda n: (n.id_data.name, n.name))
        items = [item for node in nodes for item in _node_items(node, live_mapping)]
    out = {}
    for aspect in ASPECTS:
        parts = [repr(part) for name, part in items if name == aspect]
        if parts:
            out[aspect] = hashlib.sha1("\n".join(parts).encode()).hexdigest()[:12]
    return out


def changed(world, stored, now=False):
    """The aspects (in ASPECTS order) whose digest differs from the stored ones; ["world"] when
    the world can no longer be read, and [] when nothing was recorded to compare with. `now`:
    the world's digests if the caller has them (None: it cannot be read)."""
    if not stored:
        return []
    if now is False:
        try:
            now = digests(world)
        except world_io.WorldError:
            now = None
    if now is None:
        return ["world"]
    return [a for a in ASPECTS if now.get(a) != stored.get(a)]
