"""An export that needs the world's radiance (the glTF and KTX specular chains, the EXR maps), as
a background job like a projection: the world is read on Blender's thread, and the slow parts
(a render or a decode), the prefilter and the writing run in the job. A glTF takes the scene's
baked meshes along (shadows())."""
import os

import bpy

from ..core import progress
from ..core.record import conversion
from . import projecting
from .transfer import bake, relight

__all__ = ["shadows", "start", "run"]


def _work(world, group, kind, base, shadows=None):
    light = projecting.read(world, background=True).light  # a WorldError here, on Blender's thread

    def work(report=None):
        report = projecting.loaded(light, report)
        opts = {"exports": [kind], "out": os.path.dirname(base), "map_height": 128}
        conversion.write_exports(dict(group, layout=light.layout), light.pixels, light.layout, base, opts,
                                 light.image_from_world, light.strength, report, shadows)
    return work


def shadows(scene):
    """The scene's SH-baked meshes whose bake fits them, with the world's SH lighting now, as
    exports.gltf takes them; None without any (Haar transfer has no glTF form here)."""
    light = relight.lighting(scene.world)
    coeffs = light.rgb if light is not None and light.method == "SH" else None
    depsgraph = bpy.context.evaluated_depsgraph_get()
    meshes = []
    for obj in scene.objects:
        t = bake.transfer_of(bake.record(obj.data)) if obj.type == "MESH" else None
        if t is not None and len(t) == len(obj.data.vertices):
            meshes.append((obj.name, *bake.surface(obj, depsgraph), t))
    return (coeffs, meshes) if meshes and coeffs is not None else None


def start(world, group, kind, base, shadows=None):
    """The export of `kind` (conversion.EXPORTS) as a progress.Job: its files are named as the
    batch names them for an input `base` (its stem plus the kind's suffixes)."""
    return progress.Job(_work(world, group, kind, base, shadows))


def run(world, group, kind, base, shadows=None):
    """The same export, here and now."""
    _work(world, group, kind, base, shadows)()
