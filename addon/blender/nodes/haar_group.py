"""The Haar node group. A term's irradiance has no closed form, so nodes cannot evaluate it
cheaply: instead a float lat-long irradiance map is computed from the stored terms (inverse Haar,
then the cosine sum by tiles, irradiance.over_cube: 0.44 s at face size 64) and sampled by normal through an
Environment Texture node (common.latlong). sync_all() brings a map up to date whenever its world's terms change;
the extension calls it before every render and after depsgraph updates (live.py).

Recent maps are kept with their terms, so the common cases cost little on Blender's thread: a
projection computes its map in the background job (prepare), and an edit of stored terms adds
only the changed terms' irradiance to the map shown (haar.map_change: 7-8 ms at any level, from a
table the job builds with the map; after a file load the first edit builds it, 0.3-0.5 s once)."""
import bpy
import numpy as np

from ...core.basis import haar
from ...core.record import storage
from ...core.record.storage import HASH_KEY, KEY, MODEL_TAG
from .. import properties
from . import specular
from .common import built_for, finish, float_image, latlong, live_key, reflection, start, tree_for, write_image

__all__ = ["MAP_SIZE", "map_image", "prepare", "sync", "sync_all", "ensure"]

# (width, height): twice 2:1's rows, because irradiance bends most with elevation. Bilinear error
# at k = 128: forest 0.45 %, city 0.95 %, studio 1.7 % at the worst normal (p99 0.14-0.7 %);
# 128 x 64 gave up to 1.4-2.5 % for 0.6 s, 256 x 128 up to 0.4-1.7 % for 2.9 s.
MAP_SIZE = (128, 128)


def _map_name(world):
    return f"Basis Lighting Haar irradiance ({world.name})"


def map_image(world):
    """The world's irradiance map image, created (empty) if missing."""
    return float_image(_map_name(world), world, *MAP_SIZE)


_maps = {}  # model digest: (n, index, rgb, irradiance map (H, W, 3) top row first) of recent models
_KEPT = 8


def _keep(digest, entry):
    _maps[digest] = entry
    while len(_maps) > _KEPT:
        _maps.pop(next(iter(_maps)))


def prepare(group, size=MAP_SIZE):
    """Computes a Haar group's irradiance map, and the table its edits use, for sync(); safe off
    Blender's thread."""
    n, index, rgb = storage.haar_terms(group)
    width, height = size
    _keep(storage.model_digest(group), (n, index, rgb, haar.irradiance_map(index, rgb, n, height, width)))
    haar.edit_table(n, height, width)


def _map_of(group, digest, shown, size):
    """The group's map: kept, or the map shown plus the change of terms, or computed whole."""
    kept = _maps.get(digest)
    width, height = size
    if kept is not None and kept[3].shape[:2] == (height, width):
        return kept[3]
    n, index, rgb = storage.haar_terms(group)
    old = _maps.get(shown)
    if old is not None and old[0] == n and old[3].shape[:2] == (height, width):
        e = old[3] + haar.map_change(old[1:3], (index, rgb), n, height, width)
    else:
        e = haar.irradiance_map(index, rgb, n, height, width)
    _keep(digest, (n, index, rgb, e))
    return e


def _remember_shown(group, digest, image):
    """Keeps the map an image already shows (after a file load), so the next edit is a change."""
    if digest not in _maps:
        n, index, rgb = storage.haar_terms(group)
        width, height = image.size
        buf = np.empty(width * height * 4, np.float32)
        image.pixels.foreach_get(buf)
        _keep(digest, (n, index, rgb, buf.reshape(height, width, 4)[::-1, :, :3].astype(np.float64)))


def sync(world):
    """Brings the world's irradiance map up to date with its stored terms; True if it changed."""
    group = properties.read(world)
    image = map_image(world)
    digest = storage.model_digest(group)
    if image.get(HASH_KEY) == digest and image.has_data:
        _remember_shown(group, digest, image)
        return False
    write_image(image, _map_of(group, digest, image.get(HASH_KEY), tuple(image.size)))
    image[HASH_KEY] = digest
    return True


def sync_all():
    """Brings every world's Haar irradiance map up to date with its stored terms."""
    for world in bpy.data.worlds:
        group = world.get(KEY)
        if group is not None and group.get("method") == "HAAR":
            try:
                sync(world)
            except storage.StorageError:
                pass  # inconsistent terms: keep the last good map; the panel reports it


def ensure(world, group):
    """The world's group, sampling its Haar irradiance map: (tree, rebuilt)."""
    tree = tree_for(world)
    image = map_image(world)
    wanted = {"method": "HAAR", "live": live_key(world, group), "specular": specular.key(group)}
    if built_for(tree, wanted):
        return tree, False
    inp, out, normal, raw_normal = start(tree, world)
    glossy = "specular_min_roughness" in group
    finish(tree, world, group, inp, out, latlong(tree, image, normal, (250, 0)),
           specular.build(tree, world, group, inp, raw_normal, reflection(tree, world, raw_normal,
                                                                               inp.outputs["Roughness"])) if glossy else None)
    tree[MODEL_TAG] = dict(wanted, world=world)
    return tree, True
