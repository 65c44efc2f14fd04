"""Update World Lighting: the pending Auto Updates, here and now (scripts, headless pipelines)."""
import bpy

from ..addon.blender import auto_update


class BASISLIGHT_OT_update_world(bpy.types.Operator):
    """Project again, now, every world with Auto Update on whose lighting changed since its
    projection (what Auto Update does once edits pause, and every render does first)"""

    bl_idname = "basis_lighting.update_world"
    bl_label = "Update World Lighting"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        done = auto_update.flush()
        for world in bpy.data.worlds:
            state = auto_update.state(world)
            if state not in (None, "pending", "updating"):  # an error only for the world this scene renders
                level = {"ERROR"} if world == context.scene.world else {"WARNING"}
                self.report(level, f"World '{world.name}' could not be updated: {state}")
            elif auto_update.stale(world):
                self.report({"WARNING"}, f"World '{world.name}' stays stale ({', '.join(auto_update.stale(world))} "
                                         "changed): Auto Update is off or its model is not saved with this file")
        self.report({"INFO"}, f"Projected again: {', '.join(done)}" if done else "Every stored model is current")
        return {"FINISHED"}
