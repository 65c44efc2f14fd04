"""What the render's own Auto Update costs per frame of an animation render (Blender's
render_pre handler, headless): a world with nothing changed, a keyframed strength (live in the
node group, never projected), and a keyframed Sky Texture (projected again each frame, its
Cycles render in a process of its own). Each against one EEVEE render of the 32 x 32 preview
sphere in the same process.   make bench  (writes bench/out/frames.md)
"""
import math
import os
import platform
import sys
import tempfile
import time

os.environ.setdefault("HOME", tempfile.mkdtemp(prefix="basis-lighting-bench-"))
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

sys.path.insert(0, ROOT)
from tests.data import extension_package  # noqa: E402

extension_package()  # the repository as the package basis_lighting

import bpy  # noqa: E402

import arguments  # noqa: E402
from timing import best_of  # noqa: E402
from tests.blender import scene as blender_scene  # noqa: E402


def keyed(socket_or_node, path, values):
    for frame, value in values:
        setattr(socket_or_node, path, value)
        socket_or_node.keyframe_insert(path, frame=frame)


def per_frame(updater, frames):
    """Seconds per frame of the render's flush over `frames` frames, and the projections it started."""
    scene, started = bpy.context.scene, updater.started[0]
    t0 = time.perf_counter()
    for frame in range(1, frames + 1):
        scene.frame_current = frame
        updater._before_render(scene)
    return (time.perf_counter() - t0) / frames, updater.started[0] - started


def main():
    args = arguments.parse()
    blender_scene.install_extension(tempfile.mkdtemp())
    updater = blender_scene.extension_module("addon.blender.auto_update")
    world = blender_scene.environment_world(blender_scene.load_bundled("forest"), rotation=(0.0, 0.0, 0.3))
    assert bpy.ops.basis_lighting.project_world(bands=5) == {"FINISHED"}
    blender_scene.preview_scene(32)
    bpy.context.scene.eevee.taa_render_samples = 1
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    path = os.path.join(args.out, "frame.exr")
    render = best_of(lambda: blender_scene.render(path))
    rows = [("nothing changed (forest, SH 5)", *per_frame(updater, 24))]
    background = world.node_tree.nodes["Background"]
    keyed(background.inputs["Strength"], "default_value", ((1, 1.0), (24, 3.0)))
    rows.append(("keyframed strength", *per_frame(updater, 24)))
    tree = world.node_tree
    sky = tree.nodes.new("ShaderNodeTexSky")
    tree.links.new(sky.outputs["Color"], background.inputs["Color"])
    keyed(sky, "sun_elevation", ((1, math.radians(-2)), (24, math.radians(20))))
    bpy.context.scene.frame_current = 1
    assert bpy.ops.basis_lighting.project_world(bands=3) == {"FINISHED"}
    rows.append(("keyframed Sky Texture (SH 3)", *per_frame(updater, 6)))
    header = ("| world | flush per frame | × one EEVEE render | projections |\n"
              "|---|---|---|---|\n")
    table = "".join(f"| {label} | {1e3 * s:.2f} ms | {s / render:.3g} | {n} |\n" for label, s, n in rows)
    note = (f"\nOne EEVEE render of the 32 x 32 preview sphere (1 sample, Mesa llvmpipe): {render:.2f} s. "
            f"Blender {bpy.app.version_string}, {platform.machine()}, {os.cpu_count()} cores.\n")
    with open(os.path.join(args.out, "frames.md"), "w") as f:
        f.write(header + table + note)
    print(header + table + note)


if __name__ == "__main__":
    main()
