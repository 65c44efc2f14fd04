"""Specular prefilter speed: the GGX mip chain (128, 64, 32, 16 at roughness 0, 1/3, 2/3, 1) of
each bundled 1k HDRI, as a ratio to a float32 sum of the same pixels measured in the same run; the
first call of a process also builds the resampling plans of the image's size.
    make bench  (writes bench/out/specular.md)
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

from basis_lighting.addon.core.image import pixels as px  # noqa: E402
from basis_lighting.addon.core.model import fit  # noqa: E402
from tests.data import bundled_hdris, read_exr  # noqa: E402
import arguments  # noqa: E402
from timing import best_of  # noqa: E402

SIZE = 128


def main():
    args = arguments.parse(("--repeats", {"type": int, "default": 3}))
    rows = []
    for name, path in bundled_hdris().items():
        img, _ = px.sanitize(read_exr(path))
        base = best_of(lambda: img.sum(dtype=np.float32), 5)
        t0 = time.perf_counter()
        fit.prefilter(img, size=SIZE)
        first = time.perf_counter() - t0
        kept = best_of(lambda: fit.prefilter(img, size=SIZE), args.repeats, warm=False)
        rows.append((name, first, kept, kept / base))
        print(rows[-1], flush=True)
    lines = ["| HDRI (1024 x 512) | first call | with the plans kept | x float32 sum |", "|---|---|---|---|"]
    lines += [f"| {n} | {f:.2f} s | {k:.2f} s | {r:.0f} |" for n, f, k, r in rows]
    lines += ["", f"6 x {SIZE}^2 level 0; best of {args.repeats}; numpy {np.__version__}, {platform.machine()}, "
              f"{os.cpu_count()} cores."]
    with open(os.path.join(args.out, "specular.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
