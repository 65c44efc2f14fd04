"""The panel's settings: each Scene its own values, the add-on preferences the defaults.

Both classes are static. A scene setting the artist never set (RNA's is_property_set) follows
the preferences: value() reads them whenever the panel draws or hands its values to an
operator, so changing a preference needs no re-registration. (Python get/set callbacks would
hide this behind the property itself, but a PropertyGroup holding them makes bpy 4.2 crash at
exit.) Scripts calling the operators directly keep their documented defaults
(core.model.settings).
"""
import bpy
from bpy.props import PointerProperty

from ..addon.blender.settings import rna_property
from ..addon.core.model.settings import SETTINGS

PACKAGE = __package__.rpartition(".")[0]  # the extension's module name: its preferences key


def preferences():
    """The add-on preferences, or None when the extension was not enabled through Blender's
    preferences (convert.py registers it directly)."""
    addon = bpy.context.preferences.addons.get(PACKAGE)
    return getattr(addon, "preferences", None)


def own(settings, name):
    """Whether the scene holds its own value of setting `name` (else it follows the preferences)."""
    return settings.is_property_set(name) or preferences() is None


def value(settings, name):
    """The value a scene's setting has now: its own, else the preferences'."""
    return getattr(settings if own(settings, name) else preferences(), name)


class BASISLIGHT_AP_preferences(bpy.types.AddonPreferences):
    bl_idname = PACKAGE
    __annotations__ = {name: rna_property(name) for name in SETTINGS}

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.label(text="Defaults of the World panel's Basis Lighting settings")
        for name in SETTINGS:
            layout.prop(self, name)


class BASISLIGHT_PG_settings(bpy.types.PropertyGroup):
    __annotations__ = {name: rna_property(name) for name in SETTINGS}


classes = (BASISLIGHT_AP_preferences, BASISLIGHT_PG_settings)


def register():
    """After the classes are registered: every Scene gets its settings."""
    bpy.types.Scene.basis_lighting_settings = PointerProperty(type=BASISLIGHT_PG_settings)


def unregister():
    del bpy.types.Scene.basis_lighting_settings
