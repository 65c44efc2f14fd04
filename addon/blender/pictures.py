"""The world's pictures as Blender images: the reconstructed environment, the irradiance map and
the error map (maps.py) as float images for the Image Editor, and each as it is seen (for the
panel's thumbnails and a glance): the first two through the scene's view transform and exposure,
the error through a blue-white-red colour map whose range its name says."""
import os

import bpy
import numpy as np

from ..core.image import viewable
from ..core.record import maps, storage
from ..core.record.storage import HASH_KEY, PICTURE_TAG, SHOWN_KEY
from .nodes.common import write_image


def find(world):
    """{kind: image} of the world's existing pictures."""
    found = {}
    for image in bpy.data.images:
        tag = image.get(PICTURE_TAG)
        if tag is not None and tag.get("world") == world:
            found[tag.get("kind")] = image
    return found


SHOWN = " shown"  # the suffix of a picture's kind as seen: "radiance shown", ...


def ocio_config():
    """Blender's own OpenColorIO config, which its view transforms come from."""
    return os.path.join(bpy.utils.system_resource("DATAFILES", path="colormanagement"), "config.ocio")


def _image(world, kind, height, existing, name):
    image = existing.get(kind)
    shown = kind.endswith(SHOWN)
    if image is not None and tuple(image.size) != (2 * height, height):
        bpy.data.images.remove(image)
        image = None
    if image is None:
        image = bpy.data.images.new(name, 2 * height, height, alpha=False, float_buffer=not shown)
        image[PICTURE_TAG] = {"world": world, "kind": kind}
    image.name = name
    # Radiance and irradiance are scene-linear light; the error is a signed ratio, not a colour; a
    # picture as seen holds display bytes.
    image.colorspace_settings.name = "sRGB" if shown else "Non-Color" if kind == "error" else "Linear Rec.709"
    return image


def _write(image, rgb, group):
    write_image(image, rgb)
    image[HASH_KEY] = storage.model_digest(group)
    image.preview_ensure()


def _view(scene):
    """The scene's view transform if the pictures can use it, else Blender's default, and its exposure."""
    settings = scene.view_settings
    name = settings.view_transform if settings.view_transform in viewable.VIEWS else viewable.VIEWS[0]
    return name, settings.exposure


def current(image, group):
    """Whether a picture shows the stored model (and not one projected before it)."""
    try:
        return image.get(HASH_KEY) == storage.model_digest(group)
    except storage.StorageError:
        return False


def update(world, group, made, scene):
    """Writes {kind: (H, W, 3) map, top row first} of the stored `group` into the world's images,
    and each as `scene` shows it; returns {kind: image} and the error's range (None without one)."""
    existing = find(world)
    view, exposure = _view(scene)
    shown, limit = maps.for_display(made, view, exposure, ocio_config())
    out = {}
    for kind, rgb in made.items():
        out[kind] = image = _image(world, kind, rgb.shape[0], existing, f"Basis Lighting {kind} ({world.name})")
        _write(image, rgb, group)
        label = viewable.range_text(limit) if kind == "error" else view
        out[kind + SHOWN] = image = _image(world, kind + SHOWN, rgb.shape[0], existing,
                                           f"Basis Lighting {kind} {label} ({world.name})")
        _write(image, shown[kind].astype(np.float32) / 255.0, group)
        image[SHOWN_KEY] = {"view": view, "exposure": exposure} if kind != "error" else {"range": limit}
    return out, limit
