"""Relighting of baked meshes: the shadowed diffuse L . T of each vertex, written to the mesh's
colour attribute that the world's node group reads (storage.SHADOWED, shown where
storage.BAKED is 1). L is the stored model as the world lights now: its live strength, and
turned by the same Mapping rotation the group turns normals by (SH: exact rotation; Haar: its
cube sampled again and its terms kept again, haar.turned), so a coefficient or term edit, a
strength change or a turn needs no new bake. live.py calls this before renders and after
updates; a mesh whose lighting did not change is not written again."""
from typing import NamedTuple

import bpy
import numpy as np

from ..core.basis import haar, rotation
from ..core.record import storage
from ..core.transfer import haar as haar_transfer
from ..core.transfer import sh as sh_transfer
from . import properties, transfer
from . import world as world_io

__all__ = ["Light", "lighting", "lit_group", "relight", "relight_all", "clear", "rescan"]

_shown = {}  # mesh.session_uid: the signature of what its attribute shows
_haar_kept = {}  # mesh.session_uid: what a Haar relight keeps between calls (_haar)
# The baked meshes' names, found again when the file's meshes change in number, a name no longer
# leads to a baked mesh, or rescan() says so (a new bake, a file load, undo): a depsgraph update
# then costs the baked meshes, not every mesh of the file (2.6 us a mesh, measured).
_baked = {"count": -1, "names": []}


def rescan(*_args):
    _baked["count"] = -1


def _baked_meshes():
    meshes = [bpy.data.meshes.get(name) for name in _baked["names"]]
    if _baked["count"] != len(bpy.data.meshes) or any(m is None or transfer.record(m) is None for m in meshes):
        meshes = [m for m in bpy.data.meshes if transfer.record(m) is not None]
        _baked.update(count=len(bpy.data.meshes), names=[m.name for m in meshes])
    return meshes


class Light(NamedTuple):
    """The world's lighting as it lights now, in world directions: SH coefficients (n*n, 3)
    (index None, size the bands), or Haar terms (index, rgb (k, 3)) on faces of `size`."""
    method: str
    size: int
    index: object
    rgb: np.ndarray

    def signature(self):
        return (self.method, self.size, None if self.index is None else self.index.tobytes(), self.rgb.tobytes())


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
        _turned[key] = _light(group, turn)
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


def _attribute(mesh, name, kind):
    found = mesh.attributes.get(name)
    if found is not None and (found.data_type, found.domain) != (kind, "POINT"):
        mesh.attributes.remove(found)
        found = None
    return found or mesh.attributes.new(name, kind, "POINT")


def clear(mesh):
    """Takes the mesh's shadows out of the preview (it shows unshadowed lighting again)."""
    for name in (storage.SHADOWED, storage.BAKED):
        if mesh.attributes.get(name) is not None:
            mesh.attributes.remove(mesh.attributes[name])
    _shown.pop(mesh.session_uid, None)
    _haar_kept.pop(mesh.session_uid, None)


def _haar(mesh, light):
    """Haar L . T of the mesh: its unshadowed diffuse at the baked normals (kept up to date by
    each change, haar_transfer.Unshadowed) less what it blocks, its transfer gathered at the
    lighting's kept terms once per index set (haar_transfer.Terms; a term's value edit costs one
    small product); None when the mesh has no Haar bake."""
    found = transfer.haar_of(mesh)
    if found is None:
        return None
    (n, packed), rec = found, transfer.record(mesh)
    key = (rec["shape"], rec["seconds"], light.size)
    kept = _haar_kept.get(mesh.session_uid)
    if kept is None or kept["key"] != key:
        normals = np.frombuffer(rec["normals"], np.float32).reshape(-1, 3)
        kept = _haar_kept[mesh.session_uid] = {"key": key, "open": haar_transfer.Unshadowed(normals, light.size),
                                               "terms": haar_transfer.Terms(packed, n)}
    if kept.get("index") != light.index.tobytes():
        kept.update(index=light.index.tobytes(), matrix=kept["terms"].at(light.index, light.size))
    return haar_transfer.relight(kept["matrix"], light.rgb, kept["open"](light.index, light.rgb))


def _relit(mesh, light):
    """(vertices, 3) shadowed diffuse of the mesh's bake under `light`, or None when they do not fit."""
    if light is None:
        return None
    if light.method == "HAAR":
        return _haar(mesh, light)
    t = transfer.transfer_of(mesh)
    return None if t is None else sh_transfer.relight(t, light.rgb)


def relight(mesh, light):
    """Writes L . T into the mesh's attribute; clears it when the bake no longer fits the mesh
    or the world's model (a Haar bake under an SH world, and the other way round)."""
    rec = transfer.record(mesh)
    relit = _relit(mesh, light) if rec is not None and rec["vertices"] == len(mesh.vertices) else None
    if relit is None:
        clear(mesh)
        return
    rgba = np.ones((len(relit), 4), np.float32)
    rgba[:, :3] = relit
    _attribute(mesh, storage.SHADOWED, "FLOAT_COLOR").data.foreach_set("color", rgba.ravel())
    _attribute(mesh, storage.BAKED, "FLOAT").data.foreach_set("value", np.ones(len(relit), np.float32))
    mesh.update_tag()


def _signature(mesh, light):
    rec = transfer.record(mesh)
    return (rec["shape"], rec["seconds"], len(mesh.vertices), None if light is None else light.signature())


def relight_all(force=False):
    """Relights every baked mesh whose lighting changed since it was last written (with `force`,
    every baked mesh, looked for anew). A mesh no object uses is not shown, so it waits: undo
    brings it back with its old signature, and it is relit then."""
    if force:
        rescan()
    worlds = {}
    for mesh in _baked_meshes():
        rec = transfer.record(mesh)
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
