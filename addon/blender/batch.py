"""Headless conversion: image files and .blend files -> coefficients, JSON and exports.

Images go through the bpy-free core (conversion.py), in this process or in `--jobs` worker
processes; .blend files are opened here, every world with an environment texture is projected
by the same operator an artist clicks, and the file is saved back atomically. Every entry point
(convert.py with the bpy wheel, blender --background --python convert.py, and
blender --command basis_lighting convert) runs main(), so all give the same results.
"""
import argparse
import json
import math
import os
import selectors
import shutil
import subprocess
import sys
import time

import bpy

from ..core import files
from ..core.image import layouts, sphere, viewable
from ..core.model.settings import SETTINGS
from ..core.record import conversion, maps, storage
from ..core.record import index
from ..core.record.index import Index
from ..core import progress
from . import evaluate, nodes, pictures, stage, versions
from .transfer import bake, relight
from . import world as world_io

WORKER = os.path.join(os.path.dirname(os.path.abspath(conversion.__file__)), "worker.py")


def _flag(name):
    return "--" + name.replace("_", "-")


def _add_setting(p, s):
    """One projection setting as an option: its name, type, default, choices and description."""
    if isinstance(s.default, bool):
        p.add_argument(_flag(s.name), action="store_true", help=s.description)
    else:
        p.add_argument(_flag(s.name), type=type(s.default), default=s.default, choices=s.values or None,
                       help=f"{s.description} (default {s.default})")


def parser():
    p = argparse.ArgumentParser(prog="convert", description="Project HDRIs onto spherical harmonics or Haar wavelets.")
    p.add_argument("inputs", nargs="+", metavar="INPUT",
                   help="image files (.exr .hdr .tif .png .jpg), .blend files, or folders to search for them")
    p.add_argument("--blend", action="store_true", help="also take the .blend files found in INPUT folders")
    for s in SETTINGS.values():
        _add_setting(p, s)
    p.add_argument("--layout", choices=list(layouts.NAMES), help="image layout (default: from the aspect ratio)")
    p.add_argument("--part", help="EXR part or layer to read (default: the first with RGB)")
    p.add_argument("--out", default=".", help="output folder (default: current folder)")
    p.add_argument("--export", default="", metavar="KINDS",
                   help=f"comma-separated extra outputs: {', '.join(conversion.EXPORTS)}, or all")
    p.add_argument("--map-height", type=int, default=64, help="height of the lat-long maps, EXR and PNG (default 64)")
    p.add_argument("--pictures", action="store_true",
                   help="also write the maps as viewable PNGs: <name>.radiance.png and .irradiance.png through a view "
                        "transform, <name>.error.png in a blue-white-red colour map (its range in the JSON)")
    p.add_argument("--view", choices=viewable.VIEWS, default=viewable.VIEWS[0],
                   help=f"Blender's view transform of the --pictures (default {viewable.VIEWS[0]})")
    p.add_argument("--exposure", type=float, default=0.0, help="exposure of the --pictures in stops (default 0)")
    p.add_argument("--jobs", type=int, default=1, help="worker processes for image inputs (default 1)")
    p.add_argument("--timeout", type=float, metavar="SECONDS",
                   help="fail an image input that takes longer than this (images then run in worker processes)")
    p.add_argument("--backup", action="store_true", help="keep a converted .blend's original as <file>.blend1")
    p.add_argument("--shadows", action="store_true",
                   help=".blend files: also bake the transfer (shadows) of the scene's visible meshes, in the world's basis "
                        "(SH, or Haar on 6 x 32^2 texels)")
    p.add_argument("--rays", type=int, default=256, help="rays per vertex of --shadows (default 256)")
    p.add_argument("--render", metavar="PNG", help="also render an EEVEE preview sphere (one input only)")
    p.add_argument("--skip-existing", action="store_true",
                   help="skip inputs whose JSON already records the same content hash and parameters")
    p.add_argument("--overwrite", action="store_true",
                   help="replace outputs an earlier run wrote for another input file of the same name")
    p.add_argument("--quiet", action="store_true", help="only errors and the summary")
    return p


def options(args):
    """The parsed arguments as the plain dict the core and the workers take."""
    kinds = list(conversion.EXPORTS) if args.export == "all" else [k for k in args.export.split(",") if k]
    kinds += ["pictures"] if args.pictures else []
    unknown = set(kinds) - set(conversion.EXPORTS)
    if unknown:
        parser().error(f"unknown export {', '.join(sorted(unknown))}; expected {', '.join(conversion.EXPORTS)} or all")
    limits = [(_flag(s.name), getattr(args, s.name), s.low, s.high) for s in SETTINGS.values() if s.low is not None]
    limits += [("--jobs", args.jobs, 1, 256), ("--map-height", args.map_height, 2, 4096), ("--rays", args.rays, 16, 4096)]
    if args.timeout is not None:
        limits.append(("--timeout", args.timeout, 0.1, 1e6))
    for name, value, low, high in limits:
        if not low <= value <= high:
            parser().error(f"{name} must be between {low:g} and {high:g}, got {value:g}")
    return {**{name: getattr(args, name) for name in SETTINGS}, "layout": args.layout, "part": args.part,
            "out": args.out, "exports": sorted(set(kinds)), "map_height": args.map_height, "backup": args.backup,
            "shadows": args.shadows, "rays": args.rays, "view": args.view, "exposure": args.exposure,
            "ocio": pictures.ocio_config(),
            "root": os.path.commonpath([_base(p) for p in args.inputs])}


def _base(path):
    """The folder an input's outputs are placed relative to: a folder input itself, else the file's folder."""
    path = os.path.abspath(path)
    return path if os.path.isdir(path) else os.path.dirname(path)


IMAGE_TYPES = (".exr", ".hdr", ".tif", ".tiff", ".png", ".jpg", ".jpeg")  # what a folder search takes


def expand(inputs, out, blend=False):
    """The inputs with every folder replaced by the files in it that the batch reads, found
    recursively, sorted by path: hidden files and folders, and the batch's own output folder,
    are skipped, and a folder reached twice (a symbolic link loop) is walked once."""
    wanted = IMAGE_TYPES + ((".blend",) if blend else ())
    skip = os.path.realpath(out)
    found = []
    for path in inputs:
        if not os.path.isdir(path):
            found.append(path)
            continue
        seen, inside = set(), []
        for folder, dirs, names in os.walk(path, followlinks=True):
            real = os.path.realpath(folder)
            if real in seen or real == skip:
                dirs[:] = []
                continue
            seen.add(real)
            dirs[:] = [d for d in dirs if not d.startswith(".")]
            inside += [os.path.join(folder, n) for n in names if not n.startswith(".") and n.lower().endswith(wanted)]
        found += sorted(inside)
    return found


def _clashes(inputs, opts, overwrite):
    """Why some outputs would be lost, before any work: two inputs of this run writing the same
    JSON, or a JSON of an earlier run for another input file (unless overwrite)."""
    found, problems = {os.path.normpath(os.path.join(opts["out"], index.NAME)): "the run's own index"}, []
    for path in inputs:
        out = conversion.output_path(path, opts)
        if out in found and os.path.abspath(found[out]) != os.path.abspath(path):
            problems.append(f"{found[out]} and {path} would both write {out}")
        found.setdefault(out, path)
        earlier = conversion.recorded(path, opts).get("input")
        if not overwrite and earlier not in (None, os.path.abspath(path)):
            problems.append(f"{out} holds the conversion of {earlier}, not {path}; --overwrite replaces it")
    return problems


def _operator_kwargs(opts):
    params = conversion.parameters(opts)
    if "face_size" in params:
        params["face_size"] = str(params["face_size"])  # the operator's enum
    return params


def _readable_worlds():
    """Every world whose lighting can be read."""
    found = []
    for world in bpy.data.worlds:
        try:
            world_io.source(world)
            found.append(world)
        except world_io.WorldError:
            pass
    return found


def _source_record(world):
    """Where a world's lighting came from, for the batch's JSON."""
    colour = world_io.constant_colour(world)
    if colour is not None:
        return {"image": None, "colour": list(colour)}
    found = world_io.direct(world)
    if found is None:
        return {"image": None, "rendered": {"engine": "CYCLES", "width": evaluate.WIDTH, "height": evaluate.WIDTH // 2,
                                            "samples": evaluate.SAMPLES}}
    env = found[0]
    return {"image": env.image.name, "image_size": list(env.image.size), "layout": env.projection}


def convert_blend(path, opts):
    """Projects every world whose lighting can be read and saves the .blend back atomically."""
    t0 = time.perf_counter()
    source_hash = files.sha256(path)
    bpy.ops.wm.open_mainfile(filepath=os.path.abspath(path), load_ui=False)
    scene = bpy.context.scene
    worlds, original = _readable_worlds(), scene.world
    if not worlds:
        raise ValueError("no world whose lighting can be read (Background or Emission shaders -> World Output)")
    records = []
    try:
        for world in worlds:
            scene.world = world
            bpy.ops.basis_lighting.project_world(**_operator_kwargs(opts))
            records.append(dict(world[storage.KEY].to_dict(), world=world.name, **_source_record(world)))
    finally:
        scene.world = original
    shadows = _bake_shadows(scene, opts["rays"]) if opts.get("shadows") else None
    files.remove_stale(os.path.dirname(os.path.abspath(path)))  # what a killed run left
    if opts["backup"]:
        shutil.copy2(path, path + "1")  # Blender's own backup name: file.blend1
    with files.replacing(path) as tmp:
        bpy.ops.wm.save_as_mainfile(filepath=tmp, copy=True)
    record = {"format_version": storage.FORMAT_VERSION, "input": os.path.abspath(path), "input_sha256": source_hash,
              "output_sha256": files.sha256(path), "parameters": conversion.parameters(opts), "worlds": records,
              "exports": [], "timings": {"total_s": time.perf_counter() - t0}}
    if shadows is not None:
        record["shadows"] = shadows
    out = conversion.output_path(path, opts)
    os.makedirs(os.path.dirname(out), exist_ok=True)
    files.write_atomic(out, json.dumps(record, indent=1) + "\n")
    return record


def _bake_shadows(scene, rays):
    """--shadows: bakes the scene's visible meshes that can be baked; what it baked and skipped, and why."""
    targets, skipped = bake.bakeable(scene)
    try:
        job = bake.Bake(scene, targets, rays)
    except bake.BakeError as err:  # no model, or nothing to bake
        return {"baked": [], "skipped": skipped, "error": str(err)}
    job.store(progress.drain(job.steps()))
    relight.relight_all(force=True)
    return {"baked": [o.name for o in targets], "skipped": skipped, "samples": job.vertices, "method": job.method,
            "sampling": {o.name: "VERTICES" if t is None else "TEXELS" for o, _, t in job.targets},
            "bands": job.bands, "rays": job.rays_per_vertex(), "seconds": job.seconds}


def _blend_summary(record):
    worlds = ", ".join(f"{w['world']} ({conversion.summary(dict(w, timings=record['timings']))})" for w in record["worlds"])
    return f"{len(record['worlds'])} world(s) stored and saved: {worlds}"


def up_to_date(path, opts):
    """--skip-existing: a .blend is current when it is the file its JSON says was saved."""
    if not path.lower().endswith(".blend"):
        return conversion.up_to_date(path, opts)
    record = conversion.recorded(path, opts)
    return record.get("output_sha256") == files.sha256(path) and record.get("parameters") == conversion.parameters(opts)


def _convert_here(path, opts):
    """One input in this process: (ok, words for the progress line)."""
    try:
        if not os.path.isfile(path):
            raise FileNotFoundError("file not found")
        if path.lower().endswith(".blend"):
            return True, _blend_summary(convert_blend(path, opts))
        return True, conversion.summary(conversion.convert_image(path, opts))
    except (RuntimeError, ValueError, OSError, MemoryError) as err:
        return False, conversion.reason(err)


class _Worker:
    """A worker process (core/record/worker.py) and the input it is on, since when."""

    def __init__(self, env):
        self.proc = subprocess.Popen([sys.executable, WORKER], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     text=True, bufsize=1, env=env)
        self.path, self.since, self.ready, self.late = None, 0.0, False, False

    def give(self, path, opts):
        self.path, self.since = path, time.monotonic()
        self.proc.stdin.write(json.dumps({"path": path, "opts": opts}) + "\n")
        self.proc.stdin.flush()


def _workers(paths, opts, jobs, timeout=None):
    """Converts images in `jobs` worker processes; yields (path, ok, words) as each finishes. A
    worker still on one input after `timeout` seconds is killed, and that input failed."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS=str(max(1, (os.cpu_count() or 1) // jobs)))
    env["OMP_NUM_THREADS"] = env["OPENBLAS_NUM_THREADS"]
    pending, sel = list(reversed(paths)), selectors.DefaultSelector()

    def feed(worker):
        if pending:
            worker.give(pending.pop(), opts)
        else:
            worker.path = None
            worker.proc.stdin.close()

    def start():  # fed when it says it is ready
        worker = _Worker(env)
        sel.register(worker.proc.stdout, selectors.EVENT_READ, worker)

    for _ in range(min(jobs, len(paths))):
        start()
    while sel.get_map():
        busy = [key.data for key in sel.get_map().values() if key.data.path is not None]
        due = min((w.since + timeout for w in busy), default=None) if timeout is not None else None
        wait = None if due is None else max(0.0, due - time.monotonic())
        for key, _ in sel.select(wait):
            worker = key.data
            line = key.fileobj.readline()
            if line:
                reply = json.loads(line)
                if "path" in reply:
                    yield reply["path"], reply["ok"], reply.get("summary") or reply.get("reason")
                worker.ready = True
                feed(worker)
                continue
            sel.unregister(key.fileobj)
            code = worker.proc.wait()
            while not worker.ready and pending:  # it could not start, so no other will either
                yield pending.pop(), False, f"the worker process could not start (exit code {code})"
            if worker.path is not None:  # died mid-task (timed out, killed, out of memory): name it, carry on
                late = f"took longer than --timeout {timeout:g} s; its worker was stopped"
                yield worker.path, False, late if worker.late else f"worker process died (exit code {code})"
                if pending:
                    start()
        for worker in busy if timeout is not None else ():
            if worker.path is not None and time.monotonic() - worker.since > timeout:
                worker.late = True
                worker.proc.kill()  # its stdout closes: the loop above reports the input


def render_preview(png_path, group, size=256):
    """An EEVEE render of a white diffuse unit sphere under a stored group's lighting."""
    scene = bpy.context.scene
    scene.world = bpy.data.worlds.new("Basis Lighting preview")
    tree, _ = nodes.store(scene.world, group)
    ball = stage.build(scene, size)
    ball.data.materials.append(nodes.preview.ensure(tree))
    r = scene.render
    r.engine = versions.EEVEE
    # The sphere is flat emission: samples only smooth its rim, and 16 do that (64 cost 55 s on 4.2's EEVEE here).
    scene.eevee.taa_render_samples = 16
    r.film_transparent = True
    r.image_settings.file_format, r.image_settings.color_mode = "PNG", "RGBA"
    # Standard view, exposed so the brightest normal sits just below white: the shading reads.
    peak = maps.irradiance_at(group, sphere.fibonacci(2048)).max() / math.pi
    scene.view_settings.view_transform, scene.view_settings.look = "Standard", "None"
    scene.view_settings.exposure = math.log2(0.9 / peak) if peak > 0 else 0.0
    r.filepath = os.path.abspath(png_path)
    bpy.ops.render.render(write_still=True)


def command(argv):
    """`blender --command basis_lighting convert [options] INPUT...`: argv starts at 'convert'."""
    if not argv or argv[0] != "convert":
        print("usage: blender --command basis_lighting convert [options] INPUT...", file=sys.stderr)
        return 2
    try:
        return main(argv[1:])
    except SystemExit as done:  # argparse's --help and usage errors: an exit code, not a crash
        return done.code if isinstance(done.code, int) else 1


def main(argv):
    """Runs a batch; returns the process exit code (0 only if every input converted)."""
    args = parser().parse_args(argv)
    folders = [p for p in args.inputs if os.path.isdir(p)]
    opts = options(args)  # the common folder comes from the inputs as given
    args.inputs = expand(args.inputs, args.out, args.blend)
    if folders and not args.inputs:
        print(f"nothing to convert: no images{' or .blend files' if args.blend else ''} in {', '.join(folders)}",
              file=sys.stderr)
        return 2
    if args.render and (len(args.inputs) != 1 or args.inputs[0].lower().endswith(".blend")):
        parser().error("--render takes exactly one image INPUT")
    problems = _clashes(args.inputs, opts, args.overwrite)
    if problems:
        print("nothing converted, since outputs would be lost:\n  " + "\n  ".join(problems), file=sys.stderr)
        return 2
    os.makedirs(args.out, exist_ok=True)
    for folder in {os.path.dirname(conversion.output_path(p, opts)) for p in args.inputs} | {args.out}:
        if os.path.isdir(folder):
            files.remove_stale(folder)  # what a killed run left
    total, failures, done = len(args.inputs), [], 0
    run = Index(args.inputs, opts)

    def report(path, ok, words, skipped=False):
        nonlocal done
        done += 1
        run.done(path, "skipped" if skipped else "converted" if ok else "failed", None if ok else words)
        if not ok:
            failures.append(path)
            print(f"[{done}/{total}] {path}: FAILED: {words}", file=sys.stderr, flush=True)
        elif not args.quiet:
            print(f"[{done}/{total}] {path}: {words}", flush=True)

    todo = []
    for path in args.inputs:
        if args.skip_existing and os.path.isfile(path) and up_to_date(path, opts):
            report(path, True, "up to date, skipped", skipped=True)
        else:
            todo.append(path)
    images = [p for p in todo if not p.lower().endswith(".blend") and os.path.isfile(p)]
    if images and (args.timeout or (args.jobs > 1 and len(images) > 1)):
        for result in _workers(images, opts, args.jobs, args.timeout):
            report(*result)
        todo = [p for p in todo if p not in images]
    for path in todo:
        report(path, *_convert_here(path, opts))
    run.close()
    if args.render and not failures:
        with open(conversion.output_path(args.inputs[0], opts)) as f:
            render_preview(args.render, conversion.stored_group(json.load(f)))
    print(f"converted {total - len(failures)} of {total}" + (f"; failed: {', '.join(failures)}" if failures else ""))
    return 1 if failures else 0
