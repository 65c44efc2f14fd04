"""Operators: one user action per module."""
from .add_preview import BASISLIGHT_OT_add_preview, BASISLIGHT_OT_remove_preview, BASISLIGHT_OT_toggle_preview
from .error_table import BASISLIGHT_OT_error_table
from .export import BASISLIGHT_OT_export
from .pictures import BASISLIGHT_OT_make_pictures
from .project_world import BASISLIGHT_OT_project_world

classes = (BASISLIGHT_OT_project_world, BASISLIGHT_OT_add_preview, BASISLIGHT_OT_remove_preview,
           BASISLIGHT_OT_toggle_preview, BASISLIGHT_OT_error_table, BASISLIGHT_OT_make_pictures,
           BASISLIGHT_OT_export)
