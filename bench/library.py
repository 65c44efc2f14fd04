"""The batch at library scale: a generated HDRI library, 1,000 small files (128 x 64) in nested
folders and 50 at 4k (4096 x 2048), converted by `convert.py --jobs 1` and `--jobs 2`. Reports
files/s and the peak resident memory of the batch process and of its largest worker, and the
same for a tenth of the small files, to show that memory does not grow with the file count.

    make bench            (writes bench/out/library.md)

The images are Blender's eight bundled HDRIs, box-filtered down or repeated up, turned by a
random azimuth and scaled, so no two files are the same. Small files are EXR (float) and Radiance
HDR; the 4k ones half-float EXR. Peak memory is each process's VmHWM, polled every 20 ms.
"""
import os
import platform
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
import arguments  # noqa: E402  (the script's own folder, bench/, is on sys.path)
from tests.data import extension_package  # noqa: E402

extension_package()  # the repository as the package basis_lighting

from basis_lighting.addon.core.image import image_io  # noqa: E402
from tests.data import bundled_hdris, write_image  # noqa: E402

NAMES = ("sky", "hdri", "4k", "noon", "dusk", "dawn", "overcast", "interior", "night", "clear")
HDR_NAMES = {"noon", "dusk"}  # written as Radiance .hdr, the rest as .exr


def library(folder, small=1000, big=50, seed=7):
    """Writes the library under folder/small (collection/set/name) and folder/4k; returns both."""
    rng = np.random.default_rng(seed)
    sources = [image_io.read(p).rgb for p in bundled_hdris().values()]
    for i in range(small):
        rgb = sources[i % len(sources)]
        down = rgb.reshape(64, rgb.shape[0] // 64, 128, rgb.shape[1] // 128, 3).mean(axis=(1, 3))
        down = np.roll(down, rng.integers(128), axis=1) * rng.uniform(0.25, 4.0)
        name = NAMES[i % len(NAMES)]
        path = os.path.join(folder, "small", f"collection{i // 100:02d}", f"set{i // 10 % 10}",
                            name + (".hdr" if name in HDR_NAMES else ".exr"))
        os.makedirs(os.path.dirname(path), exist_ok=True)
        write_image(path, down.astype(np.float32))
    for i in range(big):
        up = np.repeat(np.repeat(sources[i % len(sources)], 4, axis=0), 4, axis=1)
        path = os.path.join(folder, "4k", f"vendor{i // 10}", f"{NAMES[i % 10]}.exr")
        os.makedirs(os.path.dirname(path), exist_ok=True)
        write_image(path, (np.roll(up, rng.integers(4096), axis=1) * rng.uniform(0.5, 2.0)).astype(np.float16),
                    "half")
    return os.path.join(folder, "small"), os.path.join(folder, "4k")


def _tree(pid):
    """pid and its descendants, from /proc (Linux)."""
    found, todo = [], [pid]
    while todo:
        p = todo.pop()
        found.append(p)
        try:
            for task in os.listdir(f"/proc/{p}/task"):
                with open(f"/proc/{p}/task/{task}/children") as f:
                    todo += [int(c) for c in f.read().split()]
        except OSError:
            pass  # it ended meanwhile
    return found


def _peak_kib(pid):
    try:
        with open(f"/proc/{pid}/status") as f:
            return next(int(line.split()[1]) for line in f if line.startswith("VmHWM:"))
    except (OSError, StopIteration):
        return 0


def run(inputs, out, jobs):
    """(seconds, files, batch peak bytes, largest worker peak bytes) of one batch run."""
    cmd = [sys.executable, os.path.join(ROOT, "convert.py"), "--quiet", "--jobs", str(jobs), "--out", out, *inputs]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    peaks, stop = {}, threading.Event()

    def poll():
        while not stop.is_set():
            for p in _tree(proc.pid):
                peaks[p] = max(peaks.get(p, 0), _peak_kib(p))
            time.sleep(0.02)
    watcher = threading.Thread(target=poll, daemon=True)
    watcher.start()
    summary = proc.communicate()[0].strip().splitlines()[-1]
    seconds = time.perf_counter() - t0
    stop.set()
    watcher.join()
    if proc.returncode != 0:
        raise SystemExit(f"the batch failed: {summary}")
    files = int(summary.split()[1])  # "converted N of N"
    workers = [kib for p, kib in peaks.items() if p != proc.pid]
    return seconds, files, peaks.get(proc.pid, 0) * 1024, max(workers, default=0) * 1024


def main():
    args = arguments.parse()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        small, big = library(tmp)
        made = time.perf_counter() - t0
        tenth = sorted(os.path.join(small, c) for c in os.listdir(small))[:1]  # 100 of the 1,000
        for label, inputs in (("1,000 small (128 x 64)", [small]), ("100 small (a tenth)", tenth),
                              ("50 at 4k (4096 x 2048)", [big])):
            for jobs in (1, 2):
                out = os.path.join(tmp, f"out-{len(rows)}")
                rows.append((label, jobs, *run(inputs, out, jobs)))
                print(rows[-1], flush=True)
    mib = 2**20
    lines = ["| files | --jobs | time | files/s | batch process peak | largest worker peak |",
             "|---|---|---|---|---|---|"]
    lines += [f"| {label} | {jobs} | {s:.1f} s | {n / s:.1f} | {bp / mib:.0f} MiB | "
              f"{f'{wp / mib:.0f} MiB' if wp else '(none: in-process)'} |" for label, jobs, s, n, bp, wp in rows]
    lines += ["", f"Library written in {made:.0f} s. {platform.processor() or platform.machine()}, {os.cpu_count()} "
              f"cores, Python {platform.python_version()}, numpy {np.__version__}. --jobs 1 converts in the batch "
              "process itself (which also holds bpy); --jobs N starts N worker processes that hold only the core."]
    with open(os.path.join(args.out, "library.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
