"""Batch conversion: decode time against projection time per file, and peak memory of worker
processes on 16k x 8k inputs.

    make bench            (writes bench/out/batch.md)

Decode is OpenImageIO reading the file to float32 RGB; then the 3-band SH job on the decoded
pixels, split as its timings report it: sanitize + projection, and the error estimate (the
brute-force reference on the image coarsened to 64k pixels), measured in the same process.
The 4k files are all eight 1k HDRIs upscaled 4x (nearest) and written as half-float ZIP EXRs.
Peak memory is the largest resident set of any worker (getrusage of the children) while
`convert --jobs 2` converts two 16k x 8k files, against the 12 bytes per pixel of one
decoded float32 RGB image.
"""
import os
import platform
import resource
import subprocess
import sys
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
from tests.data import extension_package  # noqa: E402

extension_package()  # the repository as the package basis_lighting

from basis_lighting.addon.core.image import image_io  # noqa: E402
from basis_lighting.addon.core.model import fit  # noqa: E402
from tests.data import bundled_hdris  # noqa: E402
import arguments  # noqa: E402
from timing import best_of  # noqa: E402


def upscaled(path, factor, folder):
    rgb = image_io.read(path).rgb
    big = np.repeat(np.repeat(rgb, factor, axis=0), factor, axis=1)
    out = os.path.join(folder, f"{os.path.splitext(os.path.basename(path))[0]}-x{factor}.exr")
    image_io.write_exr(out, big.astype(np.float16).astype(np.float32), {"upscaled_from": path})
    return out


def decode_vs_project(paths):
    rows = []
    for path in paths:
        rgb = image_io.read(path).rgb
        decode = best_of(lambda: image_io.read(path), repeats=3)
        runs = [fit.project_sh(rgb, bands=3).timings for _ in range(4)][1:]  # after a warm-up
        t = min(runs, key=lambda r: r["total_s"])
        rows.append((os.path.basename(path), f"{rgb.shape[1]}x{rgb.shape[0]}", decode,
                     t["sanitize_s"] + t["project_s"], t["estimate_s"]))
    return rows


def big_input(folder, width=16384):
    """A 16k x 8k sky: smooth gradient plus a sun, half float (compresses well)."""
    height = width // 2
    path = os.path.join(folder, "sky16k.exr")
    v = np.linspace(1.0, 0.0, height, dtype=np.float32)[:, None, None]
    rgb = np.broadcast_to(v * np.array([0.4, 0.6, 1.0], np.float32), (height, width, 3)).copy()
    rgb[height // 4 : height // 4 + 16, width // 2 : width // 2 + 16] = 5000.0
    image_io.write_exr(path, rgb, {"synthetic": "16k sky"})
    return path, width * height


def worker_peak(paths, out):
    subprocess.run([sys.executable, os.path.join(ROOT, "convert.py"), "--jobs", "2", "--quiet", "--out", out, *paths],
                   check=True, stdout=subprocess.DEVNULL)
    return resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024  # Linux reports KiB


def main():
    args = arguments.parse()
    hdris = bundled_hdris()
    with tempfile.TemporaryDirectory() as tmp:
        rows = decode_vs_project(list(hdris.values()))
        rows += decode_vs_project([upscaled(path, 4, tmp) for path in hdris.values()])
        big, pixels = big_input(tmp)
        copy = os.path.join(tmp, "sky16k-b.exr")
        os.link(big, copy)
        peak = worker_peak([big, copy], os.path.join(tmp, "out"))
    lines = [f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python "
             f"{platform.python_version()}; best of 3.", "",
             "| file | size | decode (ms) | project, 3 bands (ms) | error estimate (ms) | decode / project |",
             "|---|---|---|---|---|---|"]
    lines += [f"| {n} | {s} | {1e3 * d:.1f} | {1e3 * p:.1f} | {1e3 * e:.1f} | {d / p:.1f} |" for n, s, d, p, e in rows]
    lines += ["", f"Peak worker memory, `--jobs 2` on two 16384x8192 EXRs: {peak / 2**30:.2f} GiB per worker "
              f"({peak / pixels:.1f} bytes per pixel; one decoded float32 RGB image is 12)."]
    with open(os.path.join(args.out, "batch.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
