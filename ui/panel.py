import bpy
from bpy.props import EnumProperty, IntProperty

from ..operators.project_world import WINDOW_ITEMS
from .status import status_lines


class BASISLIGHT_PG_settings(bpy.types.PropertyGroup):
    bands: IntProperty(name="Bands", default=3, min=1, max=64,
                       description="SH bands n (n*n coefficients; 3 = the classic 9)")
    window: EnumProperty(name="Window", items=WINDOW_ITEMS, default="NONE")


class BASISLIGHT_PT_world(bpy.types.Panel):
    bl_label = "Basis Lighting"
    bl_space_type, bl_region_type, bl_context = "PROPERTIES", "WINDOW", "world"

    @classmethod
    def poll(cls, context):
        return context.scene is not None

    def draw(self, context):
        layout = self.layout
        settings = context.scene.basis_lighting_settings
        layout.prop(settings, "bands")
        layout.prop(settings, "window")
        op = layout.operator("basis_lighting.project_world", icon="WORLD")
        op.method, op.bands, op.window = "SH", settings.bands, settings.window
        layout.operator("basis_lighting.add_preview", icon="MATERIAL")
        box = layout.box()
        for line in status_lines(context.scene.world):
            box.label(text=line)


classes = (BASISLIGHT_PG_settings, BASISLIGHT_PT_world)


def register_properties():
    bpy.types.Scene.basis_lighting_settings = bpy.props.PointerProperty(type=BASISLIGHT_PG_settings)


def unregister_properties():
    del bpy.types.Scene.basis_lighting_settings
