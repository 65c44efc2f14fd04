"""What several operators share: their polls, the errors they report, and the preview objects."""
from ..addon.blender import properties
from ..addon.blender import world as world_io
from ..addon.core.image import pixels
from ..addon.core.record import storage

# Failures a user can fix, reported as their message (anything else is a bug, reported in full).
ERRORS = (world_io.WorldError, pixels.ImageError, ValueError)


def world_poll(cls, context):
    """poll() of the operators that act on the scene's World."""
    if context.scene is None or context.scene.world is None:
        cls.poll_message_set("The scene has no World")
        return False
    return True


def stored_poll(cls, context):
    """poll() of operators that need usable stored coefficients on the scene's World."""
    world = context.scene.world if context.scene else None
    try:
        storage.validate(properties.read(world))
    except storage.StorageError:
        cls.poll_message_set("Project the world first: no usable coefficients are stored")
        return False
    return True


def preview_objects(scene):
    """The scene's objects that Add Preview gave the preview material (their own ones are saved)."""
    return [o for o in scene.objects if storage.MATERIALS_KEY in o]


def preview_poll(cls, context):
    """poll() of the operators that act on the preview objects."""
    if context.scene is None or not preview_objects(context.scene):
        cls.poll_message_set("No object in this scene has a Basis Lighting preview")
        return False
    return True


def restore(obj):
    """Gives a preview object its own materials back (the saved record stays)."""
    saved = obj[storage.MATERIALS_KEY]
    for i, slot in enumerate(obj.material_slots):
        slot.material = saved.get(str(i))
    while len(obj.material_slots) > saved["count"]:  # the slot add_preview had to create
        obj.data.materials.pop()
