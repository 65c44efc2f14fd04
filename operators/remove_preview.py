"""Remove Preview: the preview objects get their own materials back."""
import bpy

from ..addon.core.record import storage
from ..addon.blender import nodes
from .common import preview_objects, preview_poll, restore


class BASISLIGHT_OT_remove_preview(bpy.types.Operator):
    """Give the preview objects their own materials back"""

    bl_idname = "basis_lighting.remove_preview"
    bl_label = "Remove Preview"
    bl_options = {"REGISTER", "UNDO"}

    poll = classmethod(preview_poll)

    def execute(self, context):
        objects = preview_objects(context.scene)
        for obj in objects:
            restore(obj)
            del obj[storage.MATERIALS_KEY]
        nodes.materials.remove_unused()
        self.report({"INFO"}, f"Restored the materials of {len(objects)} object(s)")
        return {"FINISHED"}
