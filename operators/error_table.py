"""Compute Error Table: every SH band count and Haar term count measured on this world."""
import json

import bpy

from ..addon.blender import world as world_io
from ..addon.blender.settings import rna_property, to_core
from ..addon.core.model import choose
from ..addon.core.record.storage import TABLE_KEY
from .common import ERRORS, world_poll


class BASISLIGHT_OT_error_table(bpy.types.Operator):
    """Measure the irradiance error of every SH band count and Haar term count for this world"""

    bl_idname = "basis_lighting.error_table"
    bl_label = "Compute Error Table"
    bl_options = {"REGISTER", "UNDO"}

    face_size: rna_property("face_size")

    poll = classmethod(world_poll)

    def execute(self, context):
        world = context.scene.world
        try:
            light = world_io.read_world(world)
            choice = choose.choose(light.pixels, light.layout, "AUTO", tolerance=0.0,
                                   image_from_world=light.image_from_world, name=light.image_name,
                                   face_size=to_core("face_size", self.face_size))
        except ERRORS as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        rows = [{"method": c.method, "size": c.size, "window": c.window, "cost": c.cost,
                 "rel_rms": c.errors["rel_rms"], "min_rel": c.errors["min_rel"]} for c in choice.candidates]
        world[TABLE_KEY] = json.dumps(rows)
        self.report({"INFO"}, f"Error table: {len(rows)} models of '{light.image_name}' measured "
                              f"in {choice.result.timings['total_s']:.1f} s")
        return {"FINISHED"}
