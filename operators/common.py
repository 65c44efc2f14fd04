"""What several operators share: their polls, the errors they report, the preview objects, and
the modal loop of a background job."""
from ..addon.blender import nodes, properties
from ..addon.blender import world as world_io
from ..addon.core.image import pixels
from ..addon.core.record import storage

# Failures a user can fix, reported as their message (anything else is a bug, reported in full).
ERRORS = (world_io.WorldError, pixels.ImageError, ValueError)


def world_poll(cls, context):
    """poll() of the operators that act on the scene's World."""
    if context.scene is None or context.scene.world is None:
        cls.poll_message_set("The scene has no World")
        return False
    return True


def stored_poll(cls, context):
    """poll() of operators that need usable stored coefficients on the scene's World."""
    world = context.scene.world if context.scene else None
    try:
        storage.validate(properties.read(world))
    except storage.StorageError:
        cls.poll_message_set("Project the world first: no usable coefficients are stored")
        return False
    return True


def model_group(op, world):
    """The node group of the world's stored model, or None after `op` reported that nothing usable is stored."""
    try:
        return nodes.ensure_model_group(world)
    except storage.StorageError as err:
        op.report({"ERROR"}, f"World '{getattr(world, 'name', '')}': {err}; run Project World Lighting first")
        return None


def meshes_of(objects):
    """The mesh objects among `objects`, and those the collection instances among them place."""
    found = {}
    for obj in objects:
        if obj.type == "MESH":
            found[obj.name] = obj
        elif obj.instance_type == "COLLECTION" and obj.instance_collection is not None:
            found.update((o.name, o) for o in obj.instance_collection.all_objects if o.type == "MESH")
    return list(found.values())


def preview_objects(scene):
    """The scene's meshes, its collection instances' included, that Add Preview gave the preview
    material (their own ones are saved)."""
    return [o for o in meshes_of(scene.objects) if storage.MATERIALS_KEY in o]


def preview_poll(cls, context):
    """poll() of the operators that act on the preview objects."""
    if context.scene is None or not preview_objects(context.scene):
        cls.poll_message_set("No object in this scene has a Basis Lighting preview")
        return False
    return True


def show_preview(obj, mat):
    """Puts the preview material in every slot of the object, making one when it has none
    (restore() takes that slot away again); under the Materials shading, each slot's own
    material's twin instead, the preview material where it has none or the preview cannot
    read it: {material name: why} of those."""
    if not obj.data.materials:
        obj.data.materials.append(None)
    saved = obj.get(storage.MATERIALS_KEY) or {}
    own_materials = nodes.preview.shading_of(mat) == "MATERIALS"
    group = nodes.preview.group_node(mat).node_tree if own_materials else None
    unread = {}
    for i, slot in enumerate(obj.material_slots):
        own = saved.get(str(i)) if own_materials else None
        made = nodes.materials.twin(own, group) if own is not None else None
        if own is not None and made is None:
            unread[own.name] = nodes.materials.unreadable(own)
        slot.material = made or mat
    return unread


def showing_basis(obj):
    """Whether the object shows the basis lighting (the preview material or twins), not its own."""
    return any(nodes.preview.world_of(slot.material) for slot in obj.material_slots)


def restore(obj):
    """Gives a preview object its own materials back (the saved record stays)."""
    saved = obj[storage.MATERIALS_KEY]
    for i, slot in enumerate(obj.material_slots):
        slot.material = saved.get(str(i))
    # The slot add_preview had to create, counted on the mesh: popping its material leaves the
    # object's empty slot listed, so a count of material_slots never falls.
    for _ in range(len(obj.data.materials) - saved["count"]):
        obj.data.materials.pop()


STEP_SECONDS = 0.25  # work per timer tick of a job that must stay on Blender's thread


class BackgroundJob:
    """Mixin of an operator that runs a progress.Job (or Steps) from the UI: a timer polls it, the progress
    bar and the status bar show it, Esc cancels it. Subclasses give `job_text()` (what the status
    bar says it does), `job_cancelled()` and `job_finished(context, result)`."""

    _jobs = []  # the jobs running, one per operator class at a time, so results cannot cross

    @classmethod
    def job_running(cls):
        return any(isinstance(op, cls) for op in cls._jobs)

    def start_job(self, context, job):
        self._job = job
        BackgroundJob._jobs.append(self)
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
            self.job_cancelled()
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}  # the UI stays live while the job runs
        if hasattr(job, "advance"):  # a progress.Steps: its work runs here, a slice per tick
            job.advance(STEP_SECONDS)
        if not job.done:
            context.window_manager.progress_update(int(100 * job.fraction))
            self._show(context)
            return {"RUNNING_MODAL"}
        self._end(context)
        if job.error is not None:
            self.report({"ERROR"}, str(job.error) if isinstance(job.error, ERRORS + (OSError,)) else repr(job.error))
            return {"CANCELLED"}
        return self.job_finished(context, job.result)

    def _show(self, context):
        if context.workspace is not None:
            context.workspace.status_text_set(f"Basis Lighting: {self.job_text()}, {100 * self._job.fraction:.0f} % "
                                              "(Esc to cancel)")

    def _end(self, context):
        BackgroundJob._jobs.remove(self)
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)
