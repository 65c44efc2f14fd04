"""Preview Shading: the preview material shows diffuse, specular or both, or each object its own
materials under the basis lighting."""
import bpy
from bpy.props import EnumProperty

from ..addon.blender import nodes
from ..addon.core.record import storage
from .common import model_group, preview_objects, show_preview, showing_basis


class BASISLIGHT_OT_preview_shading(bpy.types.Operator):
    """Show the diffuse lighting, the specular (prefiltered reflection at the preview's
    Roughness), or both on the preview material, or each object's own materials lit by the
    basis lighting"""

    bl_idname = "basis_lighting.preview_shading"
    bl_label = "Preview Shading"
    bl_options = {"REGISTER", "UNDO"}

    shading: EnumProperty(name="Shading", items=nodes.preview.SHADINGS, default="DIFFUSE")

    @classmethod
    def poll(cls, context):
        if context.scene is None or nodes.preview.material(context.scene.world) is None:
            cls.poll_message_set("This scene's world has no preview material yet; use Add Preview to Selected")
            return False
        return True

    def execute(self, context):
        world = context.scene.world
        tree = model_group(self, world)
        if tree is None:
            return {"CANCELLED"}
        mat = nodes.preview.ensure(tree, self.shading)
        unread = {}
        for obj in preview_objects(context.scene):
            if showing_basis(obj):
                unread.update(show_preview(obj, mat))
        if unread:
            self.report({"WARNING"}, "Clay for what the preview cannot read: " + "; ".join(unread.values()))
        if self.shading != "DIFFUSE" and "specular_min_roughness" not in world[storage.KEY]:
            self.report({"WARNING"}, "The stored model has no specular: project with Specular on; specular shows black")
        elif not unread:
            self.report({"INFO"}, f"Preview shows {self.shading.lower()}")
        return {"FINISHED"}
