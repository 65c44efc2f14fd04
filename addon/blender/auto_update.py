"""Auto Update: a stored model follows its world, as EEVEE's own world lighting does.

After depsgraph updates that touch a World, a node tree or an image, a timer waits until the
edits pause (DEBOUNCE), then re-projects one world whose inputs changed since its model was
projected (inputs.py), with the model's own settings, in the background job; when that one is
stored it looks again, so the last edit wins and a slider drag starts one job, not sixty. A
frame change (playback) starts the same wait, without putting it off again. A Mapping rotation
and a strength need none of this: the node group follows them live. A world with Auto Update
off, linked from a library, or whose update failed, stays stale, and the panel says what changed
(ui/status.py).

Timers never run in background mode, so before every render (F12, a script's render, each frame
of an animation render, the batch) the pending update of the rendered world runs to the end on
the spot: a render never shows stale lighting.

Writes from the timer push no undo step: an undo goes back to the edit's own step, which holds
the world and the coefficients as they were together.
"""
import time

import bpy
from bpy.app.handlers import persistent

from ..core.record import storage
from . import inputs, keyframes, nodes, projecting, properties
from . import world as world_io

__all__ = ["PROPERTY", "STALE_PROPERTY", "DEBOUNCE", "enabled", "stale", "state", "tick", "flush", "register",
           "unregister"]

PROPERTY = "basis_lighting_auto_update"  # World: whether its stored model follows it
STALE_PROPERTY = "basis_lighting_stale"  # World, read-only: what changed since the projection ("" when current)
DEBOUNCE = 0.3  # seconds without edits before a re-projection starts
POLL = 0.1  # seconds between looks at a running job

_due = [None]  # time.monotonic() after which the next look may start a job
_running = []  # at most one (world, reading, job)
_failed = {}  # world.session_uid: (the digests it failed on, the message)
started = [0]  # jobs started in this session, for tests and scripts


def enabled(world):
    """Whether Auto Update may re-project the world: on, and its model saved with this file."""
    return bool(getattr(world, PROPERTY, True)) and world_io.not_saved(world) is None


def _changed(world, group, now=False):
    """inputs.changed(), less the strength while the node group applies it live."""
    changed = inputs.changed(world, group.get(storage.INPUTS), now)
    if storage.STRENGTH in group and world_io.live_strength(world) is not None:
        changed = [aspect for aspect in changed if aspect != "strength"]
    return changed


def stale(world):
    """What changed in the world since its stored model was projected (inputs.ASPECTS names)."""
    group = properties.read(world)
    return _changed(world, group) if group else []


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
    if not _changed(world, group, now):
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
        _follow_live(world)
        return
    params = storage.params_of(properties.read(world))
    _running.append((world, reading, projecting.start(reading, params)))


def _follow_live(world):
    """When the world cannot be projected (its image gone, its pixels bad), the stored model
    still follows what the group applies live: a Mapping node added or a Background changed
    since rebuilds the group's inside, so a turn of a world whose file is missing turns the preview."""
    try:
        nodes.ensure_model_group(world)
    except storage.StorageError:
        pass


def _finish():
    world, reading, job = _running.pop()
    try:
        world.name
    except ReferenceError:  # removed while it was projected
        return
    if job.error is not None:
        _failed[world.session_uid] = (reading.digests, str(job.error))
        _follow_live(world)
    elif not job.cancelled:
        projecting.store(world, reading, job.result)


def tick(now=None, worlds=None):
    """The timer: finishes a done job, then starts the next update (of one of `worlds`, default
    all) once edits have paused. Returns the seconds until it wants to run again, or None when
    nothing is left."""
    now = time.monotonic() if now is None else now
    if _running:
        if not _running[0][2].done:
            return POLL
        _finish()
    if _due[0] is not None and now < _due[0]:
        return _due[0] - now
    _due[0] = None
    world = next((w for w in (bpy.data.worlds if worlds is None else worlds) if w is not None and _wants(w)), None)
    if world is None:
        return None
    _start(world)
    return POLL


def flush(worlds=None):
    """Runs the pending updates of `worlds` (default: every world) to the end, here and now:
    the names of the worlds it projected again."""
    _due[0] = None
    done = []
    while tick(worlds=worlds) is not None:
        if _running:
            done.append(_running[0][0].name)
            _running[0][2].wait()
    return done


def _timer():
    """tick() from the UI's timer, which leaves a running render alone: the render flushes first."""
    return POLL if bpy.app.is_job_running("RENDER") else tick()


def _schedule(again):
    """Lets the timer look once edits have paused: `again` puts off a wait already begun."""
    if again or _due[0] is None:
        _due[0] = time.monotonic() + DEBOUNCE
    if not bpy.app.timers.is_registered(_timer):
        bpy.app.timers.register(_timer, first_interval=DEBOUNCE)


@persistent
def _on_depsgraph(scene, depsgraph):
    kinds = (bpy.types.World, bpy.types.Image, bpy.types.NodeTree)
    if any(isinstance(update.id, kinds) for update in depsgraph.updates):
        _schedule(again=True)


@persistent
def _on_frame(scene, *_args):
    """Playback: a keyframed world is followed as its frames change, one projection at a time."""
    if scene.world is not None and scene.world.get(storage.KEY) is not None:
        _schedule(again=False)


@persistent
def _before_render(scene, *_args):
    if scene.world is not None and scene.world.get(storage.KEY) is not None and enabled(scene.world):
        keyframes.pose(scene.world, scene.frame_current + scene.frame_subframe)
        flush([scene.world])


_HANDLERS = ((bpy.app.handlers.depsgraph_update_post, _on_depsgraph), (bpy.app.handlers.frame_change_post, _on_frame),
             (bpy.app.handlers.render_pre, _before_render))


def _stale_text(world):
    return ", ".join(stale(world))


def register():
    setattr(bpy.types.World, PROPERTY, bpy.props.BoolProperty(
        name="Auto Update", default=True,
        description="Re-project the stored model when the world's lighting changes (image, nodes, ...)"))
    setattr(bpy.types.World, STALE_PROPERTY, bpy.props.StringProperty(
        name="Stale", get=_stale_text,
        description="What changed in the world since its stored model was projected, empty when it is current"))
    for handlers, handler in _HANDLERS:
        if handler not in handlers:
            handlers.append(handler)


def unregister():
    for handlers, handler in _HANDLERS:
        while handler in handlers:
            handlers.remove(handler)
    if bpy.app.timers.is_registered(_timer):
        bpy.app.timers.unregister(_timer)
    for _, _, job in _running:
        job.cancel()
        job.wait()
    _running.clear()
    delattr(bpy.types.World, PROPERTY)
    delattr(bpy.types.World, STALE_PROPERTY)
