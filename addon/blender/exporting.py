"""An export that needs the world's radiance (the glTF and KTX specular chains, the EXR maps), as
a background job like a projection: the world is read on Blender's thread, and the slow parts
(a render or a decode), the prefilter and the writing run in the job."""
import os

from ..core import progress
from ..core.record import conversion
from . import projecting

__all__ = ["start", "run"]


def _work(world, group, kind, base):
    light = projecting.read(world, background=True).light  # a WorldError here, on Blender's thread

    def work(report=None):
        report = projecting.loaded(light, report)
        opts = {"exports": [kind], "out": os.path.dirname(base), "map_height": 128}
        conversion.write_exports(dict(group, layout=light.layout), light.pixels, light.layout, base, opts,
                                 light.image_from_world, light.strength, report)
    return work


def start(world, group, kind, base):
    """The export of `kind` (conversion.EXPORTS) as a progress.Job: its files are named as the
    batch names them for an input `base` (its stem plus the kind's suffixes)."""
    return progress.Job(_work(world, group, kind, base))


def run(world, group, kind, base):
    """The same export, here and now."""
    _work(world, group, kind, base)()
