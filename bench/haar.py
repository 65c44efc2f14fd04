"""Haar speed on forest (1k): the projection (resample into 6 x 64 x 64, analyse, select 128
terms, without the error estimate), the node group's whole irradiance map (128 x 128), and the
map's update after an edit of one stored term, by level, as ratios to a float32 sum of the same
pixels measured in the same run.   make bench  (writes bench/out/haar.md)
"""
import argparse
import os
import platform
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
from tests.data import extension_package  # noqa: E402

extension_package()  # the repository as the package basis_lighting

from basis_lighting.addon.core.basis import haar  # noqa: E402
from basis_lighting.addon.core.image import cubemap  # noqa: E402
from basis_lighting.addon.core.image import pixels as px  # noqa: E402
from tests.data import bundled_hdris, read_exr  # noqa: E402
from timing import best_of  # noqa: E402

N, TERMS, MAP = 64, 128, (128, 128)


def edit_of(index, rgb, support):
    """The kept term with the largest support of at most `support` texels per side, scaled by 2."""
    level = np.maximum(index % (N * N) // N, index % N)  # row or column within the face
    side = np.where(level == 0, N, N // 2 ** np.floor(np.log2(np.maximum(level, 1))).astype(int))
    which = np.flatnonzero(side <= support)[np.argmax(side[side <= support])]
    edited = rgb.copy()
    edited[which] *= 2.0
    return int(side[which]), edited


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--out", default=os.path.join(ROOT, "bench", "out"))
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args()
    os.makedirs(args.out, exist_ok=True)
    img, _ = px.sanitize(read_exr(bundled_hdris()["forest"]))
    base = best_of(lambda: img.sum(dtype=np.float32), args.repeats)

    def project():
        return haar.select(haar.analyse(cubemap.from_equirect(img, N)), TERMS)

    rows = [("projection (resample, analyse, select)", best_of(project, args.repeats))]
    index, rgb = project()
    rows.append(("whole irradiance map", best_of(lambda: haar.irradiance_map(index, rgb, N, *MAP), 1)))
    for support in (2, 8, 32, N):
        side, edited = edit_of(index, rgb, support)
        change = lambda: haar.map_change((index, rgb), (index, edited), N, *MAP)  # noqa: E731
        rows.append((f"map after editing a term of {side} x {side} texels", best_of(change, args.repeats)))
    header = "| step | time | x float32 sum |\n|---|---|---|\n"
    table = "".join(f"| {name} | {1e3 * t:.1f} ms | {t / base:.0f} |\n" for name, t in rows)
    note = (f"\nforest.exr 1024 x 512, float32 sum {1e3 * base:.2f} ms; {N}^2 faces, {TERMS} terms, map "
            f"{MAP[0]} x {MAP[1]}; best of {args.repeats}; numpy {np.__version__}, {platform.machine()}, "
            f"{os.cpu_count()} cores.\n")
    with open(os.path.join(args.out, "haar.md"), "w") as f:
        f.write(header + table + note)
    print(header + table + note)


if __name__ == "__main__":
    main()
