"""Operators: one user action per module, thin (read the world, call the core, store, report)."""
from .add_preview import BASISLIGHT_OT_add_preview
from .bake_transfer import BASISLIGHT_OT_bake_transfer
from .error_table import BASISLIGHT_OT_error_table
from .export import BASISLIGHT_OT_export
from .make_pictures import BASISLIGHT_OT_make_pictures
from .preview_shading import BASISLIGHT_OT_preview_shading
from .project_world import BASISLIGHT_OT_project_world
from .remove_preview import BASISLIGHT_OT_remove_preview
from .remove_shadows import BASISLIGHT_OT_remove_shadows
from .scene_setting import BASISLIGHT_OT_scene_setting
from .toggle_preview import BASISLIGHT_OT_toggle_preview
from .update_world import BASISLIGHT_OT_update_world

classes = (BASISLIGHT_OT_project_world, BASISLIGHT_OT_add_preview, BASISLIGHT_OT_remove_preview,
           BASISLIGHT_OT_toggle_preview, BASISLIGHT_OT_error_table, BASISLIGHT_OT_make_pictures,
           BASISLIGHT_OT_export, BASISLIGHT_OT_scene_setting, BASISLIGHT_OT_preview_shading, BASISLIGHT_OT_update_world,
           BASISLIGHT_OT_bake_transfer, BASISLIGHT_OT_remove_shadows)
