"""Project World Lighting: the world's lighting onto a basis, stored on the World."""
import bpy

from ..addon.blender import projecting
from ..addon.blender import world as world_io
from ..addon.blender.settings import rna_property, to_core
from ..addon.core.image.pixels import Minor
from ..addon.core.model.settings import SETTINGS
from ..addon.core.record import storage
from .common import ERRORS, BackgroundJob, world_poll


class BASISLIGHT_OT_project_world(BackgroundJob, bpy.types.Operator):
    """Project the world's lighting onto a basis and store the coefficients on the World"""

    bl_idname = "basis_lighting.project_world"
    bl_label = "Project World Lighting"
    bl_options = {"REGISTER", "UNDO"}

    method: rna_property("method")
    bands: rna_property("bands")
    window: rna_property("window")
    terms: rna_property("terms")
    face_size: rna_property("face_size")
    rule: rna_property("rule")
    auto: rna_property("auto")
    tolerance: rna_property("tolerance")
    specular: rna_property("specular")
    min_roughness: rna_property("min_roughness")

    @classmethod
    def poll(cls, context):
        if cls.job_running():
            cls.poll_message_set("A projection is running; Esc cancels it")
            return False
        return world_poll(cls, context)

    def _params(self):
        return {name: to_core(name, getattr(self, name)) for name in SETTINGS}

    def _finish(self, world, reading, outcome):
        """Stores a finished projection on the world and reports it."""
        result, choice = outcome
        light = reading.light
        if choice is not None:
            c = choice.chosen
            verdict = "meets" if choice.met else "nothing met; most accurate found:"
            self.report({"INFO"} if choice.met else {"WARNING"},
                        f"Auto ({100 * self.tolerance:g} % tolerance, {len(choice.candidates)} candidates): {verdict} "
                        f"{c.method} {c.size} {'bands' if c.method == 'SH' else 'terms'}, "
                        f"{100 * c.errors['rel_rms']:.2f} % RMS")
        group, tree, rebuilt = projecting.store(world, reading, outcome)
        for note in light.notes + result.notes:
            self.report({"INFO"} if isinstance(note, Minor) else {"WARNING"}, note)
        if light.render_s:
            self.report({"INFO"}, f"The world's node tree was rendered by Cycles in {light.render_s:.1f} s")
        action = "built" if rebuilt else "kept"
        self.report({"INFO"}, storage.summary(group) + f"; node group '{tree.name}' {action} ({len(tree.nodes)} nodes)")
        return {"FINISHED"}

    def _refused(self, world):
        """Reports why the world's model could not be kept, if so (a linked World)."""
        why = world_io.not_saved(world)
        if why:
            self.report({"ERROR"}, why)
        return why is not None

    def execute(self, context):
        world = context.scene.world
        if self._refused(world):
            return {"CANCELLED"}
        try:
            reading = projecting.read(world)
            outcome = projecting.run(reading, self._params())
        except ERRORS as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        return self._finish(world, reading, outcome)

    def invoke(self, context, event):
        """From the UI: project in a background job with progress; Esc cancels."""
        if context.window is None:
            return self.execute(context)
        self._world = context.scene.world
        if self._refused(self._world):
            return {"CANCELLED"}
        try:
            self._reading = projecting.read(self._world, background=True)
        except ERRORS as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        return self.start_job(context, projecting.start(self._reading, self._params()))

    def job_text(self):
        return f"projecting {self._reading.light.image_name}"

    def job_cancelled(self):
        self.report({"WARNING"}, "Projection cancelled; the stored coefficients are unchanged")

    def job_finished(self, context, outcome):
        try:
            self._world.name
        except ReferenceError:
            self.report({"ERROR"}, "The World was removed while it was being projected")
            return {"CANCELLED"}
        return self._finish(self._world, self._reading, outcome)
