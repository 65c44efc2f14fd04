"""Basis Lighting: spherical-harmonics and Haar-wavelet previews of the world's HDR lighting."""
import bpy

from . import operators, ui
from .addon.blender import auto_update, batch, live

_register_classes, _unregister_classes = bpy.utils.register_classes_factory(ui.classes + operators.classes)
_cli = None


def register():
    global _cli
    _register_classes()
    ui.register()
    live.register()
    auto_update.register()
    _cli = bpy.utils.register_cli_command("basis_lighting", batch.command)


def unregister():
    global _cli
    if _cli is not None:
        bpy.utils.unregister_cli_command(_cli)
        _cli = None
    auto_update.unregister()
    live.unregister()
    ui.unregister()
    _unregister_classes()
