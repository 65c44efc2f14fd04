import bpy

from ..addon import nodes, storage

SAVED = "basis_lighting_materials"  # on each preview object: {"count": n, "<slot>": own material}


def preview_objects(scene):
    return [o for o in scene.objects if SAVED in o]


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
            if SAVED not in obj:  # remember the object's own materials once (empty slots omitted)
                saved = {str(i): s.material for i, s in enumerate(obj.material_slots) if s.material}
                obj[SAVED] = dict(saved, count=len(obj.material_slots))
            if not obj.material_slots:
                obj.data.materials.append(None)
            for slot in obj.material_slots:
                slot.material = mat
        self.report({"INFO"}, f"Preview material '{mat.name}' on {len(meshes)} object(s)")
        return {"FINISHED"}


def _restore(obj):
    saved = obj[SAVED]
    for i, slot in enumerate(obj.material_slots):
        slot.material = saved.get(str(i))
    while len(obj.material_slots) > saved["count"]:  # the slot add_preview had to create
        obj.data.materials.pop()


class BASISLIGHT_OT_remove_preview(bpy.types.Operator):
    """Give the preview objects their own materials back"""

    bl_idname = "basis_lighting.remove_preview"
    bl_label = "Remove Preview"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if context.scene is None or not preview_objects(context.scene):
            cls.poll_message_set("No object in this scene has a Basis Lighting preview")
            return False
        return True

    def execute(self, context):
        objects = preview_objects(context.scene)
        for obj in objects:
            _restore(obj)
            del obj[SAVED]
        self.report({"INFO"}, f"Restored the materials of {len(objects)} object(s)")
        return {"FINISHED"}


class BASISLIGHT_OT_toggle_preview(bpy.types.Operator):
    """Switch the preview objects between the basis approximation and their own materials under
    the real world lighting, for side-by-side judgement"""

    bl_idname = "basis_lighting.toggle_preview"
    bl_label = "Basis / Real Lighting"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return BASISLIGHT_OT_remove_preview.poll(context)

    def execute(self, context):
        objects = preview_objects(context.scene)
        mat = nodes.preview_material(context.scene.world)
        showing_basis = any(nodes.preview_world(slot.material) for o in objects for slot in o.material_slots)
        if not showing_basis and mat is None:
            self.report({"ERROR"}, "This scene's world has no preview material yet; use Add Preview to Selected")
            return {"CANCELLED"}
        for obj in objects:
            if showing_basis:
                _restore(obj)
            else:
                for slot in obj.material_slots:
                    slot.material = mat
        self.report({"INFO"}, "Showing the real world lighting" if showing_basis else "Showing the basis lighting")
        return {"FINISHED"}
