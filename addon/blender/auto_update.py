"""Auto Update: a stored model follows its world, as EEVEE's own world lighting does.

After depsgraph updates that touch a World, a node tree or an image, a timer waits until the
edits pause (DEBOUNCE), then re-projects one world whose inputs changed since its model was
projected (inputs.py), with the model's own settings, in the background job; when that one is
stored it looks again, so the last edit wins and a slider drag starts one job, not sixty. A
Mapping rotation needs none of this: the node group turns with it live. A world with Auto Update
off, or whose update failed, stays stale, and the panel says what changed (ui/status.py).

Writes from the timer push no undo step: an undo goes back to the edit's own step, which holds
the world and the coefficients as they were together.
"""
import time

import bpy
from bpy.app.handlers import persistent

from ..core.record import storage
from . import inputs, projecting, properties
from . import world as world_io

__all__ = ["PROPERTY", "DEBOUNCE", "enabled", "stale", "state", "tick", "flush", "register", "unregister"]

PROPERTY = "basis_lighting_auto_update"  # World: whether its stored model follows it
DEBOUNCE = 0.3  # seconds without edits before a re-projection starts
POLL = 0.1  # seconds between looks at a running job

_due = [None]  # time.monotonic() after which the next look may start a job
_running = []  # at most one (world, reading, job)
_failed = {}  # world.session_uid: (the digests it failed on, the message)
started = [0]  # jobs started in this session, for tests and scripts


def enabled(world):
    return bool(getattr(world, PROPERTY, True))


def stale(world):
    """What changed in the world since its stored model was projected (inputs.ASPECTS names)."""
    group = properties.read(world)
    return inputs.changed(world, group.get(storage.INPUTS)) if group else []


def state(world):
    """"updating", "pending", the failure's message, or None, for the panel."""
    if any(w == world for w, _, _ in _running):
        return "updating"
    failed = _failed.get(world.session_uid)
    if failed is not None:
        return failed[1]
    return "pending" if enabled(world) and _due[0] is not None and stale(world) else None


def _wants(world):
    group = properties.read(world)
    if not enabled(world) or group is None:
        return False
    now = _digests(world)  # once: a dirty image's pixels are hashed
    if not inputs.changed(world, group.get(storage.INPUTS), now):
        return False
    failed = _failed.get(world.session_uid)
    return failed is None or failed[0] != now


def _digests(world):
    try:
        return inputs.digests(world)
    except world_io.WorldError:
        return None


def _start(world):
    started[0] += 1
    _failed.pop(world.session_uid, None)
    try:
        reading = projecting.read(world, background=True)  # here: Blender's image buffer; a render waits
    except world_io.WorldError as err:
        _failed[world.session_uid] = (_digests(world), str(err))
        return
    params = storage.params_of(properties.read(world))
    _running.append((world, reading, projecting.start(reading, params)))


def _finish():
    world, reading, job = _running.pop()
    try:
        world.name
    except ReferenceError:  # removed while it was projected
        return
    if job.error is not None:
        _failed[world.session_uid] = (reading.digests, str(job.error))
    elif not job.cancelled:
        projecting.store(world, reading, job.result)


def tick(now=None):
    """The timer: finishes a done job, then starts the next update once edits have paused.
    Returns the seconds until it wants to run again, or None when nothing is left."""
    now = time.monotonic() if now is None else now
    if _running:
        if not _running[0][2].done:
            return POLL
        _finish()
    if _due[0] is not None and now < _due[0]:
        return _due[0] - now
    _due[0] = None
    world = next((w for w in bpy.data.worlds if _wants(w)), None)
    if world is None:
        return None
    _start(world)
    return POLL


def flush():
    """Runs every pending update to the end, here and now (scripts, tests, the batch)."""
    _due[0] = None
    while tick() is not None:
        if _running:
            _running[0][2].wait()


@persistent
def _on_depsgraph(scene, depsgraph):
    kinds = (bpy.types.World, bpy.types.Image, bpy.types.NodeTree)
    if any(isinstance(update.id, kinds) for update in depsgraph.updates):
        _due[0] = time.monotonic() + DEBOUNCE
        if not bpy.app.timers.is_registered(tick):
            bpy.app.timers.register(tick, first_interval=DEBOUNCE)


def register():
    setattr(bpy.types.World, PROPERTY, bpy.props.BoolProperty(
        name="Auto Update", default=True,
        description="Re-project the stored model when the world's lighting changes (image, strength, nodes, ...)"))
    if _on_depsgraph not in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.append(_on_depsgraph)


def unregister():
    while _on_depsgraph in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.remove(_on_depsgraph)
    if bpy.app.timers.is_registered(tick):
        bpy.app.timers.unregister(tick)
    for _, _, job in _running:
        job.cancel()
        job.wait()
    _running.clear()
    delattr(bpy.types.World, PROPERTY)
