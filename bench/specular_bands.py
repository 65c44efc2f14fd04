"""How many SH bands specular needs: for each bundled HDRI and roughness, the fewest bands whose
prefiltered radiance (the lobe's band factors times the coefficients) is within 1 % relative RMS
of the brute-force GGX prefilter of the 1k HDRI itself, at 256 equal-area directions. Below
about roughness 0.3 SH stops paying (more than 33 bands) and the preview's maps serve instead.
    make bench  (writes bench/out/specular_bands.{md,png,svg}; docs/specular.md and the chart are copies)
"""
import os
import platform
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
import arguments  # noqa: E402  (the script's own folder, bench/, is on sys.path)
from tests.data import extension_package  # noqa: E402

extension_package()  # the repository as the package basis_lighting

from basis_lighting.addon.core.basis import projection, sh, specular  # noqa: E402
from basis_lighting.addon.core.image import pixels as px  # noqa: E402
from basis_lighting.addon.core.image import sphere  # noqa: E402
from tests.data import bundled_hdris, read_exr  # noqa: E402
from tests.samples import ggx_reference  # noqa: E402

ROUGHNESS = (0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
MAX_BANDS = 64  # the preview's largest model
TOLERANCE = 0.01


def bands_needed(c, dirs, truth, roughness):
    """The fewest bands within TOLERANCE of truth, or None within MAX_BANDS."""
    y, (l, _) = sh.evaluate(dirs, MAX_BANDS), sh.degrees(MAX_BANDS)
    scaled = c * specular.band_factors(roughness, MAX_BANDS)[l, None]
    scale = np.sqrt(np.mean(truth**2))
    for n in range(1, MAX_BANDS + 1):
        if np.sqrt(np.mean((y[:, : n * n] @ scaled[: n * n] - truth) ** 2)) <= TOLERANCE * scale:
            return n
    return None


def chart(table, out_dir):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for name, row in table.items():
        ax.plot(ROUGHNESS, [MAX_BANDS + 4 if b is None else b for b in row], marker="o", label=name)
    ax.axhline(MAX_BANDS, color="grey", lw=0.8, ls=":")
    ax.set_yscale("log", base=2)
    ax.set_xlabel("roughness (perceptual; GGX alpha = roughness²)")
    ax.set_ylabel("SH bands for ≤ 1 % specular error")
    ax.set_title("SH bands needed for specular (above the dotted line: more than 64)", fontsize=10)
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    for ext in ("png", "svg"):
        fig.savefig(os.path.join(out_dir, f"specular_bands.{ext}"), dpi=110)


def main():
    args = arguments.parse()
    dirs, table = sphere.fibonacci(256), {}
    for name, path in bundled_hdris().items():
        rgb, _ = px.sanitize(read_exr(path))
        c = projection.project(rgb, "EQUIRECTANGULAR", MAX_BANDS)
        table[name] = [bands_needed(c, dirs, ggx_reference(rgb, dirs, r), r) for r in ROUGHNESS]
        print(name, table[name], flush=True)
    lines = ["# Specular from SH: bands against roughness", "", "![bands against roughness](specular_bands.png)", "",
             f"SH bands needed for at most {100 * TOLERANCE:g} % relative RMS specular error against the brute-force "
             f"GGX prefilter (256 directions; '>64': more than {MAX_BANDS}). {platform.machine()}, numpy "
             f"{np.__version__}.", "", "| HDRI | " + " | ".join(f"{r:g}" for r in ROUGHNESS) + " |",
             "|---|" + "---|" * len(ROUGHNESS)]
    lines += [f"| {name} | " + " | ".join(">64" if b is None else str(b) for b in row) + " |"
              for name, row in table.items()]
    with open(os.path.join(args.out, "specular_bands.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    chart(table, args.out)


if __name__ == "__main__":
    main()
