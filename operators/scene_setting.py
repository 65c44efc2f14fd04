"""Own Value / Follow Preferences: a scene setting switches between its own value and the
preferences' default."""
import bpy
from bpy.props import BoolProperty, EnumProperty

from ..addon.core.model.settings import SETTINGS
from ..ui import settings as scene_settings


class BASISLIGHT_OT_scene_setting(bpy.types.Operator):
    """Give this scene its own value of the setting, or let it follow the preferences again"""

    bl_idname = "basis_lighting.scene_setting"
    bl_label = "Scene Setting"
    bl_options = {"REGISTER", "UNDO", "INTERNAL"}

    name: EnumProperty(name="Setting", items=[(s.name, s.label, "") for s in SETTINGS.values()])
    follow: BoolProperty(name="Follow Preferences", description="Drop the scene's value and use the preferences'")

    @classmethod
    def poll(cls, context):
        if context.scene is None or scene_settings.preferences() is None:
            cls.poll_message_set("The preferences are not loaded (the extension was registered by a script)")
            return False
        return True

    @classmethod
    def description(cls, context, properties):
        return ("Follow the preferences' default again" if properties.follow
                else "Give this scene its own value, starting from the preferences' default")

    def execute(self, context):
        settings = context.scene.basis_lighting_settings
        if self.follow:
            settings.property_unset(self.name)
        else:
            setattr(settings, self.name, getattr(scene_settings.preferences(), self.name))
        return {"FINISHED"}
