"""Operators: one user action per module."""
from .add_preview import BASISLIGHT_OT_add_preview
from .project_world import BASISLIGHT_OT_project_world

classes = (BASISLIGHT_OT_project_world, BASISLIGHT_OT_add_preview)
