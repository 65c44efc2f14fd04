"""What the World panel shows, as plain functions of the World (tests call them directly)."""
import json

from ..addon.blender import auto_update, nodes, pictures, properties
from ..addon.blender.transfer import bake
from ..addon.blender import world as world_io
from ..addon.core.image import viewable
from ..addon.core.model.metrics import NEGATIVE
from ..addon.core.record import maps, storage
from ..addon.core.record.storage import TABLE_KEY


def status_lines(world):
    """Lines describing the world's source and its stored model."""
    try:
        lines = [f"Source: {world_io.source(world)}"]
    except world_io.WorldError as err:
        return [str(err)]
    group = properties.read(world)
    unsaved = [world_io.not_saved(world)] if world_io.not_saved(world) else []
    try:
        storage.validate(group)
    except storage.StorageError as err:
        return lines + ["Not projected yet" if group is None else f"Stored coefficients unusable: {err}"] + unsaved
    glossy = storage.specular_text(group)
    return lines + [f"Model: {storage.describe(group)}", f"Irradiance error: {storage.accuracy(group)}"] + (
        [glossy[0].upper() + glossy[1:]] if glossy else []) + [_timing(group)] + stale_lines(world) + unsaved


def _timing(group):
    line = f"Projected in {group['project_time_s']:.2f} s"
    render = group.get(storage.RENDER_TIME)
    return line if render is None else line + f", after a {render:.2f} s Cycles render of the world"


def stale_lines(world):
    """What the panel says when the stored model no longer matches the world; [] when it does."""
    changed = auto_update.stale(world)
    if not changed:
        return []
    state = auto_update.state(world)
    if state == "updating":
        how = "Auto Update is projecting it again"
    elif state == "pending":
        how = "Auto Update projects it again when the edits pause"
    elif state is not None:
        how = f"Auto Update failed: {state}"
    elif world_io.not_saved(world):
        how = "Auto Update leaves it: see below"
    elif not auto_update.enabled(world):
        how = "Auto Update is off: Update projects it again"
    else:
        how = "Auto Update projects it again"
    return [f"Stale: the {', '.join(changed)} changed since the projection", how]


def table_lines(world):
    """The on-demand error table, one line per band or term count; [] until computed."""
    raw = world.get(TABLE_KEY) if world is not None else None
    if not raw:
        return []
    lines = []
    for row in json.loads(raw):
        unit = "bands" if row["method"] == "SH" else "terms"
        window = " (auto window)" if row["window"] == "AUTO" else ""
        negative = f", min {100 * row['min_rel']:.1f} %" if row["min_rel"] < NEGATIVE else ""
        lines.append(f"{row['method']} {row['size']} {unit}{window}: {100 * row['rel_rms']:.2f} %{negative}")
    return lines


def preview_lines(scene):
    """Warnings about preview objects that do not show this scene's world: a material appended
    from another file, or a scene whose world changed since Add Preview."""
    lines = []
    for obj in scene.objects:
        shown = {s.material: nodes.preview.world_of(s.material) for s in obj.material_slots}
        others = {mat for mat, world in shown.items() if world not in (None, scene.world)}
        for mat in sorted(others, key=lambda m: m.name):
            world = shown[mat]
            try:
                storage.validate(properties.read(world))
                why = f"not this scene's world '{getattr(scene.world, 'name', 'none')}'"
            except storage.StorageError:
                why = "its world has no usable coefficients"
            lines.append(f"'{obj.name}' ({mat.name}) shows world '{world.name}', {why}: "
                         "select it and Add Preview to light it from this scene's world")
    return lines


def picture_lines(world):
    """A note when the world's pictures show an earlier projection than the stored one."""
    found = pictures.find(world) if world is not None else {}
    group = properties.read(world)
    stale = [image.name for image in found.values() if not pictures.current(image, group)]
    lines = ["Pictures show an earlier projection: Make Pictures to refresh them"] if stale else []
    error = found.get("error" + pictures.SHOWN)
    if error is not None and storage.SHOWN_KEY in error:
        limit = error[storage.SHOWN_KEY]["range"]
        lines.append(f"Error colour map {viewable.range_text(limit)}: blue too dark, red too bright")
    return lines


def picture_thumbnails(world):
    """(label, icon id) of the world's pictures as seen that have a preview, in maps.KINDS order."""
    found = pictures.find(world) if world is not None else {}
    shown = [(kind, found.get(kind + pictures.SHOWN)) for kind in maps.KINDS]
    return [(kind.title(), image.preview.icon_id) for kind, image in shown if image is not None and image.preview is not None]


def shadow_lines(scene):
    """(text, stale) per bake of the scene's objects (a collection instance's, one per mesh it
    places): the bake, or what changed since."""
    lines = []
    for obj in sorted(scene.objects, key=lambda o: o.name):
        own = [(obj.name, None, bake.record_of(obj))] if bake.record_of(obj) is not None else []
        placed = [(b.name, b.obj_name, b.rec) for b in bake.texel_bakes(obj) if b.name != b.obj_name]
        for name, instanced, rec in own + placed:
            why = bake.stale(obj, instanced)
            lines.append(_shadow_line(name, rec, why))
    return lines


def _shadow_line(name, rec, why):
    if why:
        return f"'{name}' stale: {', '.join(why)}; Bake Transfer again", True
    model = (f"Haar {rec['terms']} terms on 6x{rec['face_size']}^2 ({100 * rec['energy']:.1f} % energy)"
             if bake.method_of(rec) == "HAAR" else f"{rec['bands']} bands")
    where = (f"{bake.samples_of(rec):,} texels ({rec['side']}^2)" if rec.get("sampling") == "TEXELS"
             else f"{bake.samples_of(rec)} vertices")
    return f"'{name}': {where}, {model}, {rec['rays']} rays, {rec['seconds']:.1f} s", False
