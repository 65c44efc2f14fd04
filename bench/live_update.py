"""Drivers against VIEW_LAYER Attribute nodes as the node group's live coefficient source.

Builds the shipped (driver) group, derives an Attribute variant from it (each driven constant
replaced by an Attribute node reading a flat, pre-scaled World property), and measures both in
one process: node count, EEVEE first render (shader compile), a second render, and an edit of
one coefficient followed by a render.   make bench  (writes bench/out/live_update.md)
"""
import os
import platform
import sys
import tempfile
import time

os.environ.setdefault("HOME", tempfile.mkdtemp(prefix="basis-lighting-bench-"))
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

sys.path.insert(0, ROOT)
import arguments  # noqa: E402  (the script's own folder, bench/, is on sys.path)
from tests.data import extension_package  # noqa: E402

extension_package()  # the repository as the package basis_lighting

import bpy  # noqa: E402
import numpy as np  # noqa: E402

from tests.blender import scene as blender_scene  # noqa: E402
from basis_lighting.addon.core.basis import shader_program  # noqa: E402


BANDS = (3, 5, 9)
# With 18 (5 bands) or 48 (9 bands) layer attributes the attribute variant's first EEVEE render
# did not finish within 5 minutes on this machine, where the driver group takes 2.5 s: seen by
# hand, and left out so that the benchmark finishes.
ATTRIBUTE_BANDS = (3,)


def timed_render(path):
    t0 = time.perf_counter()
    passes, mask = blender_scene.render(path)
    return time.perf_counter() - t0, passes["Combined"][mask]


def attribute_variant(tree, world, bands):
    variant = tree.copy()
    variant.name = "Basis Lighting SH (attributes)"
    variant.animation_data_clear()
    for index, _, k in shader_program.build(bands).terms:
        node = next(n for n in variant.nodes if n.label == f"L{index}")
        attr = variant.nodes.new("ShaderNodeAttribute")
        attr.attribute_type, attr.attribute_name = "VIEW_LAYER", f"basis_lighting_sh_{index}"
        variant.links.new(attr.outputs["Vector"], node.inputs[0])
        world[attr.attribute_name] = [k * v for v in world["basis_lighting"]["sh"][3 * index : 3 * index + 3]]
    world.update_tag()
    return variant


def measure(label, material, edit, out_dir):
    sphere = next(o for o in bpy.context.scene.objects if o.type == "MESH")
    sphere.material_slots[0].material = material
    first, before = timed_render(os.path.join(out_dir, f"{label}-1.exr"))
    second, _ = timed_render(os.path.join(out_dir, f"{label}-2.exr"))
    t0 = time.perf_counter()
    edit()
    _, after = timed_render(os.path.join(out_dir, f"{label}-3.exr"))
    edit_time = time.perf_counter() - t0
    changed = float(np.median(after[:, 0] / before[:, 0]))
    return first, second, edit_time, changed


def main():
    args = arguments.parse()
    blender_scene.install_extension(tempfile.mkdtemp())
    rows = []
    for bands in BANDS:
        world = blender_scene.environment_world(blender_scene.load_bundled("forest"))
        bpy.ops.basis_lighting.project_world(bands=bands)
        blender_scene.preview_scene()
        bpy.context.scene.eevee.taa_render_samples = 1
        bpy.ops.basis_lighting.add_preview()
        shipped = blender_scene.preview_material(world)
        tree = blender_scene.model_group(world)
        variant_tree = attribute_variant(tree, world, bands)
        variant = shipped.copy()
        next(n for n in variant.node_tree.nodes if n.type == "GROUP").node_tree = variant_tree
        sphere = next(o for o in bpy.context.scene.objects if o.type == "MESH")
        sphere.material_slots[0].material = bpy.data.materials.new("warm-up")
        blender_scene.render(os.path.join(args.out, "warmup.exr"))  # engine start-up, not our shaders

        def edit_contract():  # what a user or script edits: the contract's array
            values = list(world["basis_lighting"]["sh"])
            values[0] *= 2.0
            world["basis_lighting"]["sh"] = values
            world.update_tag()

        def edit_flat():  # the attribute variant only follows its own flat copies
            world["basis_lighting_sh_0"] = [2.0 * world["basis_lighting_sh_0"][0]] + list(world["basis_lighting_sh_0"][1:])
            world.update_tag()

        variants = [("drivers", shipped, edit_contract)]
        if bands in ATTRIBUTE_BANDS:
            variants.append(("attributes", variant, edit_flat))
        for label, material, edit in variants:
            nodes = len(tree.nodes) if label == "drivers" else len(variant_tree.nodes)
            first, second, edit_time, changed = measure(f"{label}-{bands}", material, edit, args.out)
            rows.append((bands, label, nodes, first, second, edit_time, changed))
            print(rows[-1], flush=True)
    header = ("| bands | coefficients from | nodes | first render (compile) | second render "
              "| edit + render | red after doubling L00 |\n|---|---|---|---|---|---|---|\n")
    table = "".join(f"| {b} | {lbl} | {n} | {f:.2f} s | {s:.2f} s | {e:.2f} s | x{c:.2f} |\n"
                    for b, lbl, n, f, s, e, c in rows)
    note = (f"\nEEVEE on the CPU (Mesa llvmpipe), 96 x 96 px, 1 sample; {platform.machine()}, "
            f"{os.cpu_count()} cores. Drivers read the contract's array directly; the attribute "
            "variant reads flat pre-scaled copies that something (a handler) must keep in sync. "
            f"The attribute variant hung EEVEE at 5 and 9 bands, so it is measured at {ATTRIBUTE_BANDS} only.\n")
    with open(os.path.join(args.out, "live_update.md"), "w") as f:
        f.write(header + table + note)
    print("\n" + header + table + note)


if __name__ == "__main__":
    main()
