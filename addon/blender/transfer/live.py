"""Handlers that keep derived data in step with the stored coefficients.

SH needs none for unshadowed lighting (its drivers read the World directly). A Haar irradiance
map is resynced from its World's terms, and baked meshes are relit (relight.py), before every
render and after depsgraph updates, so editing a stored term or coefficient, turning the world
or changing its strength shows up in the next render or viewport redraw without re-projecting
the HDRI or baking again.
"""
import bpy
from bpy.app.handlers import persistent

from ..nodes import haar_group, materials
from . import bake, relight

_HANDLERS = (bpy.app.handlers.render_pre, bpy.app.handlers.depsgraph_update_post,
             bpy.app.handlers.frame_change_post)
_RESCANS = (bpy.app.handlers.load_post, bpy.app.handlers.undo_post, bpy.app.handlers.redo_post)


@persistent
def _sync(scene=None, depsgraph=None):
    bake.forget(depsgraph)
    if depsgraph is not None:
        materials.follow_all(depsgraph)
    haar_group.sync_all()
    relight.relight_all()


@persistent
def _rescan(*_args):
    relight.rescan()


def _pairs():
    return [(h, _sync) for h in _HANDLERS] + [(h, _rescan) for h in _RESCANS]


def register():
    for handlers, fn in _pairs():
        if fn not in handlers:
            handlers.append(fn)


def unregister():
    for handlers, fn in _pairs():
        while fn in handlers:
            handlers.remove(fn)
