"""Shadows against coefficients: the shadowed diffuse of the issue's test scene (a plane, a sphere
resting on it, a subdivided monkey; 13,289 vertices) at 1 to 9 SH bands, against the dense
reference at the baked vertices (2048 texel lights, each a shadow ray), for every bundled HDRI;
and the same vertices unshadowed (the Lambert kernel against the brute-force irradiance), which is
what the sphere of normals measures.   make bench  (bench/out/shadows.{md,png}, docs/shadows.png)
"""
import argparse
import os
import platform
import sys
import tempfile

os.environ.setdefault("HOME", tempfile.mkdtemp(prefix="basis-lighting-bench-"))
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
from tests.data import bundled_hdris, extension_package  # noqa: E402

extension_package()

import bpy  # noqa: E402
import numpy as np  # noqa: E402

from tests.blender import scene as blender_scene  # noqa: E402

BANDS = 9


def errors(module, hdri):
    """({bands: shadowed rel RMS}, {bands: unshadowed rel RMS}) at the test scene's vertices."""
    transfer, projecting, progress = (module(f"addon.{m}") for m in ("blender.transfer", "blender.projecting",
                                                                       "core.progress"))
    choose, reference, sh_transfer = (module(f"addon.core.transfer.{m}") for m in ("choose", "reference", "sh"))
    world, objects = blender_scene.shadow_scene(hdri, f"Chart {hdri}")
    assert bpy.ops.basis_lighting.project_world(method="SH", bands=3) == {"FINISHED"}
    bake = transfer.Bake(bpy.context.scene, list(objects), 256, projecting.read(world), 0.0, BANDS)
    progress.drain(bake.steps())
    shadowed = {n: e["rel_rms"] for n, e in bake.choice.errors.items()}
    (dirs, power), coeffs = bake.lighting()
    normals = np.concatenate([g.normals for _, g in bake.targets])
    never = lambda origins, directions: np.zeros(len(origins), bool)
    truth = progress.drain(reference.shadowed(np.zeros_like(normals), normals, never, dirs, power))
    open_sky = choose.choose(sh_transfer.unshadowed(normals, BANDS), coeffs, truth, 0.0)
    return shadowed, {n: e["rel_rms"] for n, e in open_sky.errors.items()}


def chart(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for (name, shadowed, open_sky), colour in zip(rows, plt.cm.tab10.colors):
        n = sorted(shadowed)
        ax.plot([k * k for k in n], [100 * shadowed[k] for k in n], "o-", color=colour, label=name)
        ax.plot([k * k for k in n], [100 * open_sky[k] for k in n], ":", color=colour)
    ax.set_xscale("log"), ax.set_yscale("log")
    ax.set_xlabel("SH coefficients per channel (n²)"), ax.set_ylabel("relative RMS error at the vertices, %")
    ax.set_title("solid: shadowed (test scene); dotted: the same vertices unshadowed", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--out", default=os.path.join(ROOT, "bench", "out"))
    args = p.parse_args()
    os.makedirs(args.out, exist_ok=True)
    blender_scene.install_extension(tempfile.mkdtemp())
    rows = [(name, *errors(blender_scene.extension_module, name)) for name in sorted(bundled_hdris())]
    head = "| HDRI | " + " | ".join(f"{n} ({n * n})" for n in range(1, BANDS + 1)) + " |\n"
    text = ("Shadowed diffuse, relative RMS at the baked vertices against the dense reference, by bands "
            "(coefficients per channel); below each, the same vertices unshadowed.\n\n" + head
            + "|---" * (BANDS + 1) + "|\n"
            + "".join(f"| {name} | " + " | ".join(f"{100 * s[n]:.1f} %" for n in range(1, BANDS + 1)) + " |\n"
                      "| (open sky) | " + " | ".join(f"{100 * o[n]:.2f} %" for n in range(1, BANDS + 1)) + " |\n"
                      for name, s, o in rows)
            + f"\nBlender {bpy.app.version_string}, {platform.machine()}, {os.cpu_count()} cores.\n")
    with open(os.path.join(args.out, "shadows.md"), "w") as f:
        f.write(text)
    chart(rows, os.path.join(args.out, "shadows.png"))
    print(text)


if __name__ == "__main__":
    main()
