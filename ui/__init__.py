"""Panels, their settings and the add-on preferences."""
from . import panel, settings

classes = settings.classes + panel.classes  # registered first; then register() adds the Scene's pointer
register, unregister = settings.register, settings.unregister

__all__ = ["classes", "register", "unregister"]
