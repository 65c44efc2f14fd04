"""Relighting of baked meshes: the shadowed diffuse L . T of each vertex, written to the mesh's
colour attribute that the world's node group reads (storage.SHADOWED, shown where
storage.BAKED is 1). L is the stored SH model as the world lights now: its live strength, and
turned by the same Mapping rotation the group turns normals by (exact SH rotation), so a
coefficient edit, a strength change or a turn needs no new bake. live.py calls this before
renders and after updates; a mesh whose lighting did not change is not written again."""
import bpy
import numpy as np

from ..core.basis import rotation
from ..core.record import storage
from ..core.transfer import sh as sh_transfer
from . import properties, transfer
from . import world as world_io

__all__ = ["lighting", "relight", "relight_all", "clear", "rescan"]

_shown = {}  # mesh.session_uid: the signature of what its attribute shows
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


def lighting(world):
    """The world's SH radiance coefficients (n*n, 3) as it lights now, in world directions, or None."""
    group = properties.current(world) if world is not None else None
    if group is None or group.get("method") != "SH":
        return None
    try:
        coeffs = storage.sh_coefficients(group)
    except storage.StorageError:
        return None
    turn = world_io.lookup_rotation(world, group.get(storage.MAPPING_ROTATION, (0.0, 0.0, 0.0)))
    return coeffs if np.allclose(turn, np.eye(3)) else rotation.rotate(coeffs, turn)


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


def relight(mesh, coeffs):
    """Writes L . T into the mesh's attribute; clears it when the bake no longer fits the mesh."""
    t = transfer.transfer_of(mesh)
    if t is None or len(t) != len(mesh.vertices) or coeffs is None:
        clear(mesh)
        return
    rgba = np.ones((len(t), 4), np.float32)
    rgba[:, :3] = sh_transfer.relight(t, coeffs)
    _attribute(mesh, storage.SHADOWED, "FLOAT_COLOR").data.foreach_set("color", rgba.ravel())
    _attribute(mesh, storage.BAKED, "FLOAT").data.foreach_set("value", np.ones(len(t), np.float32))
    mesh.update_tag()


def _signature(mesh, coeffs):
    rec = transfer.record(mesh)
    return (rec["shape"], rec["seconds"], len(mesh.vertices), None if coeffs is None else coeffs.tobytes())


def relight_all(force=False):
    """Relights every baked mesh whose lighting changed since it was last written (with `force`,
    every baked mesh, looked for anew)."""
    if force:
        rescan()
    worlds = {}
    for mesh in _baked_meshes():
        rec = transfer.record(mesh)
        if mesh.library is not None:
            continue
        scene = bpy.data.scenes.get(rec.get("scene", ""))
        world = scene.world if scene is not None else None
        if world not in worlds:
            worlds[world] = lighting(world)
        signature = _signature(mesh, worlds[world])
        if force or _shown.get(mesh.session_uid) != signature:
            relight(mesh, worlds[world])
            _shown[mesh.session_uid] = signature
