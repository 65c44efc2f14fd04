"""Remove Shadows: the selected objects' bakes go, and their meshes are as before the bake."""
import bpy

from ..addon.blender.transfer import bake, relight


class BASISLIGHT_OT_remove_shadows(bpy.types.Operator):
    """Take the baked shadows off the selected objects (their bakes, and the lightmaps and relit
    values the bakes added to their meshes), so they preview unshadowed again"""

    bl_idname = "basis_lighting.remove_shadows"
    bl_label = "Remove Shadows"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if not any(bake.record_of(o) is not None or bake.texel_bakes(o) for o in context.selected_objects):
            cls.poll_message_set("Select baked objects")
            return False
        return True

    def execute(self, context):
        removed = [o.name for o in context.selected_objects if bake.remove(o)]
        relight.relight_all(force=True)
        self.report({"INFO"}, f"Removed the shadows of {len(removed)} object(s): {', '.join(removed)}")
        return {"FINISHED"}
