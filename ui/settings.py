"""The panel's settings: the add-on preferences hold the defaults, each Scene its own values.

RNA fixes a property's default per class, so when a default changes in the preferences the
Scene settings class is registered again with the new defaults. A value the artist set is
stored in the Scene and kept; one never set follows the preferences. Scripts calling the
operator directly keep its documented defaults (pipeline.DEFAULTS).
"""
import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty

from ..addon.pipeline import DEFAULTS
from ..operators.project_world import FACE_ITEMS, METHOD_ITEMS, RULE_ITEMS, WINDOW_ITEMS

PACKAGE = __package__.rpartition(".")[0]  # the extension's module name: its preferences key
NAMES = ("method", "bands", "window", "terms", "face_size", "rule", "auto", "tolerance")


def _properties(values, update=None):
    d = dict(DEFAULTS, **values)
    kw = {"update": update} if update else {}
    return {
        "method": EnumProperty(name="Method", items=METHOD_ITEMS, default=d["method"], **kw),
        "bands": IntProperty(name="Bands", default=d["bands"], min=1, max=64, **kw,
                             description="SH bands n (n*n coefficients; 3 = the classic 9)"),
        "window": EnumProperty(name="Window", items=WINDOW_ITEMS, default=d["window"], **kw),
        "terms": IntProperty(name="Terms", default=d["terms"], min=1, max=6 * 256 * 256, **kw,
                             description="Haar terms k to keep"),
        "face_size": EnumProperty(name="Face Size", items=FACE_ITEMS, default=str(d["face_size"]), **kw),
        "rule": EnumProperty(name="Rule", items=RULE_ITEMS, default=d["rule"], **kw),
        "auto": BoolProperty(name="Auto Size", default=d["auto"], **kw,
                             description="Pick the smallest model of the method that meets the tolerance"),
        "tolerance": FloatProperty(name="Tolerance", default=d["tolerance"], min=1e-4, max=1.0, **kw,
                                   description="Largest relative RMS irradiance error allowed (0.01 = 1 %)"),
    }


def defaults():
    """The preferences' defaults, or the operator's when the extension was not enabled through
    Blender's preferences (convert.py registers it directly)."""
    addon = bpy.context.preferences.addons.get(PACKAGE)
    prefs = getattr(addon, "preferences", None)
    return {name: getattr(prefs, name) for name in NAMES} if prefs is not None else {}


def _changed(_prefs, _context):
    _register_scene_settings(defaults())


class BASISLIGHT_AP_preferences(bpy.types.AddonPreferences):
    bl_idname = PACKAGE
    __annotations__ = _properties({}, update=_changed)

    def draw(self, context):
        layout = self.layout
        layout.label(text="Defaults of the World panel's Basis Lighting settings")
        for name in NAMES:
            layout.prop(self, name)


_scene_class = None


def _register_scene_settings(values):
    global _scene_class
    _unregister_scene_settings()
    _scene_class = type("BASISLIGHT_PG_settings", (bpy.types.PropertyGroup,),
                        {"__annotations__": _properties(values)})
    bpy.utils.register_class(_scene_class)
    bpy.types.Scene.basis_lighting_settings = PointerProperty(type=_scene_class)


def _unregister_scene_settings():
    global _scene_class
    if _scene_class is not None:
        del bpy.types.Scene.basis_lighting_settings
        bpy.utils.unregister_class(_scene_class)
        _scene_class = None


def register():
    bpy.utils.register_class(BASISLIGHT_AP_preferences)
    _register_scene_settings(defaults())


def unregister():
    _unregister_scene_settings()
    bpy.utils.unregister_class(BASISLIGHT_AP_preferences)
