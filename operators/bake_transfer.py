"""Bake Transfer: the selected meshes' transfer (shadows from the world) in the world's basis, SH
or Haar, or the cheaper one that meets a tolerance (Auto), stored on each mesh."""
import bpy

from ..addon.blender import projecting, properties
from ..addon.blender.transfer import bake, instances, relight
from ..addon.blender import world as world_io
from ..addon.core import progress
from ..addon.core.transfer import haar as haar_transfer
from .common import ERRORS, BackgroundJob


class BASISLIGHT_OT_bake_transfer(BackgroundJob, bpy.types.Operator):
    """Bake how the selected meshes and collection instances see the world (visibility times
    cosine, in the world's basis: SH for soft shadows, Haar for sharp ones), so the preview shows
    the scene's shadows; visible meshes occlude"""

    bl_idname = "basis_lighting.bake_transfer"
    bl_label = "Bake Transfer"
    bl_options = {"REGISTER", "UNDO"}

    basis: bpy.props.EnumProperty(name="Basis", default="WORLD", items=(
        ("WORLD", "World's Model", "Bake for the world's stored model: SH transfer for an SH world, Haar for a Haar one"),
        ("AUTO", "Auto", "Bake once and keep the cheaper of SH and Haar (in stored lighting numbers) that meets the "
                         "tolerance at the baked vertices; the world is projected again with it")))
    rays: bpy.props.IntProperty(name="Rays", default=256, min=16, max=4096,
                                description="SH: rays per vertex, over its hemisphere: more is less noise and slower")
    face_size: bpy.props.EnumProperty(
        name="Face Size", default="32", items=[(str(n), f"{n}", f"6 x {n} x {n} directions a vertex")
                                               for n in (16, 32, 64)],
        description="Haar: the cube the transfer is sampled on, one ray a texel (a 64 world's finest level is dropped at 32)")
    terms: bpy.props.IntProperty(name="Transfer Terms", default=haar_transfer.TERMS, min=8, max=4096,
                                 description="Haar: the largest terms kept a vertex (4 bytes each)")
    bounce: bpy.props.BoolProperty(
        name="Bounce", default=False,
        description="Add one interreflected bounce: light off the occluders (their material's grey albedo); "
                    "every visible mesh is baked too, so it takes about twice as long")
    auto: bpy.props.BoolProperty(
        name="Auto Bands", default=False,
        description="Pick the world's SH band count for the shadowed scene: the smallest that meets the tolerance "
                    "at the baked vertices against a dense reference (the world is projected again at it)")
    tolerance: bpy.props.FloatProperty(name="Tolerance", default=0.05, min=0.001, max=1.0, subtype="FACTOR",
                                       description="Auto: relative RMS error of the shadowed diffuse allowed")
    max_bands: bpy.props.IntProperty(name="Most Bands", default=9, min=1, max=17,
                                     description="Auto Bands: the largest band count tried (the bake runs at it)")
    sampling: bpy.props.EnumProperty(name="Sampling", default="AUTO", items=(
        ("AUTO", "Auto", "Texels where the mesh's vertices are sparser than the texels would be (a 4-vertex floor, "
                         "a Subdivision cage), where objects share a mesh or modifiers copy vertices; else vertices"),
        ("TEXELS", "Texels", "At the texels of a lightmap over the surface after its modifiers, each object its own "
                             "(its UV map where it can serve, else a Smart UV Project kept apart from the UV maps)"),
        ("VERTICES", "Vertices", "At the mesh's own vertices (per mesh: dense meshes, and the glTF export's shadows)")))
    density: bpy.props.FloatProperty(name="Density", default=0.0, min=0.0, max=1e5, subtype="NONE",
                                     description="Texels a metre; 0: Auto, about one texel a rendered pixel where the "
                                                 "camera sees the baked objects, within a bake time")

    @classmethod
    def poll(cls, context):
        if cls.job_running():
            cls.poll_message_set("A bake is running; Esc cancels it")
            return False
        if context.scene is None or not any(o.type == "MESH" or instances.is_instancer(o)
                                            for o in context.selected_objects):
            cls.poll_message_set("Select the mesh objects or collection instances to bake")
            return False
        return True

    def _gather(self, context):
        targets = [o for o in context.selected_objects if o.type == "MESH" or instances.is_instancer(o)]
        world = context.scene.world
        group = properties.read(world)
        auto = self.basis == "AUTO" or (self.auto and group is not None and group.get("method") == "SH")
        try:
            if auto and world_io.not_saved(world):
                raise bake.BakeError(world_io.not_saved(world))
            reading = projecting.read(world) if auto else None
            job = bake.Bake(context.scene, targets, self.rays, reading, self.tolerance, self.max_bands,
                            self.bounce, self.basis, int(self.face_size), self.terms, self.sampling, self.density)
        except ERRORS as err:
            self.report({"ERROR"}, str(err))
            return None
        self.report({"INFO"}, f"Baking {job.estimate_text()}")
        return job

    def _finish(self, transfers):
        job = self._bake
        if job.choice is not None:  # the world's model at the band count chosen
            world = job.scene.world
            projecting.store(world, job.reading, projecting.run(job.reading, job.world_params(properties.read(world))))
        job.store(transfers)
        relight.relight_all(force=True)
        self.report({"INFO"}, "Baked " + job.summary())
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
        return f"baking {self._bake.estimate_text()}"

    def job_cancelled(self):
        self._bake.discard()
        self.report({"WARNING"}, "Bake cancelled; the stored transfer is unchanged")

    def job_finished(self, context, transfers):
        return self._finish(transfers)
