"""Basis Lighting: spherical-harmonics and Haar-wavelet previews of the world's HDR lighting."""
import bpy

from . import operators, ui
from .addon.blender import auto_update, batch, gltf_io
from .addon.blender.transfer import live

_register_classes, _unregister_classes = bpy.utils.register_classes_factory(ui.classes + operators.classes)
_cli = None

# Blender's glTF exporter and importer look these up on every enabled add-on's module.
glTF2ExportUserExtension, glTF2ImportUserExtension = gltf_io.Export, gltf_io.Import
draw_export = gltf_io.draw_export


def register():
    global _cli
    _register_classes()
    ui.register()
    auto_update.register()  # first: before a render, its update of the world runs before live's relight
    live.register()
    gltf_io.register(__name__)
    _cli = bpy.utils.register_cli_command("basis_lighting", batch.command)


def unregister():
    global _cli
    if _cli is not None:
        bpy.utils.unregister_cli_command(_cli)
        _cli = None
    gltf_io.unregister(__name__)
    live.unregister()
    auto_update.unregister()
    ui.unregister()
    _unregister_classes()
