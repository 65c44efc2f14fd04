"""Texel bakes (shadows on the surface that renders): a scanned character of about 2 k vertices
(the Stanford Bunny of tests/assets, subdivided once) on a 4-vertex floor, baked at Auto density
for the default 1920 x 1080 camera, SH 5 bands (target 60 s) and Haar 128 terms (target 5 min),
with the estimate told before; and the relight of a 1 M-texel atlas (1024^2 texels on one floor)
after a coefficient edit and after a turn of the world (target 50 ms each), SH 5 bands and Haar
128 terms with a tenth of the texels shadowed.   make bench  (bench/out/texels.md)
"""
import os
import platform
import sys
import tempfile
import time

os.environ.setdefault("HOME", tempfile.mkdtemp(prefix="basis-lighting-bench-"))
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
from tests.data import extension_package  # noqa: E402

extension_package()

import bpy  # noqa: E402
import numpy as np  # noqa: E402

import arguments  # noqa: E402
from timing import best_of  # noqa: E402
from tests.blender import scene as blender_scene  # noqa: E402

SIDE = 1024  # the relit atlas: 1 M texels


def character_scene():
    """A 4-vertex floor and the bunny subdivided once (applied), seen by the default camera."""
    blender_scene.clear_scene()
    bpy.ops.mesh.primitive_plane_add(size=4)
    floor = bpy.context.object
    bpy.ops.wm.obj_import(filepath=os.path.join(ROOT, "tests", "assets", "bunny", "bunny.obj"))
    bunny = bpy.context.selected_objects[0]
    bunny.modifiers.new("s", "SUBSURF").levels = 1
    blender_scene.select_only(bunny)
    bpy.ops.object.modifier_apply(modifier="s")
    bunny.location.z = -min(v.co.z for v in bunny.data.vertices)
    blender_scene.look_along(bpy.context.scene.camera, (-1.0, 1.0, -0.8), target=(0.0, 0.0, 0.4), distance=5.0)
    return floor, bunny


def timed_bake(transfer, progress, objects, **kwargs):
    """(samples, seconds, seconds told before, texels a metre) of one bake at Auto sampling and density."""
    job = transfer.Bake(bpy.context.scene, list(objects), **kwargs)
    told = job.estimate()[0]
    t0 = time.perf_counter()
    job.store(progress.drain(job.steps()))
    return job.vertices, time.perf_counter() - t0, told, 1.0 / job.texel


def atlas_record(floor, method, bands=5, terms=128, rows=0.1):
    """A synthetic texel bake of SIDE^2 texels on `floor` (random transfer; Haar: a tenth of the
    texels with `terms` terms, the rest open), as a bake stores it."""
    rng, count = np.random.default_rng(0), SIDE * SIDE
    index = np.arange(count, dtype=np.int32)
    rec = {"sampling": "TEXELS", "side": SIDE, "texels": index, "fill": index, "samples": count, "scene":
           bpy.context.scene.name, "shape": "bench", "transform": "", "occluders": {}, "seconds": 0.0, "rays": 0}
    if method == "SH":
        rec.update(method="SH", bands=bands,
                   transfer=(rng.random((count, bands * bands), np.float32) * 0.1).ravel())
    else:
        shadowed = np.sort(rng.choice(count, int(rows * count), replace=False)).astype(np.int32)
        index_bits = np.sort(rng.choice(6 * 32 * 32, (len(shadowed), terms)), axis=1)
        packed = ((index_bits.astype(np.uint32) << 16) | np.float16(1e-3).view(np.uint16)).view(np.int32)
        rec.update(method="HAAR", face_size=32, terms=terms, rows=shadowed, haar=packed.ravel(),
                   normals=np.tile(np.float32([0, 0, 1]), count))
    floor["basis_lighting_transfer"] = rec


def relight_times(module, floor, method):
    """(ms after a coefficient or term edit, ms after a turn) of relighting the 1 M-texel atlas."""
    relight, storage = module("addon.blender.transfer.relight"), module("addon.core.record.storage")
    world = bpy.context.scene.world
    project = dict(method="SH", bands=5) if method == "SH" else dict(method="HAAR", terms=128, face_size="32")
    assert bpy.ops.basis_lighting.project_world(**project) == {"FINISHED"}
    atlas_record(floor, method)
    relight.relight_all(force=True)
    group, field = world[storage.KEY], "sh" if method == "SH" else "haar_rgb"
    mapping = blender_scene.with_mapping(world)
    turn = [0.0]

    def edit():
        group[field][0] = group[field][0] * 1.01
        relight.relight_all()

    def rotate():
        turn[0] += 0.01
        mapping.inputs["Rotation"].default_value = (0.0, 0.0, turn[0])
        relight.relight_all()
    return 1e3 * best_of(edit, 5), 1e3 * best_of(rotate, 5)


def main():
    args = arguments.parse()
    blender_scene.install_extension(tempfile.mkdtemp())
    module = blender_scene.extension_module
    transfer, progress = module("addon.blender.transfer.bake"), module("addon.core.progress")
    blender_scene.environment_world(blender_scene.load_bundled("sunrise"))
    floor, bunny = character_scene()
    assert bpy.ops.basis_lighting.project_world(method="SH", bands=5) == {"FINISHED"}
    sh_bake = timed_bake(transfer, progress, (floor, bunny))
    assert bpy.ops.basis_lighting.project_world(method="HAAR", terms=128, face_size="32") == {"FINISHED"}
    haar_bake = timed_bake(transfer, progress, (floor, bunny), face_size=32)
    for obj in (floor, bunny):
        transfer.remove(obj)
    vertices = len(bunny.data.vertices)
    bpy.data.objects.remove(bunny)
    relit = {m: relight_times(module, floor, m) for m in ("SH", "HAAR")}
    machine = f"Blender {bpy.app.version_string}, {platform.machine()}, {os.cpu_count()} cores"
    text = (f"Bunny subdivided once ({vertices:,} vertices) on a 4-vertex floor, sunrise, Auto sampling "
            "and density for a 1920 x 1080 camera:\n\n| model | texels | density | bake | told before | target |\n"
            "|---|---|---|---|---|---|\n"
            + "".join(f"| {name} | {n:,} | {d:.0f} a metre | {s:.1f} s | {t:.1f} s | {target} |\n"
                      for name, (n, s, t, d), target in (("SH 5 bands, 256 rays", sh_bake, "60 s"),
                                                         ("Haar 128 terms, 6 x 32^2", haar_bake, "5 min")))
            + f"\nRelight of a 1 M-texel atlas ({SIDE}^2), relight_all as the handlers run it:\n\n"
              "| model | after an edit | after a turn | target |\n|---|---|---|---|\n"
            + f"| SH 5 bands | {relit['SH'][0]:.0f} ms | {relit['SH'][1]:.0f} ms | 50 ms |\n"
            + f"| Haar 128 terms, 10 % of texels shadowed | {relit['HAAR'][0]:.0f} ms | {relit['HAAR'][1]:.0f} ms "
              "| 50 ms |\n\n" + f"{machine}.\n")
    with open(os.path.join(args.out, "texels.md"), "w") as f:
        f.write(text)
    print(text)

if __name__ == "__main__":
    main()
