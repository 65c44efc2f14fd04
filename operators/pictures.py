import time

import bpy
from bpy.props import IntProperty

from ..addon import maps, pictures, pixels, properties, storage, world as world_io


def stored_poll(cls, context):
    """poll() of operators that need usable stored coefficients on the scene's World."""
    world = context.scene.world if context.scene else None
    try:
        storage.validate(properties.read(world))
    except storage.StorageError:
        cls.poll_message_set("Project the world first: no usable coefficients are stored")
        return False
    return True


class BASISLIGHT_OT_make_pictures(bpy.types.Operator):
    """Make images of what the basis sees: the reconstructed environment, its irradiance and the
    error against the true irradiance (open them in the Image Editor)"""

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
        images = pictures.update(world, group, made)
        self.report({"INFO"}, f"Pictures {', '.join(i.name for i in images.values())} in {time.perf_counter() - t0:.2f} s")
        return {"FINISHED"}
