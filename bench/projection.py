"""Projection speed: bands 3/5/9/17 on a 1k and a 4k HDRI, as ratios to a float32 sum of the
same pixels measured in the same run, and against pyshtools' SHExpandDH on the same image.

    make bench            (writes bench/out/projection.md and .csv)
"""
import os
import platform
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
from tests.data import extension_package  # noqa: E402

extension_package()  # the repository as the package basis_lighting

from basis_lighting.addon.core.basis import projection  # noqa: E402
from tests.data import bundled_hdris, read_exr  # noqa: E402
import arguments  # noqa: E402
from timing import best_of  # noqa: E402

BANDS = (3, 5, 9, 17)


def first_call(img, bands):
    """A cold call: trig tables and row integrals not yet cached for this image size."""
    projection._kernel_tables.cache_clear()
    projection._row_batch.cache_clear()
    t0 = time.perf_counter()
    projection.project_equirect(img, bands)
    return time.perf_counter() - t0


def pyshtools_time(img, bands, repeats):
    import pyshtools
    grids = [np.ascontiguousarray(img[..., c], dtype=np.float64) for c in range(3)]
    expand = lambda: [pyshtools.expand.SHExpandDH(g, norm=4, sampling=2, lmax_calc=bands - 1) for g in grids]
    return best_of(expand, repeats)


def kernel_times(img, bands, repeats):
    """Both row-sum kernels at one band count: the measurement behind INTERLEAVED_MAX_BANDS."""
    saved = projection.INTERLEAVED_MAX_BANDS
    try:
        out = {}
        for name, limit in (("interleaved", 10**6), ("planar", 0)):
            projection.INTERLEAVED_MAX_BANDS = limit
            out[name] = best_of(lambda: projection.project_equirect(img, bands), repeats)
        return out
    finally:
        projection.INTERLEAVED_MAX_BANDS = saved


def main():
    args = arguments.parse(("--repeats", {"type": int, "default": 7}))
    forest = read_exr(bundled_hdris()["forest"])
    images = {"1k (1024x512)": forest, "4k (4096x2048)": np.repeat(np.repeat(forest, 4, 0), 4, 1)}
    machine = f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, numpy {np.__version__}"
    rows = []
    for label, img in images.items():
        floor = best_of(lambda: img.sum(), args.repeats)
        for bands in BANDS:
            cold = first_call(img, bands)
            t = best_of(lambda: projection.project_equirect(img, bands), args.repeats)
            peer = pyshtools_time(img, bands, max(1, args.repeats // 3))
            kernels = kernel_times(img, bands, args.repeats)
            rows.append((label, bands, floor, t, cold, peer, kernels["interleaved"], kernels["planar"]))
            print(f"{label} {bands:2d} bands: {1e3 * t:7.1f} ms = {t / floor:5.1f}x floor "
                  f"({1e3 * floor:.1f} ms); pyshtools {1e3 * peer:7.1f} ms ({peer / t:5.0f}x slower)", flush=True)
    header = ("| image | bands | projection | x float32 sum | first call | pyshtools SHExpandDH | x ours "
              "| interleaved kernel | planar kernel |\n|---|---|---|---|---|---|---|---|---|\n")
    table = "".join(f"| {lbl} | {b} | {1e3 * t:.1f} ms | {t / f:.1f} | {1e3 * c:.1f} ms | {1e3 * ps:.0f} ms "
                    f"| {ps / t:.0f} | {1e3 * ki:.1f} ms | {1e3 * kp:.1f} ms |\n"
                    for lbl, b, f, t, c, ps, ki, kp in rows)
    floors = ", ".join(f"{lbl}: {1e3 * f:.2f} ms" for lbl, _, f, *_ in rows[:: len(BANDS)])
    note = (f"\nMachine: {machine}. Float32 sum floor: {floors}. Best of {args.repeats} runs; "
            "'first call' builds the trig tables and row integrals that later calls reuse.\n")
    with open(os.path.join(args.out, "projection.md"), "w") as f:
        f.write(header + table + note)
    with open(os.path.join(args.out, "projection.csv"), "w") as f:
        f.write("image,bands,floor_s,projection_s,first_call_s,pyshtools_s,interleaved_s,planar_s\n")
        f.writelines(",".join(map(str, r)) + "\n" for r in rows)
    print("\n" + header + table + note)


if __name__ == "__main__":
    main()
