"""project_world(method='HAAR') under bpy: the contract, the live irradiance map, EEVEE renders."""
import math

import bpy
import numpy as np
import pytest

from basis_lighting.addon.core.basis import haar
from basis_lighting.addon.core.image import pixels
from basis_lighting.addon.core.model import fit
from tests.blender.scene import environment_world, fp16_normal_budget, load_bundled, preview_scene, render, unit
from tests.data import read_exr
from tests.tolerances import SAME_HAAR


def stored_terms(world):
    from basis_lighting.addon.core.record import storage
    return storage.haar_terms(world["basis_lighting"].to_dict())


@pytest.fixture(scope="module")
def haar_preview(extension, tmp_path_factory):
    world = environment_world(load_bundled("forest"), name="Haar world")
    assert bpy.ops.basis_lighting.project_world(method="HAAR", terms=128, face_size="64") == {"FINISHED"}
    preview_scene()
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    bpy.context.scene.eevee.taa_render_samples = 1
    folder = tmp_path_factory.mktemp("haar")
    return world, folder, render(str(folder / "first.exr"))


def test_contract_properties(haar_preview, hdris):
    world = haar_preview[0]
    group = world["basis_lighting"].to_dict()
    assert group["method"] == "HAAR" and group["face_size"] == 64 and group["rule"] == "IRRADIANCE"
    index = group["haar_index"]
    assert len(index) == 128 and index == sorted(set(index)) and all(isinstance(i, int) for i in index)
    assert len(group["haar_rgb"]) == 3 * 128
    # The same terms as the core projecting the file read by OpenImageIO.
    img, _ = pixels.sanitize(read_exr(hdris["forest"]))
    expected = fit.project_haar(img, terms=128, face_size=64)
    assert index == expected.index.tolist()
    np.testing.assert_allclose(np.reshape(group["haar_rgb"], (-1, 3)), expected.rgb, **SAME_HAAR)
    assert 0.002 < group["error_rel_rms"] < 0.01  # measured 0.4 % for forest at k = 128


def check_haar_render(passes, mask, world):
    n, index, rgb = stored_terms(world)
    model = lambda v: haar.irradiance_of(index, rgb, n, v) / math.pi
    normals = passes["Normal"][mask].astype(np.float64)
    predicted = model(unit(normals))
    diff = np.abs(passes["Combined"][mask] - predicted)
    # 1 %: the 128 x 128 map's bilinear interpolation (0.45 % at worst for forest), plus the
    # half-float Normal pass.
    assert (diff <= 0.01 * predicted + fp16_normal_budget(model, normals)).all()
    assert np.median(diff / predicted) < 2e-3


def test_eevee_render_matches_numpy_terms(haar_preview):
    world, _, (passes, mask) = haar_preview
    assert mask.sum() > 5000
    check_haar_render(passes, mask, world)


def test_editing_a_term_updates_the_next_render(haar_preview):
    world, folder, (before, mask) = haar_preview
    group = world["basis_lighting"]
    index = list(group["haar_index"])
    top_mean = index.index(4 * 64 * 64)  # the +Z face's scaling term: the sky overhead
    values = list(group["haar_rgb"])
    values[3 * top_mean : 3 * top_mean + 3] = [0.0, 0.0, 0.0]  # zero it
    group["haar_rgb"] = values
    world.update_tag()
    after, mask2 = render(str(folder / "edited.exr"))
    check_haar_render(after, mask & mask2, world)
    up = after["Normal"][mask & mask2][:, 2] > 0.9
    ratio = after["Combined"][mask & mask2][up] / before["Combined"][mask & mask2][up]
    assert np.median(ratio) < 0.8  # the top of the sphere lost its sky


def test_failure_keeps_haar_terms(haar_preview):
    world = haar_preview[0]
    before = world["basis_lighting"].to_dict()
    tree = world.node_tree
    env = next(n for n in tree.nodes if n.type == "TEX_ENVIRONMENT")
    env.image = None
    with pytest.raises(RuntimeError, match="has no image"):
        bpy.ops.basis_lighting.project_world(method="HAAR")
    env.image = load_bundled("forest")
    assert world["basis_lighting"].to_dict() == before


def test_a_floor_reads_its_own_irradiance_under_a_low_sun(extension, tmp_path):
    # A floor seen from above, unbaked, under sunrise's low sun. The map's top row is the pole's own
    # irradiance; before, it held the row centre's, and a floor read the normal 0.7 degrees off the
    # pole towards +X+Y (where a direction lifted off the axes looks): 0.8 % off here, more the lower
    # the sun.
    from tests.blender.scene import look_along, plane_facing, select_only
    world = environment_world(load_bundled("sunrise"), name="Low sun")
    assert bpy.ops.basis_lighting.project_world(method="HAAR", terms=128, face_size="32") == {"FINISHED"}
    bpy.data.objects.remove(preview_scene())
    floor = plane_facing((0.0, 0.0, 1.0), (0.0, 0.0, 0.0), size=4.0, name="Floor")
    look_along(bpy.context.scene.camera, (0.0, 0.0, -1.0))
    select_only(floor)
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    bpy.context.scene.eevee.taa_render_samples = 1
    passes, mask = render(str(tmp_path / "floor.exr"))
    assert mask.sum() > 5000
    n, index, rgb = stored_terms(world)
    truth = haar.irradiance_of(index, rgb, n, np.array([[0.0, 0.0, 1.0]]))[0] / math.pi
    row = math.radians(90.0 - 90.0 / 128)  # the top row's centre of the 128-row map
    old = haar.irradiance_of(index, rgb, n, np.array([[math.cos(row) * 0.5 ** 0.5] * 2 + [math.sin(row)]]))[0] / math.pi
    floor_rgb = passes["Combined"][mask][:, :3]
    # 0.2 %: EEVEE's float32 shading of an exact map texel; the row centre's value is 4x that off.
    np.testing.assert_allclose(np.median(floor_rgb, axis=0), truth, rtol=2e-3)
    assert np.abs(old - truth).max() > 4e-3 * truth.max()
