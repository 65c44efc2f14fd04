"""Panels and their settings."""
from .panel import classes, register_properties, unregister_properties

__all__ = ["classes", "register_properties", "unregister_properties"]
