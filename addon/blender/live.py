"""Handlers that keep derived data in step with the stored coefficients.

SH needs none (its drivers read the World directly). A Haar irradiance map is resynced from its
World's terms before every render and after depsgraph updates, so editing or zeroing a stored
term shows up in the next render or viewport redraw without re-projecting the HDRI.
"""
import bpy
from bpy.app.handlers import persistent

from .nodes import haar_group

_HANDLERS = (bpy.app.handlers.render_pre, bpy.app.handlers.depsgraph_update_post)


@persistent
def _sync(*_args):
    haar_group.sync_all()


def register():
    for handlers in _HANDLERS:
        if _sync not in handlers:
            handlers.append(_sync)


def unregister():
    for handlers in _HANDLERS:
        while _sync in handlers:
            handlers.remove(_sync)
