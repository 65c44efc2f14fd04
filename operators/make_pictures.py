"""Make Pictures: the reconstructed environment, its irradiance and its error, as images."""
import time

import bpy
from bpy.props import IntProperty

from ..addon.blender import pictures, properties
from ..addon.blender import world as world_io
from ..addon.core.image import pixels, viewable
from ..addon.core.record import maps
from .common import stored_poll


class BASISLIGHT_OT_make_pictures(bpy.types.Operator):
    """Make images of what the basis sees: the reconstructed environment, its irradiance and the
    error against the true irradiance (open them in the Image Editor), and each as the scene's view
    transform shows it (the error in blue - white - red, its range in the name)"""

    bl_idname = "basis_lighting.make_pictures"
    bl_label = "Make Pictures"
    bl_options = {"REGISTER", "UNDO"}

    height: IntProperty(name="Height", default=128, min=8, max=1024, description="Image height (width is twice)")

    poll = classmethod(stored_poll)

    def execute(self, context):
        t0 = time.perf_counter()
        world = context.scene.world
        group = properties.read(world)
        try:
            light = world_io.read_world(world)
            made = maps.pictures(group, light.pixels, light.layout, self.height, light.image_from_world, light.strength)
        except (world_io.WorldError, pixels.ImageError) as err:  # no source: no error map
            self.report({"WARNING"}, f"No error map: {err}")
            made = {"radiance": maps.radiance(group, self.height), "irradiance": maps.irradiance_map(group, self.height)}
        try:
            images, _ = pictures.update(world, group, made, context.scene)
        except viewable.ViewError as err:
            self.report({"ERROR"}, f"Pictures not made: {err}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Pictures {', '.join(i.name for i in images.values())} in {time.perf_counter() - t0:.2f} s")
        return {"FINISHED"}
