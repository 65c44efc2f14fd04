"""One image file -> its JSON record and the exports asked for. It needs no Blender, so batch
workers run it in plain Python processes. Options are a plain dict (the batch's parsed arguments)."""
import json
import os
import time

import numpy as np

from .. import files
from .. import progress as pg
from ..image import image_io, layouts, viewable
from ..image import pixels as px
from ..model import choose, fit
from . import exports, maps, storage

__all__ = ["EXPORTS", "parameters", "output_path", "outputs", "recorded", "up_to_date", "specular_chain", "write_exports",
           "convert_image", "summary", "reason", "PROVENANCE", "stored_group"]

EXPORTS = exports.KINDS + ("exr", "pictures")  # pictures: the maps as viewable PNGs (maps.for_display)


def parameters(opts):
    """The projection parameters these options ask for, as the JSON records them."""
    glossy = ({"specular": True, "min_roughness": opts["min_roughness"], "tolerance": opts["tolerance"]}
              if opts.get("specular") else {})
    if opts["auto"] or opts["method"] == "AUTO":
        return {"method": opts["method"], "auto": True, "tolerance": opts["tolerance"],
                "face_size": opts["face_size"], "rule": opts["rule"], **glossy}
    if opts["method"] == "SH":
        return {"method": "SH", "bands": opts["bands"], "window": opts["window"], **glossy}
    return {"method": "HAAR", "terms": opts["terms"], "face_size": opts["face_size"], "rule": opts["rule"], **glossy}


def output_path(path, opts, suffix=".json"):
    """Where an input's output goes: under opts["out"], in the input's folder relative to
    opts["root"] (the inputs' common folder, so inputs of the same name in different folders
    never meet), named by the input's stem."""
    folder = os.path.dirname(os.path.abspath(path))
    sub = os.path.relpath(folder, opts["root"]) if opts.get("root") else os.curdir
    return os.path.normpath(os.path.join(opts["out"], sub, os.path.splitext(os.path.basename(path))[0] + suffix))


def outputs(path, opts):
    """Every file a converted input has under the output folder, its JSON last."""
    writers = {**exports.WRITERS, **exports.ASSETS}
    suffixes = [writers[k][1] for k in opts["exports"] if k in writers]
    suffixes += [f".{name}.exr" for name in maps.KINDS] if "exr" in opts["exports"] else []
    suffixes += [f".{name}.png" for name in maps.KINDS] if "pictures" in opts["exports"] else []
    return [output_path(path, opts, s) for s in suffixes] + [output_path(path, opts)]


def recorded(path, opts):
    """The JSON an earlier run wrote for this input, or {} when there is none (or it is unreadable)."""
    try:
        with open(output_path(path, opts)) as f:
            return json.load(f)
    except (OSError, ValueError):
        return {}


def up_to_date(path, opts):
    """True when the JSON was made from this exact content with these parameters (and, since
    the JSON is written last, every export beside it is complete)."""
    record = recorded(path, opts)
    return (record.get("input_sha256") == files.sha256(path) and record.get("parameters") == parameters(opts)
            and record.get("exports") == sorted(opts["exports"]))


def specular_chain(kind, rgb, layout, strength=1.0, image_from_world=None, progress=None):
    """The specular mip chain [(roughness, cube)] of the radiance that an asset `kind` holds."""
    return fit.prefilter(rgb, layout, exports.SPECULAR_SIZE, strength, image_from_world, lowest=exports.ASSETS[kind][2],
                         progress=progress)


def write_exports(record, rgb, layout, path, opts, image_from_world=None, strength=1.0, progress=None,
                  shadows=None):
    """The requested exports beside the JSON, each atomically; the maps' error compares with
    `rgb` seen through image_from_world and strength, as the projection saw it. `shadows` go with
    the glTF (exports.gltf). Returns what the record keeps of them: the pictures' view and range."""
    mapped = [k for k in ("exr", "pictures") if k in opts["exports"]]
    slow = [k for k in opts["exports"] if k in exports.ASSETS] + mapped[:1]
    part = lambda kind: pg.span(progress, slow.index(kind) / len(slow), (slow.index(kind) + 1) / len(slow))
    for kind in opts["exports"]:
        if kind in exports.WRITERS:
            write, suffix = exports.WRITERS[kind]
            files.write_atomic(output_path(path, opts, suffix), write(record))
        if kind in exports.ASSETS:
            write, suffix, _ = exports.ASSETS[kind]
            chain = specular_chain(kind, rgb, layout, strength, image_from_world, part(kind))
            extra = {"shadows": shadows} if kind == "gltf" and shadows is not None else {}
            files.write_atomic(output_path(path, opts, suffix), write(record, chain, **extra))
    if not mapped:
        return {}
    pictures = maps.pictures(record, rgb, layout, opts["map_height"], image_from_world, strength)
    pg.report(part(mapped[0]), 1.0)
    if "exr" in mapped:
        header = {k: record[k] for k in ("method", "bands", "sh", "face_size", "haar_index", "haar_rgb", "layout",
                                         "parameters", "input_sha256", "error_rel_rms") if k in record}
        for name, image in pictures.items():
            image_io.write_exr(output_path(path, opts, f".{name}.exr"), image, dict(header, map=name))
    if "pictures" not in mapped:
        return {}
    view = {"view": opts.get("view", viewable.VIEWS[0]), "exposure": opts.get("exposure", 0.0)}
    shown, limit = maps.for_display(pictures, config=opts.get("ocio"), **view)
    for name, rgb8 in shown.items():
        rgba = np.concatenate([rgb8, np.full(rgb8.shape[:2] + (1,), 255, np.uint8)], -1)
        files.write_atomic(output_path(path, opts, f".{name}.png"), image_io.png(rgba))
    return {"pictures": dict(view, error_range=limit)}


def convert_image(path, opts):
    """Projects one image file, writes its outputs (the JSON last) and returns the record."""
    t0 = time.perf_counter()
    os.makedirs(os.path.dirname(output_path(path, opts)), exist_ok=True)
    image = image_io.read(path, opts.get("part"))
    height, width = image.rgb.shape[:2]
    layout = layouts.detect(width, height, opts.get("layout"))
    name = os.path.basename(path)
    guessed = [layouts.square_note(name)] if layout == "MIRROR_BALL" and opts.get("layout") is None else []
    t1 = time.perf_counter()
    params = parameters(opts)
    result, _ = choose.project(params, image.rgb, layout, name=name)
    group = storage.group(result, source=name)
    t2 = time.perf_counter()
    record = dict(group, input=os.path.abspath(path), input_sha256=files.sha256(path), image_size=[width, height],
                  layout=layout, part=image.part, encoding=image.encoding, parameters=params,
                  exports=sorted(opts["exports"]), notes=list(dict.fromkeys(guessed + image.notes + result.notes)))
    record.update(write_exports(record, image.rgb, layout, path, opts))
    record["timings"] = {"read_s": t1 - t0, "project_s": t2 - t1, "total_s": time.perf_counter() - t0}
    files.write_atomic(output_path(path, opts), json.dumps(record, indent=1) + "\n")
    return record


def summary(record):
    """The progress line's words for a converted input, with its notes but the minor ones."""
    notes = [n for n in record.get("notes", ()) if not isinstance(n, px.Minor)]
    return storage.summary(record, record["timings"]["total_s"]) + "".join(f"; note: {n}" for n in notes)


def reason(err):
    """An exception as the one-line reason a batch prints for a failed input."""
    text = str(err).strip().removeprefix("Error: ") or type(err).__name__  # bpy.ops prefixes operator errors
    return "out of memory" if isinstance(err, MemoryError) else text.splitlines()[0]


PROVENANCE = ("input", "input_sha256", "image_size", "layout", "part", "encoding", "parameters", "exports", "pictures", "notes",
              "timings")


def stored_group(record):
    """The property-group fields of a record (what a World stores), without the provenance."""
    return {k: v for k, v in record.items() if k not in PROVENANCE}
