"""Shadows: SH against Haar, by stored lighting numbers (3 n^2 for SH, 4 k for Haar: an index and
RGB per term).

At the vertices: the issue's test scene (a plane, a sphere resting on it, a subdivided monkey;
13,289 vertices) under every bundled HDRI, one Auto bake each (one ray a texel of 6 x 32^2:
Haar transfer of 256 terms a vertex, and SH up to 16 bands of the same visibility), against the
dense reference (2048 texel lights, each a shadow ray); and the same vertices unshadowed.

Against Cycles: a sphere on a finely divided floor under sunrise and a Sky Texture's half-degree
sun, the EEVEE preview at a few sizes of each against Cycles' Diffuse Direct (256 samples).

Then the crossovers: the fewest stored numbers each basis needs for 5 % and 2 % RMS, and the
bake time and size of each.   make bench  (bench/out/shadows.{md,png}, docs/shadows.{md,png})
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
from tests.data import bundled_hdris, extension_package  # noqa: E402

extension_package()

import bpy  # noqa: E402
import numpy as np  # noqa: E402

from tests.blender import scene as blender_scene  # noqa: E402
from tests.blender.test_haar_shadows import penumbra_metrics, sharp_scene, sky_world  # noqa: E402
from tests.blender.test_shadows import white_diffuse  # noqa: E402

BANDS = 16
FACE = 32
PREVIEWS = {"SH": (3, 9, 13, 16), "HAAR": (32, 128, 256, 1024)}


def numbers(method, size):
    return 3 * size * size if method == "SH" else 4 * size


def at_vertices(module, hdri):
    """{(method, size): shadowed rel RMS} at the test scene's vertices, and {bands: unshadowed}."""
    transfer, projecting, progress = (module(f"addon.{m}") for m in ("blender.transfer", "blender.projecting",
                                                                       "core.progress"))
    choose, reference, sh_transfer = (module(f"addon.core.transfer.{m}") for m in ("choose", "reference", "sh"))
    world, objects = blender_scene.shadow_scene(hdri, f"Chart {hdri}")
    assert bpy.ops.basis_lighting.project_world(method="SH", bands=3) == {"FINISHED"}
    bake = transfer.Bake(bpy.context.scene, list(objects), reading=projecting.read(world), tolerance=0.0,
                         max_bands=BANDS, basis="AUTO", face_size=FACE)
    progress.drain(bake.steps())
    shadowed = {(k.split()[0], int(k.split()[1])): e["rel_rms"] for k, e in bake.choice.errors.items()}
    (dirs, power), coeffs, _ = bake.lighting()
    normals = np.concatenate([g.normals for _, g in bake.targets])
    never = lambda origins, directions: np.zeros(len(origins), bool)
    truth = progress.drain(reference.shadowed(np.zeros_like(normals), normals, never, dirs, power))
    open_sky = choose.choose(sh_transfer.unshadowed(normals, BANDS), coeffs, truth, 0.0)
    return shadowed, {n: e["rel_rms"] for n, e in open_sky.errors.items()}, bake.seconds


def against_cycles(module, name, out):
    """{(method, size): (rel RMS, edge rel RMS, gradient ratio)} of EEVEE previews against Cycles,
    with the bake seconds of each basis."""
    world, objects = sharp_scene("forest" if name == "sky" else name, f"Cycles {name}")
    if name == "sky":
        sky_world(world)
    white_diffuse(objects)
    truth, traced = blender_scene.render(os.path.join(out, f"shadows_{name}_cycles.exr"), "CYCLES", ("Diffuse Direct",))
    t = truth["Diffuse Direct"]
    grad = np.hypot(*np.gradient(t @ np.array([0.2126, 0.7152, 0.0722])))
    result, seconds = {}, {}
    for method, sizes in PREVIEWS.items():
        for size in sizes:
            setting = dict(method="SH", bands=size) if method == "SH" else dict(method="HAAR", terms=size,
                                                                                 face_size=str(FACE))
            assert bpy.ops.basis_lighting.project_world(**setting) == {"FINISHED"}
            if method == "SH" or size == sizes[0]:  # Haar: one bake serves every k
                blender_scene.select_only(*objects)
                t0 = time.perf_counter()
                assert bpy.ops.basis_lighting.bake_transfer(sampling="VERTICES", face_size=str(FACE)) == {"FINISHED"}
                seconds[(method, size)] = time.perf_counter() - t0
            for slot in (s for obj in objects for s in obj.material_slots):
                slot.material = None
            assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
            preview, covered = blender_scene.render(os.path.join(out, f"shadows_{name}_{method}{size}.exr"))
            mask = covered & traced
            edge = mask & (grad > np.quantile(grad[mask], 0.9))
            result[(method, size)] = penumbra_metrics(preview["Combined"][..., :3], t, mask, edge)
            white_diffuse(objects)
    return result, seconds


def fewest(errors, method, tolerance):
    met = [numbers(m, s) for (m, s), e in errors.items() if m == method and e <= tolerance]
    return min(met) if met else None


def crossover_rows(rows):
    lines = []
    for name, shadowed, _, _ in rows:
        cells = []
        for tol in (0.05, 0.02):
            sh, haar = fewest(shadowed, "SH", tol), fewest(shadowed, "HAAR", tol)
            ratio = f"{sh / haar:.1f}x" if sh and haar else "-"
            cells += [str(sh) if sh else f"> {numbers('SH', BANDS)}", str(haar) if haar else "> 4096", ratio]
        lines.append(f"| {name} | " + " | ".join(cells) + " |\n")
    return lines


def chart(rows, cycles, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.4))
    for (name, shadowed, _, _), colour in zip(rows, plt.cm.tab10.colors):
        for method, style in (("SH", "o-"), ("HAAR", "s--")):
            keys = sorted(k for k in shadowed if k[0] == method)
            ax.plot([numbers(*k) for k in keys], [100 * shadowed[k] for k in keys], style, color=colour, markersize=3,
                    label=name if method == "SH" else None)
    for a in (ax, bx):
        a.axhline(5, color="grey", lw=0.8), a.axhline(2, color="grey", lw=0.8, ls=":")
        a.set_xscale("log"), a.set_yscale("log"), a.grid(True, which="both", alpha=0.3)
        a.set_xlabel("stored lighting numbers (SH 3n², Haar 4k)")
    ax.set_ylabel("relative RMS error, %")
    ax.set_title("test scene, at the vertices against the dense reference\nsolid: SH 1-16 bands; dashed: Haar k 8-1024",
                 fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    for (name, result), colour in zip(cycles.items(), ("tab:orange", "tab:blue")):
        for method, style in (("SH", "o-"), ("HAAR", "s--")):
            keys = [(method, s) for s in PREVIEWS[method]]
            bx.plot([numbers(*k) for k in keys], [100 * result[k][0] for k in keys], style, color=colour,
                    label=f"{name} {method}")
            bx.plot([numbers(*k) for k in keys], [100 * result[k][1] for k in keys], style, color=colour, alpha=0.35)
    bx.set_title("sphere on a fine floor, EEVEE preview against Cycles\nopaque: all pixels; faint: the shadow's edge",
                 fontsize=9)
    bx.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def side_by_side(out, name, path):
    """The half-degree sun's shadow as the previews at about 512 stored numbers and Cycles show
    it: one exposure for all three, sRGB-encoded."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    panels = (("SH13", "SH, 13 bands (507 numbers)"), ("HAAR128", "Haar, 128 terms (512 numbers)"),
              ("cycles", "Cycles, Diffuse Direct"))
    images = []
    for key, _ in panels:
        parts = blender_scene.read_parts(os.path.join(out, f"shadows_{name}_{key}.exr"))
        names = {"Diffuse Direct", blender_scene.SHORT_PASS_NAMES["Diffuse Direct"]} if key == "cycles" else {"Combined"}
        keys = sorted((k for k in parts if k.split(".")[-2] in names and k[-1] in "RGB"), key=lambda k: "RGB".find(k[-1]))
        images.append(np.stack([parts[k] for k in keys], -1))
    scale = 0.8 / np.percentile(images[-1], 95)
    fig, axes = plt.subplots(1, 3, figsize=(9, 3.3))
    for ax, image, (_, title) in zip(axes, images, panels):
        linear = np.clip(image * scale, 0.0, 1.0)
        ax.imshow(np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * linear ** (1 / 2.4) - 0.055),
                  interpolation="nearest")
        ax.set_title(title, fontsize=9), ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main():
    args = arguments.parse()
    blender_scene.install_extension(tempfile.mkdtemp())
    module = blender_scene.extension_module
    rows = [(name, *at_vertices(module, name)) for name in sorted(bundled_hdris())]
    cycles, bakes = {}, {}
    for name in ("sunrise", "sky"):
        cycles[name], bakes[name] = against_cycles(module, name, args.out)
    sh_sizes = (1, 2, 3, 5, 9, 13, 16)
    haar_sizes = (8, 32, 128, 256, 1024)
    head = ("| HDRI | " + " | ".join(f"SH {n} ({numbers('SH', n)})" for n in sh_sizes) + " | "
            + " | ".join(f"Haar {k} ({numbers('HAAR', k)})" for k in haar_sizes) + " | SH 3 open sky |\n")
    table = head + "|---" * (len(sh_sizes) + len(haar_sizes) + 2) + "|\n" + "".join(
        f"| {name} | " + " | ".join(f"{100 * s[('SH', n)]:.1f} %" for n in sh_sizes) + " | "
        + " | ".join(f"{100 * s[('HAAR', k)]:.1f} %" for k in haar_sizes) + f" | {100 * o[3]:.2f} % |\n"
        for name, s, o, _ in rows)
    cross = ("| HDRI | SH for 5 % | Haar for 5 % | SH / Haar | SH for 2 % | Haar for 2 % | SH / Haar |\n"
             "|---|---|---|---|---|---|---|\n" + "".join(crossover_rows(rows)))
    keys = [(m, s) for m in PREVIEWS for s in PREVIEWS[m]]
    cyc = ("| scene | " + " | ".join(f"{m.replace('HAAR', 'Haar')} {s} ({numbers(m, s)})" for m, s in keys) + " |\n"
           + "|---" * (len(keys) + 1) + "|\n" + "".join(
               f"| {name} RMS / edge / sharpness | " + " | ".join(
                   f"{100 * r[k][0]:.1f} / {100 * r[k][1]:.1f} % / {r[k][2]:.2f}" for k in keys) + " |\n"
               for name, r in cycles.items()))
    bake_text = "".join(f"- {name}: " + ", ".join(f"{m.replace('HAAR', 'Haar')} {s}: {sec:.1f} s"
                                                  for (m, s), sec in sorted(secs.items())) + "\n"
                        for name, secs in bakes.items())
    text = ("Shadowed diffuse at the test scene's 13,289 vertices, relative RMS against the dense reference, by "
            "stored lighting numbers (in brackets); the last column is the same vertices unshadowed at 3 bands. "
            f"One bake per HDRI (6 x {FACE}^2 texels, 256 Haar terms a vertex: 1,036 bytes; SH n^2 x 4 bytes).\n\n"
            + table + "\nFewest stored lighting numbers that meet 5 % and 2 % RMS at the vertices:\n\n" + cross
            + "\nEEVEE preview against Cycles Diffuse Direct (256 samples; its noise is about 1.5 % RMS): sphere on a "
              "1.6 x 1.6 floor of 97 x 97 vertices; RMS over the covered pixels, over the shadow's edge (the 10 % of "
              "pixels where Cycles' gradient is largest), and the edge's mean gradient over Cycles' (1 = as sharp):\n\n"
            + cyc + "\nBake seconds of that scene (9,891 vertices; SH 256 cosine rays a vertex, Haar one ray a texel):\n\n"
            + bake_text + "\nAuto bake of the test scene (one texel bake, SH and Haar of it, the reference): "
            + ", ".join(f"{name} {sec:.0f} s" for name, _, _, sec in rows)
            + f".\n\nBlender {bpy.app.version_string}, {platform.machine()}, {os.cpu_count()} cores.\n")
    with open(os.path.join(args.out, "shadows.md"), "w") as f:
        f.write(text)
    chart(rows, cycles, os.path.join(args.out, "shadows.png"))
    side_by_side(args.out, "sky", os.path.join(args.out, "shadows_sun.png"))
    print(text)


if __name__ == "__main__":
    main()
