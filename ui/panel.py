import bpy

from .status import picture_lines, picture_thumbnails, preview_lines, status_lines, table_lines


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
        row = layout.row(align=True)
        row.operator("basis_lighting.make_pictures", icon="IMAGE_DATA")
        row.operator("basis_lighting.export", text="Export...", icon="EXPORT")
        for line in picture_lines(context.scene.world):
            layout.label(text=line, icon="INFO")
        thumbnails = picture_thumbnails(context.scene.world)
        if thumbnails:
            grid = layout.grid_flow(columns=len(thumbnails), align=True)
            for name, icon in thumbnails:
                col = grid.column()
                col.template_icon(icon_value=icon, scale=4.0)
                col.label(text=name)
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


classes = (BASISLIGHT_PT_world,)
