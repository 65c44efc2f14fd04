"""Every kind of world: time to read it (a Cycles render where the node tree needs one), time to
project it (SH 3 bands with the error estimate), and how far the rendered image's irradiance is
from that of a render 4x finer per axis with the same sun refinement.   make bench  (bench/out/worlds.md)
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
import arguments  # noqa: E402  (the script's own folder, bench/, is on sys.path)
from tests.data import extension_package  # noqa: E402

extension_package()  # the repository as the package basis_lighting

import bpy  # noqa: E402

from basis_lighting.addon.blender import evaluate, versions  # noqa: E402
from basis_lighting.addon.blender import world as world_io  # noqa: E402
from basis_lighting.addon.core.image import sphere  # noqa: E402
from basis_lighting.addon.core.model import choose, metrics, reference  # noqa: E402
from basis_lighting.addon.core.model.settings import DEFAULTS  # noqa: E402
from tests.blender.scene import load_bundled  # noqa: E402

FINER = 4  # the check render's width over the default


def new_world(name):
    world = bpy.data.worlds.new(name)
    versions.node_tree(world)
    return world, world.node_tree, world.node_tree.nodes["Background"]


def environment(tree, image):
    node = tree.nodes.new("ShaderNodeTexEnvironment")
    node.image = load_bundled(image)
    return node


def plain():
    world, _, background = new_world("plain colour")
    background.inputs["Color"].default_value = (0.2, 0.3, 0.4, 1.0)
    return world


def hdri():
    world, tree, background = new_world("HDRI (forest)")
    tree.links.new(environment(tree, "forest").outputs["Color"], background.inputs["Color"])
    return world


def graded():
    world, tree, background = new_world("HDRI through Gamma")
    gamma = tree.nodes.new("ShaderNodeGamma")
    tree.links.new(environment(tree, "forest").outputs["Color"], gamma.inputs["Color"])
    tree.links.new(gamma.outputs[0], background.inputs["Color"])
    return world


def mixed():
    world, tree, background = new_world("two HDRIs mixed")
    mix = tree.nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    tree.links.new(environment(tree, "forest").outputs["Color"], mix.inputs["A"])
    tree.links.new(environment(tree, "sunset").outputs["Color"], mix.inputs["B"])
    tree.links.new(mix.outputs["Result"], background.inputs["Color"])
    return world


def backplate():
    world, tree, background = new_world("Light Path backplate")
    plate, shader, path = (tree.nodes.new(t) for t in ("ShaderNodeBackground", "ShaderNodeMixShader",
                                                       "ShaderNodeLightPath"))
    tree.links.new(environment(tree, "forest").outputs["Color"], background.inputs["Color"])
    tree.links.new(environment(tree, "city").outputs["Color"], plate.inputs["Color"])
    tree.links.new(path.outputs["Is Camera Ray"], shader.inputs["Fac"])
    tree.links.new(background.outputs[0], shader.inputs[1])
    tree.links.new(plate.outputs[0], shader.inputs[2])
    tree.links.new(shader.outputs[0], tree.nodes["World Output"].inputs["Surface"])
    return world


def sky(kind):
    def build():
        world, tree, background = new_world(f"Sky Texture {kind}")
        node = tree.nodes.new("ShaderNodeTexSky")
        node.sky_type = kind
        node.sun_elevation = math.radians(25)
        tree.links.new(node.outputs[0], background.inputs["Color"])
        background.inputs["Strength"].default_value = 0.1
        return world
    return build


def measure(world, normals):
    t0 = time.perf_counter()
    light = world_io.read_world(world)
    read = time.perf_counter() - t0
    params = dict(DEFAULTS, method="SH", bands=3, auto=False)
    t0 = time.perf_counter()
    choose.project(params, light.pixels, light.layout, light.strength, light.image_from_world, light.image_name)
    project = time.perf_counter() - t0
    if not light.render_s:
        return read, project, None
    fine = evaluate.radiance(world, FINER * evaluate.WIDTH)[0]
    e = [reference.reference(rgb, "EQUIRECTANGULAR", normals=normals)[1] for rgb in (light.pixels, fine)]
    return read, project, metrics.errors(*e)["rel_rms"]


def main():
    args = arguments.parse()
    kinds = [i.identifier for i in bpy.types.ShaderNodeTexSky.bl_rna.properties["sky_type"].enum_items]
    builders = [plain, hdri, graded, mixed, backplate] + [sky(k) for k in kinds]
    normals = sphere.fibonacci(400)
    warm_up = plain()
    evaluate.radiance(warm_up)  # Cycles' first start (kernels), not a world's cost
    bpy.data.worlds.remove(warm_up)
    rows = []
    for build in builders:
        world = build()
        rows.append((world.name, world_io.source(world)) + measure(world, normals))
        print(rows[-1], flush=True)
    header = ("| world | read as | read (render) | project SH 3 | rendered vs 4x finer (irradiance rel RMS) |\n"
              "|---|---|---|---|---|\n")
    table = "".join(f"| {name} | {how} | {read:.2f} s | {proj:.3f} s | "
                    f"{'exact read' if err is None else f'{100 * err:.2f} %'} |\n"
                    for name, how, read, proj, err in rows)
    note = (f"\nBlender {bpy.app.version_string}, Cycles on the CPU; {platform.machine()}, {os.cpu_count()} cores. "
            f"A rendered world is {evaluate.WIDTH} x {evaluate.WIDTH // 2} at {evaluate.SAMPLES} box-filtered samples "
            f"per pixel, with the pixels holding over {evaluate.HOT_SHARE:g} of the energy (and any Sky Texture's "
            f"sun disc) rendered again {evaluate.REFINE}x finer at {evaluate.REFINE_SAMPLES} samples; "
            f"the check render is {FINER * evaluate.WIDTH} wide, refined the same way. "
            "Irradiance at 400 Fibonacci normals.\n")
    with open(os.path.join(args.out, "worlds.md"), "w") as f:
        f.write(header + table + note)
    print("\n" + header + table + note)


if __name__ == "__main__":
    main()
