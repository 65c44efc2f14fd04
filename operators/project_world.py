import bpy
from bpy.props import EnumProperty, IntProperty

from ..addon import nodes, pipeline, pixels, properties, storage, world as world_io

WINDOW_ITEMS = [
    ("NONE", "None", "Plain truncation: the most accurate, but rings (goes negative) near suns"),
    ("HANN", "Hann", "Hann window over the band count: smooth, loses detail"),
    ("LANCZOS", "Lanczos", "Lanczos (sinc) window over the band count"),
    ("AUTO", "Auto", "The weakest window that keeps irradiance non-negative everywhere"),
]


def summary(group, seconds):
    return (f"SH {group['bands']} bands ({group['bands'] ** 2} coefficients) in {seconds:.2f} s; "
            f"irradiance error {100 * group['error_rel_rms']:.2f} % RMS, "
            f"max {100 * group['error_max_rel']:.1f} %, lowest {100 * group['error_min_rel']:.1f} %")


class BASISLIGHT_OT_project_world(bpy.types.Operator):
    """Project the world's HDRI onto a basis and store the coefficients on the World"""

    bl_idname = "basis_lighting.project_world"
    bl_label = "Project World Lighting"
    bl_options = {"REGISTER", "UNDO"}

    method: EnumProperty(name="Method", items=[("SH", "Spherical Harmonics", "Real SH of any band count")],
                         default="SH")
    bands: IntProperty(name="Bands", description="SH bands n (n*n coefficients; 3 = the classic 9)",
                       default=3, min=1, max=64)
    window: EnumProperty(name="Window", items=WINDOW_ITEMS, default="NONE")

    @classmethod
    def poll(cls, context):
        if context.scene is None or context.scene.world is None:
            cls.poll_message_set("The scene has no World")
            return False
        return True

    def execute(self, context):
        world = context.scene.world
        try:
            light = world_io.read_world(world)
            result = pipeline.project_sh(light.pixels, light.layout, self.bands, self.window,
                                         light.strength, light.image_from_world, light.image_name)
        except (world_io.WorldError, pixels.ImageError, ValueError) as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        group = storage.sh_group(result, source=light.image_name)
        tree, rebuilt = nodes.ensure_sh_group(world, self.bands)
        properties.write(world, group)
        nodes.revalidate(tree)
        for note in light.notes + result.notes:
            self.report({"WARNING"}, note)
        action = "built" if rebuilt else "kept"
        self.report({"INFO"}, summary(group, result.timings["total_s"])
                    + f"; node group '{tree.name}' {action} ({len(tree.nodes)} nodes)")
        return {"FINISHED"}
