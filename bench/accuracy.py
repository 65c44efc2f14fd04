"""Irradiance error of SH models on the bundled HDRIs against the brute-force integral.

    make bench            (writes bench/out/accuracy.md)
"""
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
import arguments  # noqa: E402  (the script's own folder, bench/, is on sys.path)
from tests.data import extension_package  # noqa: E402

extension_package()  # the repository as the package basis_lighting

from basis_lighting.addon.core.model import fit  # noqa: E402
from tests.data import bundled_hdris, read_exr  # noqa: E402

MODELS = [(3, "NONE"), (3, "AUTO"), (5, "NONE"), (9, "NONE")]


def main():
    args = arguments.parse()
    head = "| HDRI | " + " | ".join(f"{b} bands{' auto window' if w == 'AUTO' else ''}" for b, w in MODELS)
    lines = [head + " |", "|---" * (len(MODELS) + 1) + "|"]
    for name, path in bundled_hdris().items():
        img = read_exr(path)
        cells = []
        for bands, window in MODELS:
            e = fit.project_sh(img, bands=bands, window_kind=window).errors
            low = f", min {100 * e['min_rel']:.1f} %" if e["min_rel"] < 0 else ""
            cells.append(f"{100 * e['rel_rms']:.2f} % (max {100 * e['max_rel']:.0f} %{low})")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
        print(lines[-1], flush=True)
    note = ("\nRelative RMS irradiance error over 512 equal-area normals (max: worst normal, luminance; "
            "min: most negative irradiance over the true peak, shown when below zero).\n")
    with open(os.path.join(args.out, "accuracy.md"), "w") as f:
        f.write("\n".join(lines) + "\n" + note)


if __name__ == "__main__":
    main()
