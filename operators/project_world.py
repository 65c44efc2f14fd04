"""Project World Lighting: the world's lighting onto a basis, stored on the World."""
import bpy

from ..addon.blender import projecting
from ..addon.blender.settings import rna_property, to_core
from ..addon.core.image.pixels import Minor
from ..addon.core.model.settings import SETTINGS
from ..addon.core.record import storage
from .common import ERRORS, world_poll


class BASISLIGHT_OT_project_world(bpy.types.Operator):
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
        if _running:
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

    def execute(self, context):
        world = context.scene.world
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
        try:
            self._reading = projecting.read(self._world, background=True)
        except ERRORS as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        self._job = projecting.start(self._reading, self._params())
        _running.append(self._job)
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.progress_begin(0, 100)
        wm.modal_handler_add(self)
        self._show(context)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        job = self._job
        if event.type == "ESC":
            job.cancel()
            job.wait()
            self._end(context)
            self.report({"WARNING"}, "Projection cancelled; the stored coefficients are unchanged")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}  # the UI stays live while the job runs
        if not job.done:
            context.window_manager.progress_update(int(100 * job.fraction))
            self._show(context)
            return {"RUNNING_MODAL"}
        self._end(context)
        if job.error is not None:
            self.report({"ERROR"}, str(job.error) if isinstance(job.error, ERRORS) else repr(job.error))
            return {"CANCELLED"}
        try:
            self._world.name
        except ReferenceError:
            self.report({"ERROR"}, "The World was removed while it was being projected")
            return {"CANCELLED"}
        return self._finish(self._world, self._reading, job.result)

    def _show(self, context):
        if context.workspace is not None:
            context.workspace.status_text_set(f"Basis Lighting: projecting {self._reading.light.image_name}, "
                                              f"{100 * self._job.fraction:.0f} % (Esc to cancel)")

    def _end(self, context):
        _running.remove(self._job)
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)


_running = []  # the job a modal projection polls: one at a time, so results cannot cross
