"""Basis / Real Lighting: the preview objects switch between the basis and their own materials."""
import bpy

from ..addon.blender import nodes
from .common import preview_objects, preview_poll, restore, show_preview


class BASISLIGHT_OT_toggle_preview(bpy.types.Operator):
    """Switch the preview objects between the basis approximation and their own materials under
    the real world lighting, for side-by-side judgement"""

    bl_idname = "basis_lighting.toggle_preview"
    bl_label = "Basis / Real Lighting"
    bl_options = {"REGISTER", "UNDO"}

    poll = classmethod(preview_poll)

    def execute(self, context):
        objects = preview_objects(context.scene)
        mat = nodes.preview.material(context.scene.world)
        showing_basis = any(nodes.preview.world_of(slot.material) for o in objects for slot in o.material_slots)
        if not showing_basis and mat is None:
            self.report({"ERROR"}, "This scene's world has no preview material yet; use Add Preview to Selected")
            return {"CANCELLED"}
        for obj in objects:
            if showing_basis:
                restore(obj)
            else:
                show_preview(obj, mat)
        self.report({"INFO"}, "Showing the real world lighting" if showing_basis else "Showing the basis lighting")
        return {"FINISHED"}
