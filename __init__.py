"""Basis Lighting: spherical-harmonics and Haar-wavelet previews of the world's HDR lighting."""
import bpy

from . import operators, ui
from .addon import batch, live

_classes = ui.classes + operators.classes
_cli = None


def register():
    global _cli
    for cls in _classes:
        bpy.utils.register_class(cls)
    ui.register()
    live.register()
    _cli = bpy.utils.register_cli_command("basis_lighting", batch.command)


def unregister():
    global _cli
    if _cli is not None:
        bpy.utils.unregister_cli_command(_cli)
        _cli = None
    live.unregister()
    ui.unregister()
    for cls in reversed(_classes):
        bpy.utils.unregister_class(cls)
