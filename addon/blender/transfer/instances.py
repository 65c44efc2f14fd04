"""What a bake samples and what casts its shadows, objects and collection instances alike: a
Target is a mesh object where it is, or one mesh of a collection instance where that instance
places it (as the depsgraph renders it). A collection instance's texel bakes are kept on its
instancer (storage.INSTANCES_KEY: {object name: record}), one per instanced mesh, so every
instance of a collection has its own shadows."""
import hashlib
from typing import NamedTuple

import numpy as np

from ...core.record import storage

__all__ = ["Target", "is_instancer", "of_instancer", "visible", "records", "key"]


class Target(NamedTuple):
    """A mesh object, or (with `instancer`) one mesh of a collection instance at `matrix` (4x4)."""
    obj: object
    instancer: object = None
    matrix: object = None

    @property
    def name(self):
        return self.obj.name if self.instancer is None else f"{self.instancer.name} > {self.obj.name}"

    def world_matrix(self):
        return np.array(self.obj.matrix_world if self.matrix is None else self.matrix, dtype=np.float64)


def is_instancer(obj):
    return obj.instance_type == "COLLECTION" and obj.instance_collection is not None


def _instanced(depsgraph, wanted=None):
    """Targets of every mesh the depsgraph instances from a collection (of the instancers in
    `wanted` only, when given); a mesh instanced twice by one instancer counts once (nested
    collections)."""
    found = {}
    for inst in depsgraph.object_instances:
        parent = inst.parent.original if inst.is_instance and inst.parent is not None else None
        if parent is None or inst.object.type != "MESH" or (wanted is not None and parent not in wanted):
            continue
        target = Target(inst.object.original, parent, np.array(inst.matrix_world, dtype=np.float64))
        found.setdefault(target.name, target)
    return list(found.values())


def of_instancer(instancer, depsgraph):
    """The Targets of an instancer's meshes, by name."""
    return sorted(_instanced(depsgraph, {instancer}), key=lambda t: t.name)


def visible(scene, depsgraph, also=()):
    """The Targets that cast shadows: every visible mesh object of the scene, the meshes its
    collection instances place, and the Targets `also` (the baked ones, visible or not)."""
    every = {o.name: Target(o) for o in scene.objects if o.type == "MESH" and o.visible_get()}
    every.update((t.name, t) for t in _instanced(depsgraph))
    every.update((t.name, t) for t in also)
    return list(every.values())


def records(instancer):
    """{object name: texel bake record} kept on an instancer (empty when it has none)."""
    found = instancer.get(storage.INSTANCES_KEY) if instancer is not None else None
    return {name: rec for name, rec in found.items() if hasattr(rec, "keys")} if hasattr(found, "keys") else {}


def key(name):
    """An ID-property key for a Target's name (Blender's keys hold 63 bytes; two names may not)."""
    return name if len(name.encode()) <= 63 else hashlib.sha1(name.encode()).hexdigest()[:16]
