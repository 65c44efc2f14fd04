"""The core's projection settings (core.model.settings) as Blender properties, so the operator,
the scene settings and the preferences declare each one exactly as the batch does."""
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty

from ..core.model.settings import SETTINGS
from ..core.record import storage

__all__ = ["rna_property", "to_core", "again"]


def _enum_items(s):
    """EnumProperty items of a choice: identifiers are strings, so numbers become their text."""
    return [(str(value), label, description) for value, label, description in s.items]


def rna_property(name, **extra):
    """The bpy property of setting `name`: label, default, limits or items and description."""
    s = SETTINGS[name]
    kw = {"name": s.label, "description": s.description, **extra}
    if s.items:
        return EnumProperty(items=_enum_items(s), default=str(s.default), **kw)
    if isinstance(s.default, bool):
        return BoolProperty(default=s.default, **kw)
    make = IntProperty if isinstance(s.default, int) else FloatProperty
    return make(default=s.default, min=s.low, max=s.high, **kw)


def to_core(name, value):
    """An RNA value of setting `name` as the core takes it (a face size enum back to its number)."""
    s = SETTINGS[name]
    return type(s.default)(value) if s.items else value


def again(group):
    """The operator's keywords (RNA values) that make a stored model again from the world as it is."""
    return {name: str(v) if SETTINGS[name].items else v for name, v in storage.params_of(group).items()}
