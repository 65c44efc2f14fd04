"""One projection from a world to its stored model, shared by the operator and Auto Update: the
world read together with the digests of what was read, the background job, and the stored
group with its provenance (the Mapping rotation and the input digests)."""
from dataclasses import dataclass

from ..core import progress
from ..core.model import choose
from ..core.record import storage
from . import inputs, nodes
from .transfer import relight
from . import world as world_io

__all__ = ["Reading", "read", "loaded", "start", "run", "store"]


@dataclass
class Reading:
    light: world_io.WorldLight
    digests: dict  # inputs.digests() when it was read: what the stored model will say it came from
    live_strength: bool  # whether the node group applies the strength live (world.live_strength)


def read(world, background=False):
    """The world's lighting and its input digests; a WorldError when it cannot be read. With
    `background`, the slow parts wait for the job: a Cycles render (in another process) or an
    image file's decode."""
    light = world_io.read_world(world, render_here=not background)
    return Reading(light, inputs.digests(world), world_io.live_strength(world) is not None)


def loaded(light, report=None):
    """Finishes what read(background=True) left for the job (a render or a decode), reporting its
    progress; gives the report for the rest of the job."""
    if light.pixels is None:
        light.pixels, light.render_s = light.pending.wait(progress.span(report, 0.0, 0.5))
        return progress.span(report, 0.5, 1.0)
    return report


def _work(reading, params):
    light = reading.light

    def work(report=None):
        report = loaded(light, report)
        outcome = choose.project(params, light.pixels, light.layout, light.strength, light.image_from_world,
                                 light.image_name, report)
        if outcome[0].method == "HAAR":  # its irradiance map too, here rather than on Blender's thread
            nodes.haar_group.prepare(storage.group(outcome[0]))
        return outcome
    return work


def start(reading, params):
    """The projection (and the render it may need) as a background progress.Job; its result is
    (result, choice)."""
    return progress.Job(_work(reading, params))


def run(reading, params):
    """The projection, here and now: (result, choice)."""
    return _work(reading, params)()


def store(world, reading, outcome):
    """Stores a finished projection on the world: (group, node tree, whether it was rebuilt)."""
    result, _ = outcome
    group = storage.group(result, source=reading.light.image_name)
    group[storage.MAPPING_ROTATION] = [float(a) for a in reading.light.mapping_euler]  # drives live rotation
    group[storage.INPUTS] = reading.digests
    if reading.live_strength:
        group[storage.STRENGTH] = float(reading.light.strength)
    if reading.light.render_s:
        group[storage.RENDER_TIME] = reading.light.render_s
    tree, rebuilt = nodes.store(world, group, result.specular.maps if result.specular else ())
    relight.relight_all()  # now, not at the next depsgraph update: a script reads the meshes next
    return group, tree, rebuilt
