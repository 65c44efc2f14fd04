"""Add Preview to Selected: the selected meshes show the stored basis lighting."""
import bpy

from ..addon.blender import nodes
from ..addon.core.record import storage
from .common import meshes_of, model_group, show_preview


class BASISLIGHT_OT_add_preview(bpy.types.Operator):
    """Give the selected meshes (and those of selected collection instances) a material that shows
    the stored basis lighting (albedo * E / pi)"""

    bl_idname = "basis_lighting.add_preview"
    bl_label = "Add Preview to Selected"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if not meshes_of(context.selected_objects):
            cls.poll_message_set("Select at least one mesh object")
            return False
        return True

    def execute(self, context):
        tree = model_group(self, context.scene.world)
        if tree is None:
            return {"CANCELLED"}
        mat = nodes.preview.ensure(tree)
        meshes, unread = meshes_of(context.selected_objects), {}
        for obj in meshes:
            if storage.MATERIALS_KEY not in obj:  # remember the object's own materials once (empty slots omitted)
                saved = {str(i): s.material for i, s in enumerate(obj.material_slots) if s.material}
                obj[storage.MATERIALS_KEY] = dict(saved, count=len(obj.material_slots))
            unread.update(show_preview(obj, mat))
        if unread:
            self.report({"WARNING"}, "Clay for what the preview cannot read: " + "; ".join(unread.values()))
        self.report({"INFO"}, f"Preview material '{mat.name}' on {len(meshes)} object(s)")
        return {"FINISHED"}
