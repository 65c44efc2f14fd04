"""Reads the world's lighting from Blender, along the cheapest exact path:

- a plain colour (a Background or Emission with an unlinked Color, or before 5.0 a World with
  nodes off) is a constant world, with no image and no render;
- the chain Environment Texture [-> Mapping (rotation)] -> Background -> World Output is read
  directly: pixels as linear float from Blender's own image buffer (packed, generated and file
  images alike, with Blender's colour management), the rotation as a matrix, so the coefficients
  can be rotated instead of the image resampled, and the strength as a factor;
- any other tree of Background and Emission shaders, mixed or added, over any textures, is
  rendered by Cycles into a lat-long image (evaluate.py).

Links are followed through reroutes. What cannot be represented (a BSDF on the Surface, a
volume-only world, Light Path tricks beyond camera-ray masking, a missing image) is a WorldError
that names the node.
"""
import contextlib
from dataclasses import dataclass, field
import os

import bpy
import numpy as np

from ..core.basis import rotation
from ..core.image import image_io
from ..core.image import pixels as px
from . import evaluate, versions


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
    render_s: float = 0.0  # the Cycles render's time, for a world that needed one
    pending: object = None  # when pixels is None: what gives them in the job, wait(progress) -> (pixels, render_s)


class _FileRead:
    """An image file decoded by OpenImageIO in the job: what Blender would otherwise decode on
    its own thread (0.2-0.7 s for a 4k EXR)."""

    def __init__(self, image, path, notes):
        self.name, self.path, self.notes = image.name, path, notes

    def wait(self, progress=None):
        """The file's pixels, with no render time; its repairs go to the world's notes."""
        with _loading(self.name):
            image = image_io.read(self.path)
        self.notes.extend(image.notes)
        return image.rgb, 0.0


@contextlib.contextmanager
def _loading(name):
    """Names the image in what image_io raises while decoding it."""
    try:
        yield
    except px.ImageError as err:
        raise WorldError(f"Image '{name}' could not be loaded: {err}") from None


def _source(socket):
    """The output socket feeding `socket`, skipping reroutes; None when unlinked or muted."""
    while socket.is_linked:
        link = socket.links[0]
        if link.is_muted:
            return None
        if link.from_node.type != "REROUTE":
            return link.from_socket
        socket = link.from_node.inputs[0]
    return None


def _upstream(socket):
    """The node feeding `socket`, skipping reroutes; None when unlinked."""
    source = _source(socket)
    return None if source is None else source.node


def _output_node(tree):
    outputs = [n for n in tree.nodes if n.type == "OUTPUT_WORLD" and n.target in {"ALL", "EEVEE"}]
    active = [n for n in outputs if n.is_active_output]
    return (active or outputs or [None])[0]


SHADERS = {"BACKGROUND": "Background", "EMISSION": "Emission"}  # what a world's Surface can light with
COMBINERS = {"MIX_SHADER", "ADD_SHADER"}


def surface_shader(world):
    """The node on the World Output's Surface, checked to light with Background or Emission
    shaders (mixed or added); a WorldError names what is there instead."""
    if world is None:
        raise WorldError("The scene has no World")
    if not versions.uses_nodes(world):
        raise WorldError(f"World '{world.name}' has nodes off: it is lit by its plain colour")
    tree = world.node_tree
    out = _output_node(tree) if tree else None
    if out is None:
        raise WorldError(f"World '{world.name}' has no World Output node")
    shader = _upstream(out.inputs["Surface"])
    if shader is None and _upstream(out.inputs["Volume"]) is not None:
        raise WorldError(f"World '{world.name}' has only a Volume: Basis Lighting projects the distant light of "
                         "the World Output's Surface, and a world volume is a medium in the scene, not distant light")
    if shader is None:
        raise WorldError(f"World '{world.name}': the World Output's Surface is fed by nothing; Basis Lighting "
                         "needs a Background (or Emission) of a colour, an image or any texture")
    _check_shaders(world, shader)
    return shader


def _check_shaders(world, node):
    if node.type in COMBINERS:
        for socket in node.inputs:
            upstream = _upstream(socket) if socket.type == "SHADER" else None
            if upstream is not None:
                _check_shaders(world, upstream)
    elif node.type not in SHADERS and node.type != "GROUP":
        raise WorldError(f"World '{world.name}': the '{node.name}' node lights the Surface; a world lights with "
                         "Background or Emission shaders (mixed or added), and a surface shader has no meaning there")


def _feeding(node, seen=None):
    """Every node whose output reaches `node`, itself included, and every node inside the node
    groups among them."""
    seen = set() if seen is None else seen
    if node in seen:
        return seen
    seen.add(node)
    for socket in node.inputs:
        upstream = _upstream(socket)
        if upstream is not None:
            _feeding(upstream, seen)
    if node.type == "GROUP" and node.node_tree is not None:
        for inner in node.node_tree.nodes:
            _feeding(inner, seen)
    return seen


def feeding(world):
    """Every node that reaches the world's Surface, those inside its node groups included."""
    return _feeding(surface_shader(world))


def _check_light_paths(world, nodes):
    """Only a top-level Light Path's Is Camera Ray can be masked in the rendered copy (node
    groups are shared, not copied), and only camera rays differ from what lights a scene."""
    top = set(world.node_tree.nodes)
    for node in nodes:
        used = [o.name for o in node.outputs if o.is_linked] if node.type == "LIGHT_PATH" else []
        other = [name for name in used if name != "Is Camera Ray" or node not in top]
        if other:
            where = "" if node in top else " inside a node group"
            raise WorldError(f"World '{world.name}': the Light Path node '{node.name}'{where} uses '{other[0]}'; "
                             "only a top-level 'Is Camera Ray' (a backplate for the camera) can be evaluated, since "
                             "other rays see different worlds")


def _check_images(world, nodes, notes, later=None):
    """Checks the images a render would read; with `later` (a list), plain files are only
    listed there, (image name, path), for the job to check instead of Blender's thread."""
    for node in nodes:
        if node.type in {"TEX_ENVIRONMENT", "TEX_IMAGE"}:
            if node.image is None:
                raise WorldError(f"World '{world.name}': the '{node.name}' node has no image")
            path = _plain_file(node.image) if later is not None else None
            if path:
                later.append((node.image.name, path))
            else:
                _check_image(node.image, notes)


def constant_colour(world):
    """The (r, g, b) of a world lit by one colour, before strength: nodes off (before 5.0), or a
    Background or Emission whose Color and Strength are unlinked. None when anything else lights it."""
    if world is not None and not versions.uses_nodes(world):
        return tuple(world.color)
    try:
        shader = surface_shader(world)
    except WorldError:
        return None
    if shader.type not in SHADERS or any(_upstream(shader.inputs[n]) for n in ("Color", "Strength")):
        return None
    return tuple(shader.inputs["Color"].default_value)[:3]


def direct(world):
    """(Environment Texture, its Background or Emission, its Mapping or None) when the world is
    exactly that chain, whose pixels and rotation can be read directly; None for any other tree."""
    shader = surface_shader(world)
    if shader.type not in SHADERS or _upstream(shader.inputs["Strength"]) is not None:
        return None
    env = _upstream(shader.inputs["Color"])
    if env is None or env.type != "TEX_ENVIRONMENT" or env.mute:
        return None
    if env.image is None:
        raise WorldError(f"World '{world.name}': the Environment Texture '{env.name}' has no image")
    vector, mapping = _source(env.inputs["Vector"]), None
    if vector is not None and vector.node.type == "MAPPING" and _rotation_only(vector.node):
        mapping, vector = vector.node, _source(vector.node.inputs["Vector"])
        if vector is None:  # an unlinked Mapping input is the zero vector, not the view direction
            return None
    if vector is not None and (vector.node.type, vector.name) != ("TEX_COORD", "Generated"):
        return None
    return env, shader, mapping


def not_saved(world):
    """Why data written on the world would not be saved with this file, or None: a World linked
    from a library keeps its own data there, and a library override keeps no custom property."""
    if world.library is not None:
        how = f"linked from '{world.library.filepath}'"
    elif world.override_library is not None:
        how = "a library override of a linked World"
    else:
        return None
    return (f"World '{world.name}' is {how}: coefficients stored on it would not be saved in this file. "
            "Make it local first (Outliner: right-click the World, Make Local), then project it")


def live_strength(world):
    """The Background or Emission whose Strength the node groups apply live, or None: an
    unlinked, non-zero Strength of a world read directly or lit by one colour. A zero strength
    is left to a projection, since no factor brings back lighting projected as zero."""
    if world is None or not versions.uses_nodes(world):
        return None
    try:
        found = direct(world)
        shader = found[1] if found else (surface_shader(world) if constant_colour(world) is not None else None)
    except WorldError:
        return None
    return shader if shader is not None and _strength(shader) != 0 else None


def _rotation_only(node):
    """Whether a Mapping node only turns directions; any other mapping is left to the Cycles render."""
    inputs = node.inputs
    if node.mute or any(_source(s) is not None for s in list(inputs)[1:]):
        return False
    if "Location" in inputs and node.vector_type in {"POINT", "TEXTURE"} and any(inputs["Location"].default_value):
        return False
    scale = np.array(inputs["Scale"].default_value) if "Scale" in inputs else np.ones(3)
    return bool(np.allclose(scale, scale[0]) and scale[0] > 0)


def _mapping_matrix(node, euler=None):
    """image direction = M @ world direction, from the Mapping node (at another `euler` if given)."""
    if node is None:
        return np.eye(3)
    euler = node.inputs["Rotation"].default_value if euler is None else euler
    m = rotation.euler_xyz(np.array(euler, dtype=np.float64))
    return m.T if node.vector_type == "TEXTURE" else m


def lookup_rotation(world, projected_euler):
    """What the node groups turn a world direction by to look up a model projected under the
    Mapping rotation `projected_euler`: M0^T M1 with M1 the Mapping's rotation now (identity when
    the world has no live Mapping)."""
    try:
        found = direct(world)
    except WorldError:
        found = None
    node = found[2] if found else None
    return _mapping_matrix(node, projected_euler).T @ _mapping_matrix(node)


def _strength(shader):
    return float(shader.inputs["Strength"].default_value)


def _file_of(image):
    """The path of a file image that is not packed; a WorldError when the file is missing."""
    if image.source != "FILE" or image.packed_file:
        return None
    path = bpy.path.abspath(image.filepath, library=image.library)
    if not os.path.isfile(path):
        raise WorldError(f"Image '{image.name}': file not found: {path}")
    return path


def _verify(files):
    """Decodes each (image name, path) whole, before Blender does (its loader can hang on a
    truncated file): 0.2-0.7 s for a 4k file, so the job does it where it can."""
    for name, path in files:
        with _loading(name):
            image_io.verify(path)


def _check_image(image, notes):
    """A WorldError when Blender cannot have decoded the image; a note when it is 8-bit."""
    path = _file_of(image)
    if path:
        _verify([(image.name, path)])
    if 0 in tuple(image.size):  # Blender could not decode it
        raise WorldError(f"Image '{image.name}' could not be loaded (unreadable or truncated file?)")
    if not image.is_float:
        notes.append(f"Image '{image.name}' is 8-bit: its highlights are clipped at 1.0, so suns are far too dim")


_AS_STORED = {"Linear Rec.709", "Non-Color"}  # colour spaces in which Blender keeps float pixels as stored


def _plain_file(image):
    """The path of an image whose pixels Blender would hand over just as its file stores them (an
    unedited, unpacked float EXR or HDR in a linear colour space), so that the job can read the
    file itself; None for any other image."""
    path = _file_of(image)
    if (path and not image.is_dirty and image_io.oiio is not None and image.colorspace_settings.name in _AS_STORED
            and os.path.splitext(path)[1].lower() in {".exr", ".hdr"}):
        return path
    return None


def _image_pixels(image, notes):
    """Linear float32 (H, W, C) pixels, top row first."""
    _check_image(image, notes)
    width, height = image.size
    buf = np.empty(width * height * image.channels, np.float32)
    image.pixels.foreach_get(buf)
    rgb = buf.reshape(height, width, image.channels)[::-1]
    if not image.is_float:
        space = image.colorspace_settings.name
        if space == "sRGB":
            rgb = px.srgb_to_linear(rgb[..., :3])
        elif space not in {"Non-Color", "Linear Rec.709", "Linear CIE-XYZ E", "Raw"}:
            raise WorldError(f"Image '{image.name}': 8-bit images in colour space '{space}' are not supported")
    return rgb


def _evaluated(world, later=None):
    """What a Cycles render would need to read correctly: the nodes feeding the world's Surface."""
    nodes = feeding(world)
    notes = []
    _check_light_paths(world, nodes)
    _check_images(world, nodes, notes, later)
    return nodes, notes


def source(world):
    """What lights the world, in words for the panel; a WorldError when it cannot be read."""
    colour = constant_colour(world)
    if colour is not None and not versions.uses_nodes(world):
        return "the World colour (%.3g, %.3g, %.3g), nodes off" % colour
    if colour is not None:
        shader = surface_shader(world)
        return f"the {SHADERS[shader.type]} colour (%.3g, %.3g, %.3g), strength {_strength(shader):g}" % colour
    found = direct(world)
    if found is not None:
        env, shader, _ = found
        return f"{env.image.name} ({env.projection.replace('_', ' ').title()}, strength {_strength(shader):g})"
    nodes, _ = _evaluated(world)
    kinds = sorted({n.bl_label for n in nodes if n.type not in SHADERS})
    shown = ", ".join(kinds[:3]) + (", ..." if len(kinds) > 3 else "")
    return f"the node tree ({shown or 'shaders'}), rendered by Cycles"


def read_world(world, render_here=True):
    """The world's environment lighting as a WorldLight, or a WorldError. The slow parts (a Cycles
    render, the decode of an image file) happen here and now, or with render_here False are left
    to light.pending for a background job (the render in another process), with light.pixels None."""
    colour = constant_colour(world)
    if colour is not None:  # a constant world: a 2x1 lat-long of it is exact, with no render
        strength = _strength(surface_shader(world)) if versions.uses_nodes(world) else 1.0
        return WorldLight(np.full((1, 2, 3), colour, np.float32), "EQUIRECTANGULAR", strength, np.eye(3),
                          f"World colour ({world.name})")
    found = direct(world)
    if found is not None:
        env, shader, mapping = found
        euler = tuple(mapping.inputs["Rotation"].default_value) if mapping else (0.0, 0.0, 0.0)
        light = WorldLight(None, env.projection, _strength(shader), _mapping_matrix(mapping), env.image.name, euler)
        path = _plain_file(env.image)
        if path:
            light.pending = _FileRead(env.image, path, light.notes)
        else:
            light.pixels = _image_pixels(env.image, light.notes)
    else:
        later = None if render_here else []
        _, notes = _evaluated(world, later)
        light = WorldLight(None, "EQUIRECTANGULAR", 1.0, np.eye(3), f"World '{world.name}' (rendered)", notes=notes)
        if render_here:
            light.pixels, light.render_s = evaluate.radiance(world)
        else:
            light.pending = evaluate.Render(world, before=lambda: _verify(later))
    if render_here and light.pixels is None:
        light.pixels, light.render_s = light.pending.wait()
    return light
