"""Reads the world's lighting from Blender: a Background (or Emission) of a plain colour or of an
Environment Texture, feeding the World Output.

Follows links through reroutes, honours the Mapping node's rotation (as a matrix, so the
coefficients can be rotated instead of the image resampled) and the Background strength, and
reads pixels as linear float from Blender's own image buffer (packed, generated and file images
alike, with Blender's colour management). A plain colour, or before 5.0 a World with nodes off,
is a constant world.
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


SHADERS = {"BACKGROUND": "Background", "EMISSION": "Emission"}  # what a world's Surface can light with


def surface_shader(world):
    """The Background or Emission node on the World Output's Surface, or a WorldError naming
    what is there instead."""
    if world is None:
        raise WorldError("The scene has no World")
    if not versions.uses_nodes(world):
        raise WorldError(f"World '{world.name}' has nodes off: it is lit by its plain colour")
    tree = world.node_tree
    out = _output_node(tree) if tree else None
    if out is None:
        raise WorldError(f"World '{world.name}' has no World Output node")
    shader = _upstream(out.inputs["Surface"])
    if shader is None or shader.type not in SHADERS:
        what = "nothing" if shader is None else f"a '{shader.name}' node"
        raise WorldError(f"World '{world.name}': the World Output's Surface is fed by {what}; Basis Lighting "
                         "needs a Background (or Emission) of a colour or an Environment Texture")
    return shader


def constant_colour(world):
    """The (r, g, b) of a world lit by one colour, before strength: nodes off (before 5.0), or a
    Background or Emission whose Color is unlinked. None when anything else lights it."""
    if world is not None and not versions.uses_nodes(world):
        return tuple(world.color)
    try:
        shader = surface_shader(world)
    except WorldError:
        return None
    return tuple(shader.inputs["Color"].default_value)[:3] if _upstream(shader.inputs["Color"]) is None else None


def find_environment(world):
    """(environment texture node, its Background or Emission node) or a WorldError naming what is missing."""
    shader = surface_shader(world)
    env = _upstream(shader.inputs["Color"])
    if env is None or env.type != "TEX_ENVIRONMENT":
        what = "a plain colour" if env is None else f"a '{env.name}' node"
        raise WorldError(f"World '{world.name}': the {SHADERS[shader.type]}'s Color is {what}, "
                         "not an Environment Texture")
    if env.image is None:
        raise WorldError(f"World '{world.name}': the Environment Texture '{env.name}' has no image")
    return env, shader


def source(world):
    """What lights the world, in words for the panel; a WorldError when it cannot be read."""
    colour = constant_colour(world)
    if colour is not None and not versions.uses_nodes(world):
        return "the World colour (%.3g, %.3g, %.3g), nodes off" % colour
    if colour is not None:
        shader = surface_shader(world)
        return (f"the {SHADERS[shader.type]} colour (%.3g, %.3g, %.3g), strength {_strength(world, shader):g}"
                % colour)
    env, shader = find_environment(world)
    return f"{env.image.name} ({env.projection.replace('_', ' ').title()}, strength {_strength(world, shader):g})"


def _strength(world, shader):
    socket = shader.inputs["Strength"]
    if socket.is_linked:
        raise WorldError(f"World '{world.name}': the {SHADERS[shader.type]} Strength is linked; "
                         "only a value can be read")
    return float(socket.default_value)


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


def read_world(world):
    """The world's environment lighting as a WorldLight, or a WorldError."""
    colour = constant_colour(world)
    if colour is not None:  # a constant world: a 2x1 lat-long of it is exact, with no render
        strength = 1.0 if not versions.uses_nodes(world) else _strength(world, surface_shader(world))
        return WorldLight(np.full((1, 2, 3), colour, np.float32), "EQUIRECTANGULAR", strength, np.eye(3),
                          f"World colour ({world.name})")
    env, shader = find_environment(world)
    strength = _strength(world, shader)
    notes = []
    mapping = mapping_node(env)
    matrix = _mapping_matrix(mapping, notes)
    pixels = _image_pixels(env.image, notes)
    euler = tuple(mapping.inputs["Rotation"].default_value) if mapping else (0.0, 0.0, 0.0)
    return WorldLight(pixels, env.projection, strength, matrix, env.image.name, euler, notes)
