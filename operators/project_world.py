import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty

from ..addon import nodes, pipeline, pixels, progress, world as world_io

METHOD_ITEMS = [
    ("SH", "Spherical Harmonics", "Real SH of any band count: smooth, rotates exactly"),
    ("HAAR", "Haar Wavelets", "The k most important Haar terms of a cube map: local detail"),
    ("AUTO", "Auto", "The cheapest SH or Haar model that meets the tolerance"),
]
WINDOW_ITEMS = [
    ("NONE", "None", "Plain truncation: the most accurate, but rings (goes negative) near suns"),
    ("HANN", "Hann", "Hann window over the band count: smooth, loses detail"),
    ("LANCZOS", "Lanczos", "Lanczos (sinc) window over the band count"),
    ("AUTO", "Auto", "The weakest window that keeps irradiance non-negative everywhere"),
]
RULE_ITEMS = [
    ("IRRADIANCE", "Irradiance", "Rank terms by their share of diffuse irradiance (survives suns)"),
    ("AREA", "Area", "Rank by magnitude times support area (Ng et al. 2003)"),
    ("MAGNITUDE", "Magnitude", "Rank by magnitude: keeps a sun's fine details, drops the mean"),
]
FACE_ITEMS = [(str(n), str(n), f"6 x {n} x {n} cube map") for n in (16, 32, 64, 128, 256)]


def world_poll(cls, context):
    """poll() of the operators that act on the scene's World."""
    if context.scene is None or context.scene.world is None:
        cls.poll_message_set("The scene has no World")
        return False
    return True


def summary(group):
    errors = (f"irradiance error {100 * group['error_rel_rms']:.2f} % RMS, max {100 * group['error_max_rel']:.1f} %, "
              f"lowest {100 * group['error_min_rel']:.1f} %")
    if group["method"] == "HAAR":
        model = f"Haar {len(group['haar_index'])} terms on a 6x{group['face_size']}x{group['face_size']} cube"
    else:
        model = f"SH {group['bands']} bands ({group['bands'] ** 2} coefficients)"
    return f"{model} in {group['project_time_s']:.2f} s; {errors}"


class BASISLIGHT_OT_project_world(bpy.types.Operator):
    """Project the world's HDRI onto a basis and store the coefficients on the World"""

    bl_idname = "basis_lighting.project_world"
    bl_label = "Project World Lighting"
    bl_options = {"REGISTER", "UNDO"}

    method: EnumProperty(name="Method", items=METHOD_ITEMS, default="SH")
    bands: IntProperty(name="Bands", description="SH bands n (n*n coefficients; 3 = the classic 9)",
                       default=3, min=1, max=64)
    window: EnumProperty(name="Window", items=WINDOW_ITEMS, default="NONE")
    terms: IntProperty(name="Terms", description="Haar terms k to keep", default=pipeline.HAAR_DEFAULT_TERMS,
                       min=1, max=6 * 256 * 256)
    face_size: EnumProperty(name="Face Size", items=FACE_ITEMS, default="64")
    rule: EnumProperty(name="Rule", items=RULE_ITEMS, default="IRRADIANCE")
    auto: BoolProperty(name="Auto Size", default=False,
                       description="Pick the smallest model of the method that meets the tolerance")
    tolerance: FloatProperty(name="Tolerance", default=0.01, min=1e-4, max=1.0,
                             description="Largest relative RMS irradiance error allowed (0.01 = 1 %); "
                                         "negative irradiance is never allowed")

    @classmethod
    def poll(cls, context):
        if _running:
            cls.poll_message_set("A projection is running; Esc cancels it")
            return False
        return world_poll(cls, context)

    def _params(self):
        return {k: getattr(self, k) for k in pipeline.DEFAULTS}

    def _finish(self, world, light, outcome):
        """Stores a finished projection on the world and reports it."""
        result, group, choice = outcome
        if choice is not None:
            c = choice.chosen
            verdict = "meets" if choice.met else "nothing met; most accurate found:"
            self.report({"INFO"} if choice.met else {"WARNING"},
                        f"Auto ({100 * self.tolerance:g} % tolerance, {len(choice.candidates)} candidates): {verdict} "
                        f"{c.method} {c.size} {'bands' if c.method == 'SH' else 'terms'}, "
                        f"{100 * c.errors['rel_rms']:.2f} % RMS")
        group["mapping_rotation"] = [float(a) for a in light.mapping_euler]  # drives live rotation
        tree, rebuilt = nodes.store(world, group)
        for note in light.notes + result.notes:
            self.report({"WARNING"}, note)
        action = "built" if rebuilt else "kept"
        self.report({"INFO"}, summary(group) + f"; node group '{tree.name}' {action} ({len(tree.nodes)} nodes)")
        return {"FINISHED"}

    def execute(self, context):
        world = context.scene.world
        try:
            light = world_io.read_world(world)
            outcome = pipeline.project_model(self._params(), light.pixels, light.layout, light.strength,
                                             light.image_from_world, light.image_name)
        except ERRORS as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        return self._finish(world, light, outcome)

    def invoke(self, context, event):
        """From the UI: project in a background job with progress; Esc cancels."""
        if context.window is None:
            return self.execute(context)
        self._world = context.scene.world
        try:
            self._light = world_io.read_world(self._world)
        except ERRORS as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        self._job = start_job(self._light, self._params())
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
        return self._finish(self._world, self._light, job.result)

    def _show(self, context):
        if context.workspace is not None:
            context.workspace.status_text_set(f"Basis Lighting: projecting {self._light.image_name}, "
                                              f"{100 * self._job.fraction:.0f} % (Esc to cancel)")

    def _end(self, context):
        _running.remove(self._job)
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)


ERRORS = (world_io.WorldError, pixels.ImageError, ValueError)
_running = []  # the job a modal projection polls: one at a time, so results cannot cross


def start_job(light, params):
    """The projection of a read world as a background progress.Job; its result is
    (result, group, choice) as pipeline.project_model returns it."""
    return progress.Job(lambda report: pipeline.project_model(params, light.pixels, light.layout, light.strength,
                                                              light.image_from_world, light.image_name, report))
