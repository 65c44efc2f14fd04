import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty

from ..addon.pipeline import HAAR_DEFAULT_TERMS
from ..operators.project_world import FACE_ITEMS, METHOD_ITEMS, RULE_ITEMS, WINDOW_ITEMS
from .status import preview_lines, status_lines, table_lines


class BASISLIGHT_PG_settings(bpy.types.PropertyGroup):
    method: EnumProperty(name="Method", items=METHOD_ITEMS, default="SH")
    terms: IntProperty(name="Terms", default=HAAR_DEFAULT_TERMS, min=1, max=6 * 256 * 256,
                       description="Haar terms k to keep")
    face_size: EnumProperty(name="Face Size", items=FACE_ITEMS, default="64")
    rule: EnumProperty(name="Rule", items=RULE_ITEMS, default="IRRADIANCE")
    auto: BoolProperty(name="Auto Size", default=False,
                       description="Pick the smallest model of the method that meets the tolerance")
    tolerance: FloatProperty(name="Tolerance", default=0.01, min=1e-4, max=1.0,
                             description="Largest relative RMS irradiance error allowed (0.01 = 1 %)")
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
        layout.prop(settings, "method")
        automatic = settings.method == "AUTO" or settings.auto
        if settings.method == "AUTO":
            names = ("tolerance", "face_size", "rule")
        elif settings.method == "SH":
            names = ("auto", "tolerance") if automatic else ("auto", "bands", "window")
        else:
            names = ("auto", "tolerance", "face_size", "rule") if automatic else ("auto", "terms", "face_size", "rule")
        for name in names:
            layout.prop(settings, name)
        op = layout.operator("basis_lighting.project_world", icon="WORLD")
        for name in ("method",) + names:
            setattr(op, name, getattr(settings, name))
        row = layout.row(align=True)
        row.operator("basis_lighting.add_preview", icon="MATERIAL")
        row.operator("basis_lighting.remove_preview", text="", icon="X")
        layout.operator("basis_lighting.toggle_preview", icon="ARROW_LEFTRIGHT")
        box = layout.box()
        for line in status_lines(context.scene.world):
            box.label(text=line)
        for line in preview_lines(context.scene):
            box.label(text=line, icon="ERROR")
        layout.operator("basis_lighting.error_table", icon="SORTSIZE")
        table = table_lines(context.scene.world)
        if table:
            col = layout.box().column(align=True)
            for line in table:
                col.label(text=line)


classes = (BASISLIGHT_PG_settings, BASISLIGHT_PT_world)


def register_properties():
    bpy.types.Scene.basis_lighting_settings = bpy.props.PointerProperty(type=BASISLIGHT_PG_settings)


def unregister_properties():
    del bpy.types.Scene.basis_lighting_settings
