"""Transfer bakes and relights (shadows): rays per second of each ray caster considered, on the
subdivided monkey; bake time and traced memory against the vertex count at 3 bands and 256 rays
per vertex (targets: 10 k vertices in 5 s, 100 k in 60 s, memory bounded by chunks); the relight
of 100 k vertices at 9 bands (target 20 ms). Haar: the bake of 10 k vertices on 6 x 32^2 texels
(61 M directions, target 60 s) with its estimate told beforehand, the relight of 10 k vertices
after a term's edit at k = 128 (target 20 ms) and after a turn of the world, which resamples the
lighting cube (target 100 ms).   make bench  (bench/out/transfer.md and .png)
"""
import math
import os
import platform
import sys
import tempfile
import time
import tracemalloc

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

RAYS = 256


def monkey():
    bpy.ops.mesh.primitive_monkey_add()
    obj = bpy.context.object
    obj.modifiers.new("s", "SUBSURF").levels = 2
    bpy.ops.object.modifier_apply(modifier="s")
    return obj


def casters(transfer, rays_module, obj):
    """{name: rays/s} of Geometry Nodes' Raycast (the one used), mathutils' BVHTree from Python,
    and embreex (when installed), on the same rays from the monkey's vertices."""
    from mathutils import Vector
    from mathutils.bvhtree import BVHTree
    g = transfer.Geometry(obj, bpy.context.evaluated_depsgraph_get())
    dirs = np.random.default_rng(0).normal(size=(1 << 20, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    origins = g.points[np.arange(len(dirs)) % len(g.points)] + 1e-4 * dirs
    out = {}
    occluders = rays_module.Occluders(g.points, g.triangles)
    out["Geometry Nodes Raycast (chosen, every platform)"] = len(dirs) / best_of(
        lambda: occluders.occluded(origins, dirs), 2)
    occluders.close()
    bvh = BVHTree.FromPolygons(g.points.tolist(), g.triangles.tolist())
    few = 20000
    t0 = time.perf_counter()
    for o, d in zip(origins[:few].tolist(), dirs[:few].tolist()):
        bvh.ray_cast(Vector(o), Vector(d))
    out["mathutils BVHTree.ray_cast from Python"] = few / (time.perf_counter() - t0)
    try:
        from embreex import rtcore_scene, mesh_construction
        scene = rtcore_scene.EmbreeScene()
        mesh_construction.TriangleMesh(scene, g.points[g.triangles].astype(np.float32))
        o32, d32 = origins.astype(np.float32), dirs.astype(np.float32)
        out["embreex 4.4 OCCLUDED (no macOS wheel)"] = len(dirs) / best_of(
            lambda: scene.run(o32, d32, query="OCCLUDED"), 2)
    except ImportError:
        pass
    return out


def grid_scene(vertices):
    """A plane of about `vertices` vertices with a sphere resting on it (both baked)."""
    for obj in list(bpy.context.scene.objects):
        bpy.data.objects.remove(obj)
    for mesh in [m for m in bpy.data.meshes if not m.users]:
        bpy.data.meshes.remove(mesh)
    side = int(math.sqrt(vertices - 482)) - 1
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=side, y_subdivisions=side, size=5)
    plane = bpy.context.object
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.5, location=(0, 0, 0.5), segments=32, ring_count=16)
    return [plane, bpy.context.object]


def bake(transfer, progress, objects, bands=3, **haar):
    """(vertices, seconds, peak traced MB, estimated seconds) of one bake of `objects` (SH at
    `bands`, or Haar with `haar`'s basis, face_size and terms)."""
    job = transfer.Bake(bpy.context.scene, objects, RAYS, sampling="VERTICES", **haar)
    job.bands = bands if not haar else 0
    told = job.estimate()[0]
    tracemalloc.start()
    t0 = time.perf_counter()
    progress.drain(job.steps())
    seconds = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    return job.vertices, seconds, peak, told


def relight_time(relight, transfer_mesh, bands=9):
    t = np.random.default_rng(0).normal(size=(len(transfer_mesh.vertices), bands * bands)).astype(np.float32)
    transfer_mesh["basis_lighting_transfer"] = {"transfer": t.ravel(), "vertices": len(t), "bands": bands,
                                                "rays": RAYS, "scene": "", "shape": "", "seconds": 0.0}
    light = relight.Light("SH", bands, None, np.random.default_rng(1).normal(size=(bands * bands, 3)))
    return best_of(lambda: relight.relight(transfer_mesh, light), 5)


def haar_relight(module, objects):
    """(ms of a relight after a term's edit, ms after a turn of the world) of Haar-baked
    `objects` (the world's model: 128 terms on 6 x 32^2), both after the first relight has built
    what it keeps, as relight_all runs them from the handlers."""
    relight, storage = module("addon.blender.transfer.relight"), module("addon.core.record.storage")
    world = bpy.context.scene.world
    assert bpy.ops.basis_lighting.project_world(method="HAAR", terms=128, face_size="32") == {"FINISHED"}
    blender_scene.select_only(*objects)
    assert bpy.ops.basis_lighting.bake_transfer(sampling="VERTICES", face_size="32") == {"FINISHED"}
    group = world[storage.KEY]

    def edit():
        group["haar_rgb"][0] = group["haar_rgb"][0] * 1.01
        relight.relight_all()
    mapping = blender_scene.with_mapping(world)
    turn = [0.0]

    def rotate():
        turn[0] += 0.01
        mapping.inputs["Rotation"].default_value = (0.0, 0.0, turn[0])
        relight.relight_all()
    return 1e3 * best_of(edit, 5), 1e3 * best_of(rotate, 5)


def chart(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 3.6))
    v, s = [r[0] for r in rows], [r[1] for r in rows]
    ax.plot(v, [r[3] for r in rows], "k:", label="estimate told before (RAYS_PER_S)")
    ax.plot(v, s, "o-", label=f"bake, 3 bands, {RAYS} rays per vertex")
    ax.plot([1e4, 1e5], [5, 60], "rx", markersize=10, label="targets (10 k: 5 s, 100 k: 60 s)")
    ax.set_xscale("log"), ax.set_yscale("log")
    ax.set_xlabel("vertices"), ax.set_ylabel("seconds")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main():
    args = arguments.parse()
    blender_scene.install_extension(tempfile.mkdtemp())
    module = blender_scene.extension_module
    transfer, rays_module, relight = module("addon.blender.transfer.bake"), module("addon.blender.transfer.rays"), \
        module("addon.blender.transfer.relight")
    progress = module("addon.core.progress")
    blender_scene.environment_world(blender_scene.load_bundled("forest"))
    assert bpy.ops.basis_lighting.project_world(bands=3) == {"FINISHED"}
    speeds = casters(transfer, rays_module, monkey())
    rows = [bake(transfer, progress, grid_scene(n)) for n in (3_000, 10_000, 30_000, 100_000)]
    relit = relight_time(relight, grid_scene(100_000)[0].data)
    objects = grid_scene(10_000)
    haar_bake = bake(transfer, progress, objects, basis="HAAR", face_size=32)
    edit_ms, turn_ms = haar_relight(module, objects)
    machine = f"Blender {bpy.app.version_string}, {platform.machine()}, {os.cpu_count()} cores"
    text = ("| ray caster | rays/s |\n|---|---|\n"
            + "".join(f"| {name} | {r / 1e6:.2f} M |\n" for name, r in speeds.items())
            + f"\n| vertices | bake (3 bands, {RAYS} rays) | rays/s overall | peak traced memory |\n|---|---|---|---|\n"
            + "".join(f"| {v} | {s:.2f} s (told {t:.1f} s) | {v * RAYS / s / 1e6:.2f} M | {mb:.0f} MB |\n"
                      for v, s, mb, t in rows)
            + "\nRelight of 100 k vertices at 9 bands "
              f"(L . T and the colour attribute written): {1e3 * relit:.1f} ms.\n\n"
            + f"Haar, {haar_bake[0]} vertices on 6 x 32^2 texels (3,072 rays a vertex, 256 terms kept): bake "
              f"{haar_bake[1]:.1f} s (told {haar_bake[3]:.1f} s before; target 60 s), peak traced memory "
              f"{haar_bake[2]:.0f} MB; relight after a term's edit at k = 128: {edit_ms:.1f} ms (target 20 ms); "
              f"after a turn of the world (the cube resampled, its terms kept again, the unshadowed part summed "
              f"anew): {turn_ms:.1f} ms (target 100 ms).\n\n{machine}.\n")
    with open(os.path.join(args.out, "transfer.md"), "w") as f:
        f.write(text)
    chart(rows, os.path.join(args.out, "transfer.png"))
    print(text)


if __name__ == "__main__":
    main()
