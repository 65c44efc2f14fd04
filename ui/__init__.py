"""Panels, their settings and the add-on preferences."""
from .panel import classes
from .settings import register, unregister

__all__ = ["classes", "register", "unregister"]
