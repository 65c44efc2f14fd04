"""Reads the world's lighting from Blender: Environment Texture -> Background -> World Output.

Follows links through reroutes, honours the Mapping node's rotation (as a matrix, so the
coefficients can be rotated instead of the image resampled) and the Background strength, and
reads pixels as linear float from Blender's own image buffer (packed, generated and file images
alike, with Blender's colour management). Before 5.0 a World may have nodes off: its plain colour
is then a constant world.
"""
from dataclasses import dataclass, field
import os

import bpy
import numpy as np

from ..core.basis import rotation
from ..core.image import image_io
from ..core.image import pixels as px
from . import versions


class WorldError(ValueError):
    """The world's node setup cannot be read as an environment map; the message says why."""


@dataclass
class WorldLight:
    pixels: np.ndarray  # float32 (H, W, C), top row first, linear
    layout: str
    strength: float
    image_from_world: np.ndarray
    image_name: str
    mapping_euler: tuple = (0.0, 0.0, 0.0)  # the Mapping node's rotation, radians
    notes: list = field(default_factory=list)


def _upstream(socket):
    """The node feeding `socket`, skipping reroutes; None when unlinked."""
    while socket.is_linked:
        link = socket.links[0]
        if link.is_muted:
            return None
        node = link.from_node
        if node.type != "REROUTE":
            return node
        socket = node.inputs[0]
    return None


def _output_node(tree):
    outputs = [n for n in tree.nodes if n.type == "OUTPUT_WORLD" and n.target in {"ALL", "EEVEE"}]
    active = [n for n in outputs if n.is_active_output]
    return (active or outputs or [None])[0]


def find_environment(world):
    """(environment texture node, background node) or a WorldError naming what is missing."""
    if world is None:
        raise WorldError("The scene has no World")
    if not versions.uses_nodes(world):
        raise WorldError(f"World '{world.name}' has nodes off: it is lit by its plain colour")
    tree = world.node_tree
    out = _output_node(tree) if tree else None
    if out is None:
        raise WorldError(f"World '{world.name}' has no World Output node")
    background = _upstream(out.inputs["Surface"])
    if background is None or background.type != "BACKGROUND":
        what = "nothing" if background is None else f"a '{background.name}' node"
        raise WorldError(f"World '{world.name}': the World Output's Surface is fed by {what}; "
                         "Basis Lighting needs Environment Texture -> Background -> World Output")
    env = _upstream(background.inputs["Color"])
    if env is None or env.type != "TEX_ENVIRONMENT":
        what = "a plain colour" if env is None else f"a '{env.name}' node"
        raise WorldError(f"World '{world.name}': the Background's Color is {what}, not an Environment Texture")
    if env.image is None:
        raise WorldError(f"World '{world.name}': the Environment Texture '{env.name}' has no image")
    return env, background


def mapping_node(env):
    """The Mapping node on the Environment Texture's Vector input, or None."""
    node = _upstream(env.inputs["Vector"])
    if node is None or node.type == "TEX_COORD":
        return None
    if node.type != "MAPPING":
        raise WorldError(f"the Environment Texture's Vector comes from '{node.name}'; "
                         "only a Mapping node (rotation) is supported there")
    return node


def _mapping_matrix(node, notes):
    """image direction = M @ world direction, from the Mapping node."""
    if node is None:
        return np.eye(3)
    inputs = node.inputs
    if inputs["Rotation"].is_linked:
        raise WorldError(f"Mapping node '{node.name}': a linked Rotation cannot be read")
    m = rotation.euler_xyz(np.array(inputs["Rotation"].default_value, dtype=np.float64))
    if node.vector_type == "TEXTURE":
        m = m.T
    if "Location" in inputs and node.vector_type in {"POINT", "TEXTURE"} and any(inputs["Location"].default_value):
        notes.append(f"Mapping node '{node.name}': Location is ignored (directions only rotate)")
    scale = np.array(inputs["Scale"].default_value) if "Scale" in inputs else np.ones(3)
    if not np.allclose(scale, scale[0]) or scale[0] <= 0:
        notes.append(f"Mapping node '{node.name}': non-uniform or negative Scale is ignored")
    return m


def _image_pixels(image, notes):
    """Linear float32 (H, W, C) pixels, top row first."""
    if image.source == "FILE" and not image.packed_file:
        path = bpy.path.abspath(image.filepath, library=image.library)
        if not os.path.isfile(path):
            raise WorldError(f"Image '{image.name}': file not found: {path}")
        try:
            image_io.verify(path)  # before Blender decodes it: its loader can hang on a truncated file
        except px.ImageError as err:
            raise WorldError(f"Image '{image.name}' could not be loaded: {err}") from None
    width, height = image.size
    if width == 0 or height == 0:  # Blender could not decode it
        raise WorldError(f"Image '{image.name}' could not be loaded (unreadable or truncated file?)")
    buf = np.empty(width * height * image.channels, np.float32)
    image.pixels.foreach_get(buf)
    rgb = buf.reshape(height, width, image.channels)[::-1]
    if not image.is_float:
        space = image.colorspace_settings.name
        notes.append(f"Image '{image.name}' is 8-bit: its highlights are clipped at 1.0, so suns are far too dim")
        if space == "sRGB":
            rgb = px.srgb_to_linear(rgb[..., :3])
        elif space not in {"Non-Color", "Linear Rec.709", "Linear CIE-XYZ E", "Raw"}:
            raise WorldError(f"Image '{image.name}': 8-bit images in colour space '{space}' are not supported")
    return rgb


def plain_colour(world):
    """The colour lighting a world with nodes off (before 5.0), or None when nodes light it."""
    return None if world is None or versions.uses_nodes(world) else tuple(world.color)


def read_world(world):
    """The world's environment lighting as a WorldLight, or a WorldError."""
    colour = plain_colour(world)
    if colour is not None:  # a constant world: a 2x1 lat-long of it is exact
        return WorldLight(np.full((1, 2, 3), colour, np.float32), "EQUIRECTANGULAR", 1.0, np.eye(3),
                          f"World colour ({world.name})")
    env, background = find_environment(world)
    strength_socket = background.inputs["Strength"]
    if strength_socket.is_linked:
        raise WorldError(f"World '{world.name}': the Background Strength is linked; only a value can be read")
    notes = []
    mapping = mapping_node(env)
    matrix = _mapping_matrix(mapping, notes)
    pixels = _image_pixels(env.image, notes)
    euler = tuple(mapping.inputs["Rotation"].default_value) if mapping else (0.0, 0.0, 0.0)
    return WorldLight(pixels, env.projection, float(strength_socket.default_value), matrix,
                      env.image.name, euler, notes)
