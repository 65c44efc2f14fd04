"""The World properties' Basis Lighting panel: the stored model's status on top, then collapsible
sub-panels in the order an artist works (Model, Preview, Shadows, Pictures, Error Table, Export)."""
import bpy

from ..addon.blender import auto_update, nodes, properties
from ..addon.blender.settings import again
from ..addon.core.model.settings import SETTINGS
from .settings import own, preferences, value
from .status import picture_lines, picture_thumbnails, preview_lines, shadow_lines, status_lines, table_lines


class WorldPanel:
    bl_space_type, bl_region_type, bl_context = "PROPERTIES", "WINDOW", "world"

    @classmethod
    def poll(cls, context):
        return context.scene is not None


class SubPanel(WorldPanel):
    bl_parent_id = "BASISLIGHT_PT_world"


class BASISLIGHT_PT_world(WorldPanel, bpy.types.Panel):
    bl_label = "Basis Lighting"

    def draw(self, context):
        world = context.scene.world
        col = self.layout.box().column(align=True)
        lines = status_lines(world)
        for line in lines:
            col.label(text=line)
        if world is None:
            return
        row = self.layout.row(align=True)
        row.prop(world, auto_update.PROPERTY)
        group = properties.read(world)
        if group is not None and any(line.startswith("Stale:") for line in lines):  # digested once per draw
            op = row.operator("basis_lighting.project_world", text="Update", icon="FILE_REFRESH")
            for name, v in again(group).items():
                setattr(op, name, v)


def _shown(settings):
    """The settings that matter for the chosen method and sizing."""
    method, auto = value(settings, "method"), value(settings, "auto")
    if method == "AUTO":
        shown = ("tolerance", "face_size", "rule")
    elif method == "SH":
        shown = ("auto", "tolerance") if auto else ("auto", "bands", "window")
    else:
        shown = ("auto", "tolerance", "face_size", "rule") if auto else ("auto", "terms", "face_size", "rule")
    if not value(settings, "specular"):
        return shown + ("specular",)
    return shown + ("specular", "min_roughness") + (() if "tolerance" in shown else ("tolerance",))


def _setting(layout, settings, name):
    """A setting's row: the scene's own value, or the preferences' greyed out (it follows them),
    with the button that switches between the two."""
    row = layout.row(align=True)
    mine = own(settings, name)
    field = row.row(align=True)
    field.enabled = mine
    field.prop(settings if mine else preferences(), name)
    if preferences() is not None:
        op = row.operator("basis_lighting.scene_setting", text="", icon="UNLINKED" if mine else "LINKED")
        op.name, op.follow = name, mine


class BASISLIGHT_PT_model(SubPanel, bpy.types.Panel):
    bl_label = "Model"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split, layout.use_property_decorate = True, False
        settings = context.scene.basis_lighting_settings
        for name in ("method",) + _shown(settings):
            _setting(layout, settings, name)
        op = layout.operator("basis_lighting.project_world", icon="WORLD")
        for name in SETTINGS:
            setattr(op, name, value(settings, name))


class BASISLIGHT_PT_preview(SubPanel, bpy.types.Panel):
    bl_label = "Preview"

    def draw(self, context):
        layout = self.layout
        row = layout.row(align=True)
        row.operator("basis_lighting.add_preview", icon="MATERIAL")
        row.operator("basis_lighting.remove_preview", text="", icon="X")
        layout.operator("basis_lighting.toggle_preview", icon="ARROW_LEFTRIGHT")
        mat = nodes.preview.material(context.scene.world)
        if mat is not None:
            row = layout.row(align=True)
            for shading, label, _ in nodes.preview.SHADINGS:
                row.operator("basis_lighting.preview_shading", text=label,
                             depress=nodes.preview.shading_of(mat) == shading).shading = shading
            group = nodes.preview.group_node(mat)
            if group is not None and "Roughness" in group.inputs:
                layout.prop(group.inputs["Roughness"], "default_value", text="Roughness")
        for line in preview_lines(context.scene):
            layout.label(text=line, icon="ERROR")


class BASISLIGHT_PT_shadows(SubPanel, bpy.types.Panel):
    bl_label = "Shadows"

    def draw(self, context):
        layout = self.layout
        row = layout.row(align=True)
        row.operator("basis_lighting.bake_transfer", icon="LIGHT_SUN")
        row.operator("basis_lighting.bake_transfer", text="Auto", icon="AUTO").basis = "AUTO"
        layout.operator("basis_lighting.remove_shadows", icon="X")
        col = layout.column(align=True)
        col.label(text="Baked meshes show the scene's shadows in Diffuse: soft with SH,")
        col.label(text="sharp with Haar. Specular stays unshadowed.")
        for line, stale in shadow_lines(context.scene):
            layout.label(text=line, icon="ERROR" if stale else "CHECKMARK")


class BASISLIGHT_PT_pictures(SubPanel, bpy.types.Panel):
    bl_label = "Pictures"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        layout.operator("basis_lighting.make_pictures", icon="IMAGE_DATA")
        for line in picture_lines(context.scene.world):
            layout.label(text=line, icon="INFO")
        thumbnails = picture_thumbnails(context.scene.world)
        if thumbnails:
            grid = layout.grid_flow(columns=len(thumbnails), align=True)
            for name, icon in thumbnails:
                col = grid.column()
                col.template_icon(icon_value=icon, scale=4.0)
                col.label(text=name)


class BASISLIGHT_PT_error_table(SubPanel, bpy.types.Panel):
    bl_label = "Error Table"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        op = layout.operator("basis_lighting.error_table", icon="SORTSIZE")
        op.face_size = value(context.scene.basis_lighting_settings, "face_size")
        table = table_lines(context.scene.world)
        if table:
            col = layout.box().column(align=True)
            for line in table:
                col.label(text=line)


class BASISLIGHT_PT_export(SubPanel, bpy.types.Panel):
    bl_label = "Export"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        self.layout.operator("basis_lighting.export", text="Export...", icon="EXPORT")


classes = (BASISLIGHT_PT_world, BASISLIGHT_PT_model, BASISLIGHT_PT_preview, BASISLIGHT_PT_shadows, BASISLIGHT_PT_pictures,
           BASISLIGHT_PT_error_table, BASISLIGHT_PT_export)
