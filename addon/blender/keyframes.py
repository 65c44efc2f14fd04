"""A World's keyframed values at a frame, written into the World itself.

While an animation renders, Blender evaluates keyframes only in the render's own copy of the
data: the World that a projection reads keeps the values of the frame it was left at. Before
each frame's projection the keyframes of the World and its node tree are posed here (frame_set
cannot be called from a render handler: it waits on the render)."""
__all__ = ["pose"]


def _fcurves(data):
    """The F-curves animating `data` (an ID), on every line: actions with slots (4.4 and later;
    from 5.0 the only kind) keep them in the slot's channel bag."""
    anim = data.animation_data if data is not None else None
    action = anim.action if anim is not None else None
    if action is None:
        return []
    slot = getattr(anim, "action_slot", None)
    if slot is not None:
        from bpy_extras import anim_utils
        bag = anim_utils.action_get_channelbag_for_slot(action, slot)
        return list(bag.fcurves) if bag is not None else []
    return list(action.fcurves)


def _set(data, fcurve, frame):
    owner, _, name = fcurve.data_path.rpartition(".")
    target = data.path_resolve(owner) if owner else data
    value = fcurve.evaluate(frame)
    current = getattr(target, name)
    if hasattr(current, "__len__") and not isinstance(current, str):
        kind = type(current[fcurve.array_index])
        if current[fcurve.array_index] != kind(value):
            current[fcurve.array_index] = kind(value)
    elif not isinstance(current, str) and current != type(current)(value):
        setattr(target, name, type(current)(value))


def pose(world, frame):
    """Sets every keyframed value of the World and its node tree to its value at `frame`."""
    for data in (world, world.node_tree):
        for fcurve in _fcurves(data):
            if not fcurve.mute:
                _set(data, fcurve, frame)
