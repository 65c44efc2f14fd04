"""The artist's own materials under the basis lighting (the Materials shading) against Cycles and
EEVEE's own world lighting: spheres wearing the materials of tests/blender/test_materials.py (a
dielectric and a metal at roughness 0.1 and 0.4, a colour-grid texture, a normal map) and public PBR
assets imported with Blender's glTF importer (DamagedHelmet, WaterBottle, BoomBox: tests/assets)
under five bundled HDRIs (two with a sun that holds most of their light), each rendered three
ways: the Materials preview (EEVEE; an asset also with its shadows baked as Bake Shadows bakes
by default: Auto sampling, texels where the vertices are sparser), Cycles (the same material,
the world alone, 256 samples) and EEVEE lighting it by the world itself. Relative RMS over the
subject's pixels against Cycles (and without the 0.1 % furthest off: a sun's glint on the
helmet's visor lands on other pixels in each renderer); and the cost under the first HDRI (a
render costs the same under any world): EEVEE's first render after switching the shading (shader
compilation included) and a second one, the Materials preview against the clay. EEVEE renders an
asset at 256 samples, as many as Cycles': a sun glint smaller than a pixel is under-sampled at 64.
   make bench  (bench/out/materials.md, materials.png and materials_chart.png; docs/ gets them)
   bench/materials.py --hdris sunrise --asset-samples 64 --out DIR  (some HDRIs, the tests' EEVEE samples)
   bench/materials.py --subjects Avocado Corset --out DIR  (assets the preview was not tuned on)
"""
import os
import platform
import sys
import tempfile
import time

os.environ.setdefault("HOME", tempfile.mkdtemp(prefix="basis-lighting-bench-"))
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
import arguments  # noqa: E402
from tests.data import extension_package  # noqa: E402

extension_package()

import bpy  # noqa: E402
import numpy as np  # noqa: E402

from tests.blender import scene as blender_scene  # noqa: E402
from tests.blender.test_materials import (ASSET_PIXEL, ASSETS, imported, normal_mapped, principled,  # noqa: E402
                                          rel_rms_trimmed, textured)
from tests.blender.test_shadows import rel_rms  # noqa: E402

SIZE = 96
HDRIS = ("forest", "sunset", "studio", "sunrise", "city")
MATERIALS = {"dielectric, roughness 0.1": lambda n: principled(n, roughness=0.1),
             "metal, roughness 0.1": lambda n: principled(n, metallic=1.0, roughness=0.1),
             "dielectric, roughness 0.4": lambda n: principled(n, roughness=0.4),
             "metal, roughness 0.4": lambda n: principled(n, metallic=1.0, roughness=0.4),
             "colour-grid texture": textured, "normal map": normal_mapped}
TUNED_ON = ("DamagedHelmet", "WaterBottle", "BoomBox")  # the bench's own; --subjects adds the unseen ones
ASSET_SIZE = 128


def timed_render(path, engine="EEVEE"):
    start = time.perf_counter()
    out = blender_scene.render(path, engine)
    return out, time.perf_counter() - start


def one(folder, hdri, name, make, asset_samples, timed):
    """{kind: (image, mask)}, errors against Cycles, and where `timed` the (first, second) render
    seconds of the clay and of the Materials preview. An asset's pixels are filtered alike by both
    engines (test_materials.ASSET_PIXEL's filter, EEVEE at `asset_samples`: as many as Cycles', or
    EEVEE's own noise counts against it); a sphere's are one sample at the centre."""
    asset = name not in MATERIALS
    sphere = blender_scene.preview_scene(ASSET_SIZE if asset else SIZE)
    scene = bpy.context.scene
    samples, width = (asset_samples, ASSET_PIXEL[1]) if asset else (1, 0.01)
    scene.render.film_transparent, scene.eevee.taa_render_samples = True, samples
    scene.render.filter_size, scene.cycles.filter_width = width, width
    scene.cycles.samples, scene.cycles.use_denoising = 256, False
    before = set(bpy.data.objects)
    if asset:
        shown = make(sphere)
    else:
        sphere.data.materials.append(make(f"{hdri} {name}"))
        shown = [sphere]
    blender_scene.select_only(*shown)
    path = lambda kind: os.path.join(folder, f"{hdri}-{name}-{kind}.exr".replace(" ", "_").replace(",", ""))
    (own, covered), _ = timed_render(path("eevee"))
    (truth, traced), _ = timed_render(path("cycles"), "CYCLES")
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    assert bpy.ops.basis_lighting.preview_shading(shading="DIFFUSE") == {"FINISHED"}
    clay = [timed_render(path(f"clay{k}"))[1] for k in range(2 if timed else 0)]
    assert bpy.ops.basis_lighting.preview_shading(shading="MATERIALS") == {"FINISHED"}
    renders = [timed_render(path(f"preview{k}")) for k in range(2 if timed else 1)]
    (preview, _), cost = renders[0][0], [seconds for _, seconds in renders]
    mask = covered & traced
    images = {"preview": preview, "Cycles": truth, "EEVEE": own}
    if asset:
        assert bpy.ops.basis_lighting.bake_transfer(rays=256) == {"FINISHED"}
        images["baked"] = blender_scene.render(path("baked"))[0]
    want = truth["Combined"][mask][:, :3]
    compared = [k for k in images if k != "Cycles"]
    errors = {k: rel_rms(images[k]["Combined"][mask][:, :3], want) for k in compared}
    errors.update({f"{k} trimmed": rel_rms_trimmed(images[k]["Combined"][mask][:, :3], want) for k in compared})
    for obj in set(bpy.data.objects) - before:  # an asset goes before the next subject
        bpy.data.objects.remove(obj)
    return {k: (v["Combined"][..., :3], mask) for k, v in images.items()}, errors, clay, cost


def picture(shown, path):
    """The pictured material under each HDRI: the preview, Cycles and EEVEE's own side by side."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(len(shown), 3, figsize=(7.5, 2.6 * len(shown)), squeeze=False)
    for row, (hdri, (images, errors)) in zip(axes, shown.items()):
        scale = 0.8 / np.percentile(images["Cycles"][0][images["Cycles"][1]], 95)
        for ax, kind in zip(row, ("preview", "Cycles", "EEVEE")):
            image, mask = images[kind]
            linear = np.clip(np.where(mask[..., None], image * scale, 1.0), 0.0, 1.0)
            ax.imshow(np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * linear ** (1 / 2.4) - 0.055))
            label = {"preview": "Materials preview", "Cycles": "Cycles (256 samples)", "EEVEE": "EEVEE's own"}[kind]
            ax.set_title(f"{hdri}: {label}" + (f"\n{100 * errors[kind]:.1f} % RMS" if kind in errors else "\n"),
                         fontsize=8)
            ax.set_xticks([]), ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def chart(rows, path):
    """Each asset's relative RMS under each HDRI, the preview, baked and EEVEE's own side by side:
    plain above, without the worst 0.1 % below (log scale: EEVEE's own spans 10-1400 %)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    assets = [(h, n, e) for h, n, e in rows if n not in MATERIALS]
    x = np.arange(len(assets))
    fig, axes = plt.subplots(2, 1, figsize=(10, 5.5), sharex=True)
    for ax, suffix in zip(axes, ("", " trimmed")):
        for k, (kind, label) in enumerate((("preview", "Materials preview"), ("baked", "shadows baked"),
                                           ("EEVEE", "EEVEE's own"))):
            ax.bar(x + (k - 1) * 0.27, [100 * e[kind + suffix] for _, _, e in assets], 0.27, label=label)
        ax.set_yscale("log")
        ax.yaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
        ax.yaxis.set_minor_formatter(matplotlib.ticker.FuncFormatter(  # 2 and 5 of each decade
            lambda v, _: f"{v:g}" if f"{v:.0e}"[0] in "25" else ""))
        ax.tick_params(axis="y", which="both", labelsize=7)
        ax.set_ylabel("RMS against Cycles, %" + ("\nwithout the worst 0.1 %" if suffix else ""), fontsize=8)
        ax.grid(axis="y", which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[1].set_xticks(x, [f"{n.split(' ')[0]}, {h}" for h, n, _ in assets], fontsize=7, rotation=35, ha="right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def cell(errors, kind):
    """A table cell: the plain relative RMS and, in brackets, without the 0.1 % furthest off."""
    if kind not in errors:
        return "–"
    return f"{100 * errors[kind]:.1f} % ({100 * errors[kind + ' trimmed']:.1f} %)"


def main():
    args = arguments.parse(("--hdris", dict(nargs="+", choices=HDRIS, default=HDRIS)),
                           ("--subjects", dict(nargs="+", choices=("spheres", *ASSETS),
                                               default=("spheres", *TUNED_ON))),
                           ("--asset-samples", dict(type=int, default=256)))
    subjects = {**(MATERIALS if "spheres" in args.subjects else {}),
                **{f"{name} (glTF import)": imported(name) for name in ASSETS if name in args.subjects}}
    pictured = next((name for name in subjects if name not in MATERIALS), next(iter(subjects)))
    blender_scene.install_extension(tempfile.mkdtemp())
    folder = tempfile.mkdtemp(prefix="basis-lighting-materials-")
    rows, shown, costs = [], {}, []
    for hdri in args.hdris:
        blender_scene.environment_world(blender_scene.load_bundled(hdri), name=f"Materials {hdri}")
        assert bpy.ops.basis_lighting.project_world(method="SH", bands=7, specular=True) == {"FINISHED"}
        timed = hdri == args.hdris[0]
        for name, make in subjects.items():
            images, errors, clay, cost = one(folder, hdri, name, make, args.asset_samples, timed)
            rows.append((hdri, name, errors))
            if timed:
                costs.append((clay, cost))
            if name == pictured:
                shown[hdri] = (images, errors)
            print(hdri, name, errors, clay, cost, flush=True)
    picture(shown, os.path.join(args.out, "materials.png"))
    chart(rows, os.path.join(args.out, "materials_chart.png"))
    mean = lambda k, j: np.mean([c[k][j] for c in costs])
    machine = f"Blender {bpy.app.version_string}, {platform.machine()}, {os.cpu_count()} cores, EEVEE on the CPU's GL"
    text = (f"Spheres at {SIZE} px (one sample at each pixel's centre) and the assets at {ASSET_SIZE} px (each "
            f"pixel filtered alike: EEVEE {args.asset_samples} samples, both engines' {ASSET_PIXEL[1]}-pixel filter), "
            "the world projected at SH 7 bands with Specular; relative RMS against Cycles over the subject's pixels, "
            "and in brackets without the 0.1 % of pixels furthest off (a sun's glint on the helmet's visor lands on "
            "other pixels in each renderer, and those few pixels then carry most of the plain RMS):\n\n"
            "| HDRI | subject | Materials preview | shadows baked | EEVEE's own |\n|---|---|---|---|---|\n"
            + "".join(f"| {h} | {n} | {cell(e, 'preview')} | {cell(e, 'baked')} | {cell(e, 'EEVEE')} |\n"
                      for h, n, e in rows)
            + "\n![Each asset's RMS against Cycles under each HDRI](materials_chart.png)\n"
            + f"\n![{pictured} under each HDRI](materials.png)\n\nCost, the mean of the {len(costs)} subjects "
              f"under {args.hdris[0]}: the first render after switching the shading (its shaders compiled) and the "
              "next one:\n\n"
              "| preview | first render | next render |\n|---|---|---|\n"
            + f"| clay (Diffuse) | {mean(0, 0):.2f} s | {mean(0, 1):.2f} s |\n"
            + f"| Materials | {mean(1, 0):.2f} s | {mean(1, 1):.2f} s |\n\n{machine}.\n")
    with open(os.path.join(args.out, "materials.md"), "w") as f:
        f.write(text)
    print(text)


if __name__ == "__main__":
    main()
