"""The panel's settings: each Scene its own values, the add-on preferences the defaults.

Both classes are static. A scene setting the artist never set follows the preferences, read
whenever the panel draws or the operator runs (get/set below), so changing a preference needs no
re-registration. Scripts calling the operator directly keep its documented defaults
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


def _raw(name, value):
    """An RNA value as a getter returns it: an enum item's index, other types as they are."""
    s = SETTINGS[name]
    return [str(v) for v in s.values].index(str(value)) if s.items else value


def _following(name):
    """A scene setting that holds the artist's value once set, else reads the preferences'."""
    def get(self):
        if name in self:
            return self[name]
        prefs = preferences()
        return _raw(name, getattr(prefs, name) if prefs is not None else SETTINGS[name].default)

    def set(self, value):  # RNA leaves clamping to a custom setter
        s = SETTINGS[name]
        self[name] = value if s.low is None else type(s.default)(min(max(value, s.low), s.high))

    return rna_property(name, get=get, set=set)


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
    __annotations__ = {name: _following(name) for name in SETTINGS}


classes = (BASISLIGHT_AP_preferences, BASISLIGHT_PG_settings)


def register():
    """After the classes are registered: every Scene gets its settings."""
    bpy.types.Scene.basis_lighting_settings = PointerProperty(type=BASISLIGHT_PG_settings)


def unregister():
    del bpy.types.Scene.basis_lighting_settings
