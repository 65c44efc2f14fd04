"""Haar speed on forest (1k): the projection (resample into 6 x 64 x 64, analyse, select 128
terms, without the error estimate), the node group's whole irradiance map (128 x 128), and the
map's update after an edit of one stored term, by level, as ratios to a float32 sum of the same
pixels measured in the same run.   make bench  (writes bench/out/haar.md)
"""
import os
import platform
import sys
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
from tests.data import extension_package  # noqa: E402

extension_package()  # the repository as the package basis_lighting

from basis_lighting.addon.core.basis import haar, irradiance  # noqa: E402
from basis_lighting.addon.core.image import cubemap, sphere  # noqa: E402
from basis_lighting.addon.core.image import pixels as px  # noqa: E402
from tests.data import bundled_hdris, read_exr  # noqa: E402
import arguments  # noqa: E402
from timing import best_of  # noqa: E402

N, TERMS, MAP = 64, 128, (128, 128)


def edit_of(index, rgb, support):
    """The kept term with the largest support of at most `support` texels per side, scaled by 2."""
    side = haar.support_side(N)[index]
    which = np.flatnonzero(side <= support)[np.argmax(side[side <= support])]
    edited = rgb.copy()
    edited[which] *= 2.0
    return int(side[which]), edited


def blender_edit(repeats):
    """Seconds from a script's edit of the stored +Z face mean to the irradiance map image holding
    the change (haar_group.sync: the change, the image's pixels and their packing)."""
    import bpy
    from tests.blender import scene
    scene.install_extension(tempfile.mkdtemp())
    world = scene.environment_world(scene.load_bundled("forest"))
    assert bpy.ops.basis_lighting.project_world(method="HAAR", terms=TERMS, face_size=str(N)) == {"FINISHED"}
    sync = scene.extension_module("addon.blender.nodes.haar_group").sync
    sync(world)
    group = world["basis_lighting"]
    j = 3 * list(group["haar_index"]).index(4 * N * N)

    def edit():
        values = list(group["haar_rgb"])
        values[j] *= 1.5
        group["haar_rgb"] = values
        assert sync(world)
    return best_of(edit, repeats)


def main():
    args = arguments.parse(("--repeats", {"type": int, "default": 5}))
    img, _ = px.sanitize(read_exr(bundled_hdris()["forest"]))
    base = best_of(lambda: img.sum(dtype=np.float32), args.repeats)

    def project():
        return haar.select(haar.analyse(cubemap.from_equirect(img, N)), TERMS)

    rows = [("projection (resample, analyse, select)", best_of(project, args.repeats))]
    index, rgb = project()
    normals = sphere.equirect_grid(*MAP)[0].reshape(-1, 3)
    rows.append(("whole irradiance map", best_of(lambda: haar.irradiance_map(index, rgb, N, *MAP), 1)))
    rows.append(("edit table (once per face size, in the projection's job)",
                 best_of(lambda: irradiance.tile_transfer(N, normals, haar.EDIT_TILE), 1)))
    for support in (2, 8, 32, N):
        side, edited = edit_of(index, rgb, support)
        change = lambda: haar.map_change((index, rgb), (index, edited), N, *MAP)  # noqa: E731
        rows.append((f"map after editing a term of {side} x {side} texels", best_of(change, args.repeats)))
    rows.append(("in Blender: a face's mean edited in the stored array, until the map image holds it",
                 blender_edit(args.repeats)))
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
