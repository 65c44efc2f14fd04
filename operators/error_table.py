import json

import bpy

from ..addon import model_choice, pixels, world as world_io
from .project_world import world_poll

TABLE_KEY = "basis_lighting_table"  # derived: a JSON list of candidates, rebuilt on demand


class BASISLIGHT_OT_error_table(bpy.types.Operator):
    """Measure the irradiance error of every SH band count and Haar term count for this world"""

    bl_idname = "basis_lighting.error_table"
    bl_label = "Compute Error Table"
    bl_options = {"REGISTER", "UNDO"}

    poll = classmethod(world_poll)

    def execute(self, context):
        world = context.scene.world
        settings = getattr(context.scene, "basis_lighting_settings", None)
        try:
            light = world_io.read_world(world)
            choice = model_choice.choose(light.pixels, light.layout, "AUTO", tolerance=0.0,
                                         image_from_world=light.image_from_world, name=light.image_name,
                                         face_size=int(settings.face_size) if settings else 64)
        except (world_io.WorldError, pixels.ImageError, ValueError) as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        rows = [{"method": c.method, "size": c.size, "window": c.window, "cost": c.cost,
                 "rel_rms": c.errors["rel_rms"], "min_rel": c.errors["min_rel"]} for c in choice.candidates]
        world[TABLE_KEY] = json.dumps(rows)
        self.report({"INFO"}, f"Error table: {len(rows)} models of '{light.image_name}' measured "
                              f"in {choice.result.timings['total_s']:.1f} s")
        return {"FINISHED"}
