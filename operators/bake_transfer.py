"""Bake Transfer: the selected meshes' SH transfer (shadows from the world), stored on each mesh."""
import bpy

from ..addon.blender import projecting, properties, relight, transfer
from ..addon.blender import world as world_io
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
    bounce: bpy.props.BoolProperty(
        name="Bounce", default=False,
        description="Add one interreflected bounce: light off the occluders (their material's grey albedo); "
                    "every visible mesh is baked too, so it takes about twice as long")
    auto: bpy.props.BoolProperty(
        name="Auto Bands", default=False,
        description="Pick the world's SH band count for the shadowed scene: the smallest that meets the tolerance "
                    "at the baked vertices against a dense reference (the world is projected again at it)")
    tolerance: bpy.props.FloatProperty(name="Tolerance", default=0.05, min=0.001, max=1.0, subtype="FACTOR",
                                       description="Auto Bands: relative RMS error of the shadowed diffuse allowed")
    max_bands: bpy.props.IntProperty(name="Most Bands", default=9, min=1, max=17,
                                     description="Auto Bands: the largest band count tried (the bake runs at it)")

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
        world = context.scene.world
        try:
            if self.auto and world_io.not_saved(world):
                raise transfer.BakeError(world_io.not_saved(world))
            reading = projecting.read(world) if self.auto else None
            return transfer.Bake(context.scene, targets, self.rays, reading, self.tolerance, self.max_bands,
                                 self.bounce)
        except ERRORS as err:
            self.report({"ERROR"}, str(err))
            return None

    def _finish(self, transfers):
        bake = self._bake
        if bake.choice is not None:  # the world's model at the band count chosen
            world = bake.scene.world
            projecting.store(world, bake.reading, projecting.run(bake.reading, bake.world_params(properties.read(world))))
        bake.store(transfers)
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
