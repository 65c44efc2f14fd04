import bpy

from ..addon import nodes, storage


class BASISLIGHT_OT_add_preview(bpy.types.Operator):
    """Give the selected meshes a material that shows the stored basis lighting (albedo * E / pi)"""

    bl_idname = "basis_lighting.add_preview"
    bl_label = "Add Preview to Selected"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if not any(o.type == "MESH" for o in context.selected_objects):
            cls.poll_message_set("Select at least one mesh object")
            return False
        return True

    def execute(self, context):
        world = context.scene.world
        try:
            tree = nodes.ensure_model_group(world)
        except storage.StorageError as err:
            self.report({"ERROR"}, f"World '{getattr(world, 'name', '')}': {err}; run Project World Lighting first")
            return {"CANCELLED"}
        mat = nodes.ensure_preview_material(tree)
        meshes = [o for o in context.selected_objects if o.type == "MESH"]
        for obj in meshes:
            if not obj.material_slots:
                obj.data.materials.append(mat)
            for slot in obj.material_slots:
                slot.material = mat
        self.report({"INFO"}, f"Preview material '{mat.name}' on {len(meshes)} object(s)")
        return {"FINISHED"}
