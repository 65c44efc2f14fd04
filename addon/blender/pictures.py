"""The world's pictures as Blender images (for the Image Editor and the panel's thumbnails):
the reconstructed environment, the irradiance map and the error map, from maps.py."""
import bpy
import numpy as np

from ..core.record import storage
from ..core.record.storage import HASH_KEY, PICTURE_TAG


def find(world):
    """{kind: image} of the world's existing pictures."""
    found = {}
    for image in bpy.data.images:
        tag = image.get(PICTURE_TAG)
        if tag is not None and tag.get("world") == world:
            found[tag.get("kind")] = image
    return found


def _image(world, kind, height, existing):
    image = existing.get(kind)
    if image is not None and tuple(image.size) != (2 * height, height):
        bpy.data.images.remove(image)
        image = None
    if image is None:
        image = bpy.data.images.new(f"Basis Lighting {kind} ({world.name})", 2 * height, height,
                                    alpha=False, float_buffer=True)
        image[PICTURE_TAG] = {"world": world, "kind": kind}
    # Radiance and irradiance are scene-linear light; the error is a signed ratio, not a colour.
    image.colorspace_settings.name = "Non-Color" if kind == "error" else "Linear Rec.709"
    return image


def current(image, group):
    """Whether a picture shows the stored model (and not one projected before it)."""
    try:
        return image.get(HASH_KEY) == storage.model_digest(group)
    except storage.StorageError:
        return False


def update(world, group, pictures):
    """Writes {kind: (H, W, 3) map, top row first} of the stored `group` into the world's images;
    returns them."""
    existing = find(world)
    out = {}
    for kind, rgb in pictures.items():
        image = _image(world, kind, rgb.shape[0], existing)
        rgba = np.concatenate([rgb[::-1], np.ones(rgb.shape[:2] + (1,), np.float32)], axis=-1)  # rows bottom first
        image.pixels.foreach_set(rgba.astype(np.float32).ravel())
        image.pack()  # generated pixels are otherwise lost on save
        image[HASH_KEY] = storage.model_digest(group)
        image.update()
        image.preview_ensure()
        out[kind] = image
    return out
