"""Why this extension: EEVEE's own world lighting against the preview, on a white diffuse sphere.

For every bundled HDRI, the same white Lambert sphere rendered four ways: EEVEE lit by the world
itself (no extension), the EEVEE preview at 3 SH bands and at Auto (1 % tolerance), and Cycles'
Diffuse Direct (256 samples) as the picture of the truth. Errors are relative RMS over the
sphere's pixels against the brute-force integral of the HDRI at each pixel's rendered normal
(exact, and free of Cycles' noise, which is given beside them).
   make bench  (bench/out/eevee.{md,png}, eevee_spheres.png; docs/ gets the charts)
"""
import math
import os
import platform
import sys
import tempfile

os.environ.setdefault("HOME", tempfile.mkdtemp(prefix="basis-lighting-bench-"))
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
import arguments  # noqa: E402  (the script's own folder, bench/, is on sys.path)
from tests.data import bundled_hdris, extension_package, read_exr  # noqa: E402

extension_package()

import bpy  # noqa: E402
import numpy as np  # noqa: E402

from basis_lighting.addon.core.basis import irradiance  # noqa: E402
from basis_lighting.addon.core.image import pixels as px  # noqa: E402
from basis_lighting.addon.core.image import sphere, viewable  # noqa: E402
from basis_lighting.addon.core.model import metrics  # noqa: E402
from tests.blender import scene as blender_scene  # noqa: E402

SIZE = 128  # pixels across the render: the sphere covers about 10k of them
KINDS = ("EEVEE", "preview 3 bands", "preview Auto", "Cycles")
PICTURED = "forest"
PICTURED_RANGE = 0.2  # the error maps' colour range: EEVEE's errors saturate, the preview's stay readable


def sky(hdri):
    """The HDRI as brute_force takes it (pixel directions, radiance, solid angles), read once."""
    img = np.maximum(np.nan_to_num(read_exr(hdri)), 0.0)
    dirs, weights = sphere.equirect_grid(*img.shape[:2])
    return dirs.reshape(-1, 3), img, weights


def renders(name, hdri, out):
    """{kind: (image (H, W, 3), mask, relative error map, rel RMS)} and the Auto model's words."""
    blender_scene.clear_scene()
    blender_scene.environment_world(blender_scene.load_bundled(name), name=f"EEVEE {name}")
    blender_scene.white_diffuse_sphere()
    bpy.context.scene.render.resolution_x = bpy.context.scene.render.resolution_y = SIZE
    shots = {"EEVEE": blender_scene.render(os.path.join(out, f"eevee_{name}_world.exr")),
             "Cycles": blender_scene.render(os.path.join(out, f"eevee_{name}_cycles.exr"), "CYCLES",
                                            ("Diffuse Direct",))}
    assert bpy.ops.basis_lighting.project_world(bands=3) == {"FINISHED"}
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    shots["preview 3 bands"] = blender_scene.render(os.path.join(out, f"eevee_{name}_sh3.exr"))
    assert bpy.ops.basis_lighting.project_world(method="AUTO", tolerance=0.01) == {"FINISHED"}
    shots["preview Auto"] = blender_scene.render(os.path.join(out, f"eevee_{name}_auto.exr"))
    model = blender_scene.extension_module("addon.core.record.storage").describe(
        bpy.context.scene.world["basis_lighting"].to_dict())
    result, light = {}, sky(hdri)
    for kind in KINDS:
        passes, mask = shots[kind]
        image = passes["Diffuse Direct" if kind == "Cycles" else "Combined"][..., :3].astype(np.float64)
        truth = np.zeros_like(image)
        normals = blender_scene.unit(passes["Normal"][mask].astype(np.float64))
        truth[mask] = irradiance.brute_force(*light, normals) / math.pi
        lum = truth @ px.LUMINANCE
        error = np.where(mask, (image - truth) @ px.LUMINANCE / np.maximum(lum, 1e-9), 0.0)
        result[kind] = (image, mask, error, metrics.errors(image[mask], truth[mask])["rel_rms"])
    return result, model


def spheres_picture(result, model, path):
    """EEVEE, the Auto preview and Cycles side by side in one exposure, and below them EEVEE's and
    the preview's error against the brute-force truth in the same blue-white-red colour map."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    shown = ("EEVEE", "preview Auto", "Cycles")
    scale = 0.8 / np.percentile(result["Cycles"][0][result["Cycles"][1]], 95)
    fig, axes = plt.subplots(2, 3, figsize=(9, 6.4))
    for ax, kind in zip(axes[0], shown):
        image, mask, _, rms = result[kind]
        linear = np.clip(np.where(mask[..., None], image * scale, 1.0), 0.0, 1.0)
        ax.imshow(np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * linear ** (1 / 2.4) - 0.055))
        title = {"EEVEE": "EEVEE's own world lighting", "preview Auto": f"Basis Lighting preview\n({model})",
                 "Cycles": "Cycles (the truth, 256 samples)"}[kind]
        ax.set_title(f"{title}\n{100 * rms:.1f} % RMS", fontsize=8)
    for ax, kind in zip(axes[1], shown[:2]):
        _, mask, error, rms = result[kind]
        colours = viewable.diverging(error, PICTURED_RANGE)
        ax.imshow(np.where(mask[..., None], colours, 255))
        ax.set_title(f"{kind}: error, {viewable.range_text(PICTURED_RANGE)}\nblue too dark, red too bright", fontsize=8)
    axes[1][2].axis("off")
    axes[1][2].text(0.0, 0.5, "\n".join(f"{kind}: {100 * result[kind][3]:.2f} % RMS" for kind in KINDS)
                    + "\n\n(Cycles: its sampling noise)", fontsize=9, va="center")
    for ax in axes.ravel():
        ax.set_xticks([]), ax.set_yticks([])
    fig.suptitle(f"{PICTURED}.exr on a white diffuse sphere, against the brute-force integral", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def chart(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(9, 3.8))
    names = [name for name, _, _ in rows]
    for i, kind in enumerate(KINDS):
        ax.bar(np.arange(len(rows)) + (i - 1.5) * 0.2, [100 * errors[kind] for _, errors, _ in rows], 0.2, label=kind)
    ax.set_xticks(np.arange(len(rows)), names)
    ax.set_yscale("log"), ax.grid(True, axis="y", which="both", alpha=0.3)
    ax.set_ylabel("relative RMS against brute force, %")
    ax.set_title("White diffuse sphere: EEVEE's own world lighting, the preview, and Cycles' noise", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main():
    args = arguments.parse()
    blender_scene.install_extension(tempfile.mkdtemp())
    rows = []
    for name, hdri in sorted(bundled_hdris().items()):
        result, model = renders(name, hdri, args.out)
        rows.append((name, {k: v[3] for k, v in result.items()}, model))
        if name == PICTURED:
            spheres_picture(result, model, os.path.join(args.out, "eevee_spheres.png"))
        print(name, {k: round(100 * v[3], 2) for k, v in result.items()}, model, flush=True)
    text = ("A white diffuse sphere (%d px across) under each bundled HDRI: relative RMS of the rendered diffuse "
            "against the brute-force integral at each pixel's normal. Cycles (256 samples) is the same truth "
            "with its noise.\n\n| HDRI | EEVEE's own | preview, 3 bands | preview, Auto | Auto's model | Cycles |\n"
            "|---|---|---|---|---|---|\n" % SIZE
            + "".join(f"| {name} | {100 * e['EEVEE']:.1f} % | {100 * e['preview 3 bands']:.2f} % | "
                      f"{100 * e['preview Auto']:.2f} % | {model} | {100 * e['Cycles']:.1f} % |\n"
                      for name, e, model in rows)
            + f"\nBlender {bpy.app.version_string}, {platform.machine()}, {os.cpu_count()} cores.\n")
    with open(os.path.join(args.out, "eevee.md"), "w") as f:
        f.write(text)
    chart(rows, os.path.join(args.out, "eevee.png"))
    print(text)


if __name__ == "__main__":
    main()
