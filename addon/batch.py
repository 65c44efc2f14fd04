"""Headless conversion: image files -> World coefficients -> DIR/<stem>.json (and a preview PNG).

Each input goes through the same operator an artist clicks, on a temporary World, so every
entry point (convert.py with the bpy wheel, blender --background --python convert.py, and
blender --command basis_lighting convert) gives the same numbers.
"""
import argparse
import hashlib
import json
import math
import os
import sys
import tempfile
import time

import bpy

from . import haar, nodes, pipeline, sphere, stage, storage

LAYOUTS = {"latlong": "EQUIRECTANGULAR", "mirrorball": "MIRROR_BALL"}


def parser():
    p = argparse.ArgumentParser(prog="convert", description="Project HDRIs onto spherical harmonics.")
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="image files (.exr .hdr .tif .png .jpg)")
    p.add_argument("--method", default="SH", choices=["SH", "HAAR", "AUTO"], help="basis (default SH)")
    p.add_argument("--auto", action="store_true", help="the smallest model of the method that meets --tolerance")
    p.add_argument("--tolerance", type=float, default=0.01, help="relative RMS irradiance error (default 0.01)")
    p.add_argument("--bands", type=int, default=3, help="SH bands n: n*n coefficients (default 3)")
    p.add_argument("--window", default="NONE", choices=["NONE", "HANN", "LANCZOS", "AUTO"])
    p.add_argument("--terms", type=int, default=pipeline.HAAR_DEFAULT_TERMS, help="Haar terms k (default 128)")
    p.add_argument("--face-size", type=int, default=64, choices=[16, 32, 64, 128, 256], help="Haar cube face size")
    p.add_argument("--rule", default="IRRADIANCE", choices=list(haar.RULES), help="Haar term selection")
    p.add_argument("--layout", choices=sorted(LAYOUTS), help="image layout (default: from the aspect ratio)")
    p.add_argument("--out", default=".", help="output folder (default: current folder)")
    p.add_argument("--render", metavar="PNG", help="also render an EEVEE preview sphere (one input only)")
    p.add_argument("--skip-existing", action="store_true",
                   help="skip inputs whose JSON already records the same content hash and parameters")
    p.add_argument("--quiet", action="store_true", help="only errors and the summary")
    return p


def _write_atomic(path, text):
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-", suffix=os.path.basename(path))
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file the usual mode
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def _sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _layout(image, requested):
    if requested:
        return LAYOUTS[requested]
    width, height = image.size
    if width == 2 * height:
        return "EQUIRECTANGULAR"
    if width == height:
        return "MIRROR_BALL"
    raise ValueError(f"cannot tell the layout of a {width}x{height} image; pass --layout")


def _temporary_world(image, layout):
    world = bpy.data.worlds.new("Basis Lighting batch")
    tree = world.node_tree
    env = tree.nodes.new("ShaderNodeTexEnvironment")
    env.image, env.projection = image, layout
    tree.links.new(env.outputs["Color"], tree.nodes["Background"].inputs["Color"])
    return world


def _parameters(args):
    """The operator's keyword arguments for these options."""
    if args.auto or args.method == "AUTO":
        return {"method": args.method, "auto": True, "tolerance": args.tolerance,
                "face_size": str(args.face_size), "rule": args.rule}
    if args.method == "SH":
        return {"method": "SH", "bands": args.bands, "window": args.window}
    return {"method": "HAAR", "terms": args.terms, "face_size": str(args.face_size), "rule": args.rule}


def _recorded(params):
    """The parameters as the JSON records them (face size as a number)."""
    return dict(params, **({"face_size": int(params["face_size"])} if "face_size" in params else {}))


def _json_path(path, args):
    return os.path.join(args.out, os.path.splitext(os.path.basename(path))[0] + ".json")


def up_to_date(path, args):
    """True when the output JSON was made from this exact content with these parameters."""
    try:
        with open(_json_path(path, args)) as f:
            record = json.load(f)
    except (OSError, ValueError):
        return False
    return record.get("input_sha256") == _sha256(path) and record.get("parameters") == _recorded(_parameters(args))


def convert(path, args):
    """Projects one file and writes its JSON; returns the record."""
    t0 = time.perf_counter()
    if not os.path.isfile(path):
        raise ValueError("file not found")
    image = bpy.data.images.load(os.path.abspath(path))
    world = None
    try:
        layout = _layout(image, args.layout)
        world = _temporary_world(image, layout)
        scene = bpy.context.scene
        scene.world = world
        params = _parameters(args)
        bpy.ops.basis_lighting.project_world(**params)
        record = world[storage.KEY].to_dict()
        record.update({
            "input": os.path.abspath(path), "input_sha256": _sha256(path),
            "image_size": list(image.size), "layout": layout, "parameters": _recorded(params),
            "timings": {"project_s": record["project_time_s"], "total_s": time.perf_counter() - t0},
        })
        _write_atomic(_json_path(path, args), json.dumps(record, indent=1) + "\n")
        if args.render:
            render_preview(args.render)
        return record
    finally:
        if world is not None:
            bpy.data.worlds.remove(world)
        bpy.data.images.remove(image)


def render_preview(png_path, size=256):
    """An EEVEE render of a white diffuse unit sphere under the stored basis lighting."""
    scene = bpy.context.scene
    ball = stage.build(scene, size)
    ball.data.materials.append(nodes.ensure_preview_material(nodes.ensure_model_group(scene.world)))
    r = scene.render
    r.engine = "BLENDER_EEVEE"
    r.film_transparent = True
    r.image_settings.file_format, r.image_settings.color_mode = "PNG", "RGBA"
    # Standard view, exposed so the brightest normal sits just below white: the shading reads.
    peak = pipeline.stored_irradiance(scene.world[storage.KEY].to_dict(), sphere.fibonacci(2048)).max() / math.pi
    scene.view_settings.view_transform, scene.view_settings.look = "Standard", "None"
    scene.view_settings.exposure = math.log2(0.9 / peak) if peak > 0 else 0.0
    r.filepath = os.path.abspath(png_path)
    bpy.ops.render.render(write_still=True)


def command(argv):
    """`blender --command basis_lighting convert [options] INPUT...`: argv starts at 'convert'."""
    if not argv or argv[0] != "convert":
        print("usage: blender --command basis_lighting convert [options] INPUT...", file=sys.stderr)
        return 2
    return main(argv[1:])


def main(argv):
    """Runs a batch; returns the process exit code (0 only if every input converted)."""
    args = parser().parse_args(argv)
    if args.render and len(args.inputs) != 1:
        parser().error("--render takes exactly one INPUT")
    os.makedirs(args.out, exist_ok=True)
    failures = []
    for k, path in enumerate(args.inputs, 1):
        if args.skip_existing and os.path.isfile(path) and up_to_date(path, args):
            if not args.quiet:
                print(f"[{k}/{len(args.inputs)}] {path}: up to date, skipped")
            continue
        try:
            record = convert(path, args)
            if not args.quiet:
                model = (f"SH {record['bands']} bands" if record["method"] == "SH" else
                         f"Haar {len(record['haar_index'])} terms")
                print(f"[{k}/{len(args.inputs)}] {path}: {model}, "
                      f"error {100 * record['error_rel_rms']:.2f} % RMS, {record['timings']['total_s']:.2f} s")
        except (RuntimeError, ValueError, OSError) as err:
            failures.append(path)
            reason = str(err).strip().removeprefix("Error: ")  # bpy.ops prefixes operator errors
            print(f"[{k}/{len(args.inputs)}] {path}: FAILED: {reason}", file=sys.stderr)
    print(f"converted {len(args.inputs) - len(failures)} of {len(args.inputs)}"
          + (f"; failed: {', '.join(failures)}" if failures else ""))
    return 1 if failures else 0
