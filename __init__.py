"""Basis Lighting: spherical-harmonics and Haar-wavelet previews of the world's HDR lighting."""
import bpy

from . import operators, ui
from .addon import live

_classes = ui.classes + operators.classes


def register():
    for cls in _classes:
        bpy.utils.register_class(cls)
    ui.register_properties()
    live.register()


def unregister():
    live.unregister()
    ui.unregister_properties()
    for cls in reversed(_classes):
        bpy.utils.unregister_class(cls)
