"""Speed against accuracy for every model on the bundled HDRIs and synthetic worlds.

Accuracy: irradiance error against the brute-force integral (512 equal-area normals).
Cost: projection time as a ratio to one float32 sum over the same pixels (same run), the node
count of the generated group, and EEVEE's first render (shader compile + render) of a 96 px
preview sphere at that model. Writes bench/out/tradeoff.{csv,md} and tradeoff.{png,svg}.

    make bench
"""
import csv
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

import numpy as np  # noqa: E402

from basis_lighting.addon.core.basis import haar, irradiance, projection, shader_program, window  # noqa: E402
from basis_lighting.addon.core.image import cubemap, pixels, sphere  # noqa: E402
from basis_lighting.addon.core.model import metrics, reference  # noqa: E402
from tests.data import bundled_hdris, read_exr  # noqa: E402
import arguments  # noqa: E402
from timing import best_of  # noqa: E402

SH_BANDS = (1, 2, 3, 5, 7, 9, 13, 17)
HAAR_TERMS = (8, 16, 32, 64, 128, 256, 512, 1024)
FIXED_NODES = 11  # group in/out, normal selection and normalisation, albedo and 1/pi


def synthetic_worlds(height=256):
    dirs, w = sphere.equirect_grid(height, 2 * height)
    z = dirs[..., 2:3]
    sun_dir = np.array([0.4, 0.2, 0.89]) / np.linalg.norm([0.4, 0.2, 0.89])
    disk = (dirs @ sun_dir > math.cos(math.radians(1.0)))[..., None]
    u = np.arange(2 * height)[None, :] * 8 // (2 * height)
    v = np.arange(height)[:, None] * 4 // height
    worlds = {
        "constant": np.ones((height, 2 * height, 3)),
        "sky gradient": 0.1 + np.clip(z, 0, 1) * np.array([0.6, 0.8, 1.0]),
        "checkerboard": np.repeat(((u + v) % 2)[..., None], 3, -1) * 1.0,
    }
    for ratio in (1e4, 1e5):
        worlds[f"sun {ratio:.0e}"] = np.where(disk, ratio, 1.0) * np.ones(3)
    return {k: v.astype(np.float32) for k, v in worlds.items()}


def measure_world(img):
    rgb, _ = pixels.sanitize(img)
    normals, truth = reference.reference(rgb, "EQUIRECTANGULAR")
    floor = best_of(lambda: rgb.sum(), 5, warm=False)
    rows = []
    full = projection.project_equirect(rgb, max(SH_BANDS))
    for bands in SH_BANDS:
        t = best_of(lambda: projection.project_equirect(rgb, bands), warm=False)
        c = full[: bands * bands]
        for kind in ("NONE", "AUTO"):
            model = c if kind == "NONE" else window.apply(c, window.auto(c)[0])
            rows.append(("SH" if kind == "NONE" else "SH auto window", bands, t / floor,
                         metrics.errors(irradiance.evaluate(model, normals), truth)))
    t0 = time.perf_counter()
    coeffs = haar.analyse(cubemap.from_equirect(rgb, 64))
    t_cube = time.perf_counter() - t0
    for rule in haar.RULES:
        for k in HAAR_TERMS:
            t1 = time.perf_counter()
            index, kept = haar.select(coeffs, k, rule)
            t = t_cube + time.perf_counter() - t1
            rows.append((f"Haar {rule.lower()}", k, t / floor,
                         metrics.errors(haar.irradiance_of(index, kept, 64, normals), truth)))
    return rows


def eevee_times():
    """EEVEE first render (compile + render) of the preview sphere per SH band count and Haar."""
    import bpy
    import blender_scene
    blender_scene.install_extension(tempfile.mkdtemp())
    blender_scene.environment_world(blender_scene.load_bundled("forest"))
    ball = blender_scene.preview_scene()
    bpy.context.scene.eevee.taa_render_samples = 1
    ball.data.materials.clear()
    ball.data.materials.append(bpy.data.materials.new("warm-up"))
    out = tempfile.mkdtemp()
    blender_scene.render(os.path.join(out, "warmup.exr"))
    times = {}
    for key, kw in [(("SH", b), {"bands": b}) for b in SH_BANDS] + [(("Haar", 0), {"method": "HAAR"})]:
        bpy.ops.basis_lighting.project_world(**kw)
        bpy.ops.basis_lighting.add_preview()
        t0 = time.perf_counter()
        blender_scene.render(os.path.join(out, "r.exr"))
        times[key] = time.perf_counter() - t0
        print("eevee", key, f"{times[key]:.2f} s", flush=True)
    return times


def node_count(method, size):
    if method.startswith("SH"):
        prog = shader_program.build(size)
        return FIXED_NODES + len(prog.ops) + len(prog.terms)
    return FIXED_NODES + 1  # one Environment Texture reading the irradiance map


def pareto(points):
    """Indices of points not beaten on both cost and error."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front, best = [], float("inf")
    for i in order:
        if points[i][1] < best:
            front.append(i)
            best = points[i][1]
    return front


def chart(summary, out_dir):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
    for ax, (xkey, xlabel) in zip(axes, [("time", "projection time / float32 sum (log)"),
                                         ("stored", "model size: stored numbers, 3n^2 (SH) or 4k (Haar), log")]):
        pts = []
        for method, rows in summary.items():
            xs = [r[xkey] for r in rows]
            ys = [max(r["rel_rms"], 1e-5) for r in rows]
            ax.plot(xs, ys, "o-", ms=3, label=method)
            pts += list(zip(xs, ys))
        front = [pts[i] for i in pareto(pts)]
        ax.plot(*zip(*front), "k--", lw=1.5, label="Pareto front")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("median relative RMS irradiance error, 8 HDRIs (log)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Basis Lighting: accuracy against cost")
    fig.tight_layout()
    for ext in ("png", "svg"):
        fig.savefig(os.path.join(out_dir, f"tradeoff.{ext}"), dpi=110)


def main():
    args = arguments.parse(("--no-eevee", {"action": "store_true"}))
    worlds = {name: read_exr(path) for name, path in bundled_hdris().items()}
    hdri_names = list(worlds)
    worlds.update(synthetic_worlds())
    results = {}
    for name, img in worlds.items():
        results[name] = measure_world(img)
        print("measured", name, flush=True)
    eevee = {} if args.no_eevee else eevee_times()
    with open(os.path.join(args.out, "tradeoff.csv"), "w", newline="") as f:
        out = csv.writer(f)
        out.writerow(["world", "method", "size", "time_over_sum", "nodes", "eevee_first_render_s",
                      "rel_rms", "max_rel", "min_rel"])
        for name, rows in results.items():
            for method, size, t, e in rows:
                ev = eevee.get(("SH", size) if method.startswith("SH") else ("Haar", 0), "")
                out.writerow([name, method, size, f"{t:.3f}", node_count(method, size), ev and f"{ev:.2f}",
                              f"{e['rel_rms']:.5f}", f"{e['max_rel']:.4f}", f"{e['min_rel']:.5f}"])
    summary = {}
    for i, (method, size, _, _) in enumerate(results[hdri_names[0]]):
        summary.setdefault(method, []).append({
            "size": size, "time": float(np.median([results[n][i][2] for n in hdri_names])),
            "nodes": node_count(method, size),
            "stored": 3 * size * size if method.startswith("SH") else 4 * size,
            "rel_rms": float(np.median([results[n][i][3]["rel_rms"] for n in hdri_names])),
            "worst": float(max(results[n][i][3]["rel_rms"] for n in hdri_names)),
            "min_rel": float(min(results[n][i][3]["min_rel"] for n in hdri_names)),
            "synthetic": {n: results[n][i][3]["rel_rms"] for n in worlds if n not in hdri_names}})
    chart(summary, args.out)
    lines = ["| model | size | time / sum | nodes | EEVEE first render | median error (8 HDRIs) | worst HDRI "
             "| lowest | sun 1e5 | checkerboard |", "|---" * 10 + "|"]
    for method, rows in summary.items():
        for r in rows:
            ev = eevee.get(("SH", r["size"]) if method.startswith("SH") else ("Haar", 0))
            lines.append(f"| {method} | {r['size']} | {r['time']:.1f} | {r['nodes']} | "
                         f"{'' if ev is None else f'{ev:.2f} s'} | {100 * r['rel_rms']:.2f} % | "
                         f"{100 * r['worst']:.2f} % | {100 * r['min_rel']:.1f} % | "
                         f"{100 * r['synthetic']['sun 1e+05']:.1f} % | {100 * r['synthetic']['checkerboard']:.1f} % |")
    note = (f"\n{platform.machine()}, {os.cpu_count()} cores; times are best of 3 over the float32 sum of the "
            "same 1k image in the same run (Haar: 6x64^2 resampling and analysis, then selection).\n")
    with open(os.path.join(args.out, "tradeoff.md"), "w") as f:
        f.write("\n".join(lines) + "\n" + note)
    print("\n".join(lines) + "\n" + note)


if __name__ == "__main__":
    main()
