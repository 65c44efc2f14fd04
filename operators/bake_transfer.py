"""Bake Transfer: the selected meshes' SH transfer (shadows from the world), stored on each mesh."""
import bpy

from ..addon.blender import relight, transfer
from ..addon.core import progress
from .common import ERRORS, BackgroundJob


class BASISLIGHT_OT_bake_transfer(BackgroundJob, bpy.types.Operator):
    """Bake how each vertex of the selected meshes sees the world (visibility times cosine, in
    the world's SH basis), so the preview shows the scene's shadows; visible meshes occlude"""

    bl_idname = "basis_lighting.bake_transfer"
    bl_label = "Bake Transfer"
    bl_options = {"REGISTER", "UNDO"}

    rays: bpy.props.IntProperty(name="Rays", default=256, min=16, max=4096,
                                description="Rays per vertex, over its hemisphere: more is less noise and slower")

    @classmethod
    def poll(cls, context):
        if cls.job_running():
            cls.poll_message_set("A bake is running; Esc cancels it")
            return False
        if context.scene is None or not any(o.type == "MESH" for o in context.selected_objects):
            cls.poll_message_set("Select the mesh objects to bake")
            return False
        return True

    def _gather(self, context):
        targets = [o for o in context.selected_objects if o.type == "MESH"]
        try:
            return transfer.Bake(context.scene, targets, self.rays)
        except ERRORS as err:
            self.report({"ERROR"}, str(err))
            return None

    def _finish(self, transfers):
        self._bake.store(transfers)
        relight.relight_all(force=True)
        self.report({"INFO"}, "Baked " + self._bake.summary())
        return {"FINISHED"}

    def execute(self, context):
        self._bake = self._gather(context)
        if self._bake is None:
            return {"CANCELLED"}
        return self._finish(progress.drain(self._bake.steps()))

    def invoke(self, context, event):
        """From the UI: a chunk of rays per timer tick, with progress; Esc cancels."""
        if context.window is None:
            return self.execute(context)
        self._bake = self._gather(context)
        if self._bake is None:
            return {"CANCELLED"}
        return self.start_job(context, progress.Steps(self._bake.steps()))

    def job_text(self):
        return f"baking {self._bake.vertices} vertices"

    def job_cancelled(self):
        self.report({"WARNING"}, "Bake cancelled; the stored transfer is unchanged")

    def job_finished(self, context, transfers):
        return self._finish(transfers)
