"""Relighting of baked meshes: the shadowed diffuse L . T of each vertex, written to the mesh's
vector attribute that the world's node group reads (storage.SHADOWED, shown where storage.BAKED
is 1), and of each texel of texel bakes, written to the world's atlas image (their squares laid
out by core.transfer.atlas.nest; storage.RECT on an object and storage.BLOCK on it or on the
collection instance placing it say where, which the group reads with the object's lightmap).
L is the stored model as the world lights now: its live strength, and turned by the same
Mapping rotation the group turns normals by (SH: exact rotation; Haar: its cube sampled again
and its terms kept again, haar.turned), so a coefficient or term edit, a strength change or a
turn needs no new bake. Beside it, 1 or 0 where the bake's ray to the sun got through or not
(storage.SUNLIT per vertex, the atlas's alpha per texel), which shadows the sun's glint: 1
everywhere once the sun turned from where the rays went (bake.sun_moved). live.py calls this
before renders and after updates; a mesh whose lighting did not change is not written again."""
from typing import NamedTuple

import bpy
import numpy as np

from ...core.basis import haar, rotation
from ...core.record import storage
from ...core.transfer import atlas
from ...core.transfer import haar as haar_transfer
from ...core.transfer import sh as sh_transfer
from .. import properties
from .. import world as world_io
from ..nodes import common
from . import bake

__all__ = ["Light", "lighting", "lit_group", "relit", "sunlit", "relight", "relight_all", "clear", "rescan"]

_shown = {}  # mesh.session_uid (world.session_uid for its atlas): the signature of what it shows
_haar_kept = {}  # mesh.session_uid: what a Haar relight keeps between calls (_haar)
# The baked meshes' names, found again when the file's meshes change in number, a name no longer
# leads to a baked mesh, or rescan() says so (a new bake, a file load, undo): a depsgraph update
# then costs the baked meshes, not every mesh of the file (2.6 us a mesh, measured).
_baked = {"meshes": (-1, []), "objects": (-1, [])}
_HOLDS = {"meshes": lambda mesh: bake.record(mesh) is not None, "objects": lambda obj: bool(bake.texel_bakes(obj))}


def rescan(*_args):
    """After a load, undo or redo: the baked data are looked for anew and all shown again (undo
    brings back an atlas image's pixels of another moment, under the same signatures)."""
    _baked.update(meshes=(-1, []), objects=(-1, []))
    _shown.clear()


def _baked_in(kind):
    """The meshes or objects (bpy.data's `kind`) holding a bake record (objects: texel bakes,
    their own or their instances')."""
    every, (count, names), holds = getattr(bpy.data, kind), _baked[kind], _HOLDS[kind]
    found = [every.get(name) for name in names]
    if count != len(every) or any(d is None or not holds(d) for d in found):
        found = [d for d in every if holds(d)]
        _baked[kind] = (len(every), [d.name for d in found])
    return found


class Light(NamedTuple):
    """The world's lighting as it lights now, in world directions: SH coefficients (n*n, 3)
    (index None, size the bands), or Haar terms (index, rgb (k, 3)) on faces of `size`; and the
    direction of its sun (bake.sun_direction)."""
    method: str
    size: int
    index: object
    rgb: np.ndarray
    sun: object = None

    def signature(self):
        return (self.method, self.size, None if self.index is None else self.index.tobytes(), self.rgb.tobytes(),
                None if self.sun is None else self.sun.tobytes())


_turned = {}  # (model digest, turn): the Light, for the last few: every depsgraph update asks


def lighting(world):
    """The world's Light, or None."""
    group = properties.current(world) if world is not None else None
    if group is None or group.get("method") not in ("SH", "HAAR"):
        return None
    turn = world_io.lookup_rotation(world, group.get(storage.MAPPING_ROTATION, (0.0, 0.0, 0.0)))
    try:
        key = (storage.model_digest(group), np.asarray(turn, np.float64).tobytes())
    except storage.StorageError:
        return None
    if key not in _turned:
        while len(_turned) > 8:
            _turned.pop(next(iter(_turned)))
        light = _light(group, turn)
        _turned[key] = light and light._replace(sun=bake.sun_direction(world))
    return _turned[key]


def lit_group(world):
    """The stored group as the world lights now, for exports: at its live strength and turned by
    its live Mapping rotation, as the preview shows it (None when nothing is stored)."""
    group, light = properties.current(world), lighting(world)
    if group is None or light is None:
        return group
    if light.method == "HAAR":
        return dict(group, haar_index=[int(i) for i in light.index], haar_rgb=[float(v) for v in np.ravel(light.rgb)])
    return dict(group, sh=[float(v) for v in np.ravel(light.rgb)])


def _light(group, turn):
    still = np.allclose(turn, np.eye(3))
    try:
        if group["method"] == "HAAR":
            n, index, rgb = storage.haar_terms(group)
            if not still:
                index, rgb = haar.turned(index, rgb, n, turn, len(index), group.get("rule", "IRRADIANCE"))
            return Light("HAAR", n, index, np.asarray(rgb, np.float32))
        coeffs = storage.sh_coefficients(group)
    except storage.StorageError:
        return None
    return Light("SH", int(group["bands"]), None, coeffs if still else rotation.rotate(coeffs, turn))


def _attribute(mesh, name, kind):  # (an attribute of another type, as older bakes wrote, is made anew)
    found = mesh.attributes.get(name)
    if found is not None and (found.data_type, found.domain) != (kind, "POINT"):
        mesh.attributes.remove(found)
        found = None
    return found or mesh.attributes.new(name, kind, "POINT")


def clear(mesh):
    """Takes the mesh's shadows out of the preview (it shows unshadowed lighting again)."""
    for name in storage.RELIT:
        if mesh.attributes.get(name) is not None:
            mesh.attributes.remove(mesh.attributes[name])
    _shown.pop(mesh.session_uid, None)
    _haar_kept.pop(mesh.session_uid, None)


def _haar(key, rec, light):
    """Haar L . T of a bake record (cached under `key`): its unshadowed diffuse at the baked normals (kept
    up to date by each change, haar_transfer.Unshadowed) less what its stored rows block, their
    transfer gathered at the lighting's kept terms once per index set (haar_transfer.Terms; a
    term's value edit costs one small product); None when it has no Haar bake."""
    found = bake.haar_of(rec)
    if found is None:
        return None
    n, packed, rows = found
    made = (rec["shape"], rec["seconds"], light.size)
    kept = _haar_kept.get(key)
    if kept is None or kept["key"] != made:
        normals = np.frombuffer(rec["normals"], np.float32).reshape(-1, 3)
        kept = _haar_kept[key] = {"key": made, "open": haar_transfer.Unshadowed(normals, light.size),
                                                 "terms": haar_transfer.Terms(packed, n)}
    if kept.get("index") != light.index.tobytes():
        kept.update(index=light.index.tobytes(), matrix=kept["terms"].at(light.index, light.size))
    open_ = kept["open"](light.index, light.rgb)
    if rows is None:
        return haar_transfer.relight(kept["matrix"], light.rgb, open_)
    open_[rows] = haar_transfer.relight(kept["matrix"], light.rgb, open_[rows])
    return open_


def relit(key, rec, light):
    """(samples, 3) shadowed diffuse of a bake record under `light`, or None when they do not fit."""
    if light is None:
        return None
    if light.method == "HAAR":
        return _haar(key, rec, light)
    t = bake.transfer_of(rec)
    return None if t is None else sh_transfer.relight(t, light.rgb)


def sunlit(rec, light, count):
    """(count,) float32: 0 at the samples a bake record found the sun hidden from, 1 elsewhere and
    everywhere once the light's sun moved from where the bake cast to it."""
    lit = np.ones(count, np.float32)
    if light is not None and light.sun is not None and not bake.sun_moved(rec, light.sun):
        lit[np.frombuffer(rec["sun_hidden"], np.int32)] = 0.0
    return lit


def relight(mesh, light):
    """Writes L . T into the mesh's attribute; clears it when the bake no longer fits the mesh
    or the world's model (a Haar bake under an SH world, and the other way round)."""
    rec = bake.record(mesh)
    fits = rec is not None and bake.samples_of(rec) == len(mesh.vertices)
    values = relit(mesh.session_uid, rec, light) if fits else None
    if values is None:
        clear(mesh)
        return
    _attribute(mesh, storage.SHADOWED, "FLOAT_VECTOR").data.foreach_set(
        "vector", np.ascontiguousarray(values, np.float32).ravel())
    _attribute(mesh, storage.BAKED, "FLOAT").data.foreach_set("value", np.ones(len(values), np.float32))
    _attribute(mesh, storage.SUNLIT, "FLOAT").data.foreach_set("value", sunlit(rec, light, len(values)))
    mesh.update_tag()


def _signature(mesh, light):
    rec = bake.record(mesh)
    return (rec["shape"], rec["seconds"], len(mesh.vertices), None if light is None else light.signature())


def _set(obj, key, value):
    """Sets or (None) drops a derived object property, tagging the object only on a change."""
    old = obj.get(key)
    if value is None and old is not None:
        del obj[key]
        obj.update_tag()
    elif value is not None and (old is None or not np.allclose(list(old), value, rtol=0, atol=1e-9)):
        obj[key] = value
        obj.update_tag()


def _layout(shown):
    """Where the TexelBakes `shown` lie in an atlas: (positions, width, {object name: (RECT, BLOCK)}).
    An object's own square stands alone; the meshes that collection instances place (the
    sources) are laid out once in a block, and each instancer gets a copy of the block, its
    BLOCK the offset the group adds to its sources' RECT. A source's own square (where it is
    baked itself) is reached through a BLOCK of its own; any other instancer of the sources
    shows none."""
    sources = sorted({b.obj_name for b in shown if b.name != b.obj_name})
    side = {b.obj_name: int(b.rec["side"]) for b in shown if b.name != b.obj_name}
    own = [b for b in shown if b.name == b.obj_name]
    holders = sorted({b.holder.name for b in shown if b.name != b.obj_name})
    at, inner, blocks, width = atlas.nest([int(b.rec["side"]) for b in own], [side[s] for s in sources], len(holders))
    inner, blocks = dict(zip(sources, inner)), dict(zip(holders, blocks))
    unit = lambda x, y, n: (x / width, y / width, n / width)
    positions = [at[own.index(b)] if b.name == b.obj_name else
                 tuple(int(v) for v in np.add(blocks[b.holder.name], inner[b.obj_name])) for b in shown]
    props = {o.name: (None, _NONE) for o in bpy.data.objects if _instances_any(o, sources)}
    props.update((s, (unit(*inner[s], side[s]), _NONE)) for s in sources)
    props.update((h, (None, unit(*blocks[h], 0))) for h in holders)
    for b, (x, y) in zip(own, at):
        name, n = b.obj_name, int(b.rec["side"])
        props[name] = (unit(x, y, n), None) if name not in inner else \
            (props[name][0], unit(x - inner[name][0], y - inner[name][1], 0))
    return positions, width, props


_NONE = (0.0, 0.0, -2.0)  # a BLOCK whose size shows no square


def _instances_any(obj, names):
    return names and obj.instance_type == "COLLECTION" and obj.instance_collection is not None and \
        any(o.name in names for o in obj.instance_collection.all_objects)


def _laid_for(bakes):
    """What a layout of TexelBakes depends on: them, and the objects there are (a new collection
    instance of their meshes is told to show none)."""
    return len(bpy.data.objects), tuple((b.holder.session_uid, b.obj_name, b.rec["shape"], b.rec["seconds"]) for b in bakes)


_atlases = {}  # world.session_uid: (what its squares are laid out for, core.transfer.atlas.Atlas, _layout's props)


def _atlas(world, bakes, shown):
    """The world's Atlas for the TexelBakes `shown` (of its `bakes`), laid out anew when they
    change, and each object's RECT and BLOCK set: dropped from the objects of its bakes that
    show none, and from those placed before and no longer."""
    key = _laid_for(shown)
    found = _atlases.get(world.session_uid)
    if found is None or found[0] != key:
        positions, width, props = _layout(shown)
        laid = atlas.Atlas([int(b.rec["side"]) for b in shown], [np.frombuffer(b.rec["fill"], np.int32) for b in shown],
                           positions, width)
        gone = set(found[2]) if found is not None else set()
        gone |= {b.holder.name for b in bakes} | {b.obj_name for b in bakes}
        props.update((name, (None, None)) for name in gone - set(props))
        found = _atlases[world.session_uid] = (key, laid, props)
    _apply(found[2])
    return found[1]


def _apply(props):
    """Sets each named object's RECT and BLOCK (None: drops it)."""
    for name, (rect, block) in props.items():
        obj = bpy.data.objects.get(name)
        if obj is not None:
            _set(obj, storage.RECT, rect)
            _set(obj, storage.BLOCK, block)


def _relight_atlas(world, light, bakes):
    """Relights the TexelBakes that `world` lights into its atlas: each one's L . T per sample
    spread over its square by the stored fill (core.transfer.atlas.fill), the squares laid out
    anew whenever the set of bakes changes. A bake that does not fit the world's model shows
    none."""
    lit = [(b, relit((b.holder.session_uid, b.obj_name), b.rec, light) if b.obj_name in bpy.data.objects else None)
           for b in bakes]
    shown = [(b, values) for b, values in lit if values is not None]
    laid = _atlas(world, bakes, [b for b, _ in shown])
    for k, (b, values) in enumerate(shown):
        laid.write(k, values, sunlit(b.rec, light, len(values)))
    image = common.atlas_image(world)
    resized = tuple(image.size) != (laid.width, laid.width)
    if resized:
        image.generated_width = image.generated_height = laid.width
    image.pixels.foreach_set(laid.rgba.ravel())  # rows bottom first, as the squares' texels are
    image.update()
    if resized:  # the GPU's texture keeps its old size otherwise, and a render reads it scrambled
        image.gl_free()


def relight_all(force=False):
    """Relights every baked mesh whose lighting changed since it was last written (with `force`,
    every baked mesh, looked for anew). A mesh no object uses is not shown, so it waits: undo
    brings it back with its old signature, and it is relit then."""
    if force:
        rescan()
    worlds = {}
    for mesh in _baked_in("meshes"):
        rec = bake.record(mesh)
        if mesh.library is not None or not mesh.users:
            continue
        scene = bpy.data.scenes.get(rec.get("scene", ""))
        world = scene.world if scene is not None else None
        if world not in worlds:
            worlds[world] = lighting(world)
        signature = _signature(mesh, worlds[world])
        if force or _shown.get(mesh.session_uid) != signature:
            relight(mesh, worlds[world])
            _shown[mesh.session_uid] = signature
    lit = {}  # world: its TexelBakes
    for obj in _baked_in("objects"):
        for b in bake.texel_bakes(obj) if obj.library is None and obj.users_scene else ():
            scene = bpy.data.scenes.get(b.rec.get("scene", ""))
            if scene is not None and scene.world is not None:
                lit.setdefault(scene.world, []).append(b)
    for world, bakes in lit.items():
        if world not in worlds:
            worlds[world] = lighting(world)
        light = worlds[world]
        signature = (None if light is None else light.signature(), _laid_for(bakes))
        if force or _shown.get(world.session_uid) != signature:
            _relight_atlas(world, light, bakes)
            _shown[world.session_uid] = signature
    placed = {name for w in lit for name in _atlases[w.session_uid][2]}
    for uid in set(_atlases) - {w.session_uid for w in lit}:  # its world's last texel bake went (or another file's)
        _apply({name: (None, None) for name in set(_atlases.pop(uid)[2]) - placed})
