"""What the user sees: EEVEE renders of the preview against numpy, and Cycles as ground truth."""
import math

import bpy
import numpy as np
import pytest

from basis_lighting.addon.core.basis import irradiance
from basis_lighting.addon.core.image import sphere
from basis_lighting.addon.core.model import metrics
from tests.blender.lines import heavy
from tests.blender.scene import (coefficients, environment_world, fp16_normal_budget, load_bundled, preview_scene,
                                 render, reopened_without_auto_run, unit, white_diffuse_sphere)
from tests.data import read_exr
from tests.tolerances import EEVEE_MEDIAN


# An edited coefficient's change against the model: EEVEE's half-float normals and shading, 0.2 % of the peak.
EDIT_STEP = 2e-3
# A green-only edit leaves red and blue: their change is render noise, under 0.1 % of the peak.
EEVEE_OTHER_CHANNELS = 1e-3
# The median of Cycles over numpy: noise averages out, so a bias (axes, rotation, scale) shows above 0.5 %.
CYCLES_BIAS = 0.005


@pytest.fixture(scope="module")
def eevee_preview(extension, tmp_path_factory):
    world = environment_world(load_bundled("forest"), rotation=(0.0, 0.0, math.radians(30)))
    assert bpy.ops.basis_lighting.project_world(bands=3) == {"FINISHED"}
    preview_scene()
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    folder = tmp_path_factory.mktemp("eevee")
    bpy.context.scene.eevee.taa_render_samples = 1
    return world, folder, render(str(folder / "first.exr"))


def check_render(passes, mask, c):
    n = passes["Normal"][mask].astype(np.float64)
    predicted = irradiance.evaluate(c, unit(n)) / math.pi
    diff = np.abs(passes["Combined"][mask] - predicted)
    assert mask.sum() > 5000  # the sphere fills most of the 96 x 96 frame
    # 0.1 % of the value, plus what the half-float Normal pass hides (at most ~0.1 % here).
    budget = fp16_normal_budget(lambda v: irradiance.evaluate(c, v) / math.pi, n)
    excess = diff - 1e-3 * np.abs(predicted) - budget
    assert (excess <= 0).all()
    assert np.median(diff / predicted) < EEVEE_MEDIAN


def test_eevee_preview_matches_numpy(eevee_preview):
    world, _, (passes, mask) = eevee_preview
    check_render(passes, mask, coefficients(world))


def test_editing_a_coefficient_changes_the_next_render(eevee_preview):
    world, folder, (before, mask) = eevee_preview
    group = world["basis_lighting"]
    values = list(group["sh"])
    delta = -0.1 * values[1]  # green of L_1,0 (the z lobe): darker sky, brighter ground, still > 0
    values[3 * 2 + 1] += delta
    group["sh"] = values
    world.update_tag()
    after, mask2 = render(str(folder / "edited.exr"))
    c = coefficients(world)
    check_render(after, mask & mask2, c)
    # The change itself, from the edit alone: A_1 * 0.5 * Y_1,0(n) / pi in green only.
    n = unit(after["Normal"][mask & mask2].astype(np.float64))
    change = after["Combined"][mask & mask2] - before["Combined"][mask & mask2]
    expected = (2 * math.pi / 3) * delta * 0.488603 * n[:, 2] / math.pi
    np.testing.assert_allclose(change[:, 1], expected, atol=EDIT_STEP * before["Combined"][mask].max())
    assert np.abs(change[:, [0, 2]]).max() < EEVEE_OTHER_CHANNELS * before["Combined"][mask].max()


@heavy
def test_cycles_white_diffuse_sphere_agrees_with_9_bands(extension, hdris, tmp_path):
    """Cycles is independent truth for the mapping, the rotation and the radiance scale."""
    angles = (math.radians(20), 0.0, math.radians(120))
    world = environment_world(load_bundled("forest"), rotation=angles)
    assert bpy.ops.basis_lighting.project_world(bands=9) == {"FINISHED"}
    white_diffuse_sphere()
    scene = bpy.context.scene
    passes, mask = render(str(tmp_path / "cycles.exr"), engine="CYCLES", passes=("Diffuse Direct",))
    n = unit(passes["Normal"][mask].astype(np.float64))
    cycles = passes["Diffuse Direct"][mask]

    # Brute-force truth at the rendered normals, in world axes: the world direction d reads
    # the image at M d, so each pixel direction w lights world direction M^T w.
    img = np.maximum(np.nan_to_num(read_exr(hdris["forest"])), 0)
    from basis_lighting.addon.core.basis import rotation
    dirs, w = sphere.equirect_grid(*img.shape[:2])
    m = rotation.euler_xyz(angles)
    truth = irradiance.brute_force(dirs.reshape(-1, 3) @ m, img, w, n) / math.pi
    sh9 = irradiance.evaluate(coefficients(world), n) / math.pi

    # Noise from Cycles itself: a second seed; independent renders differ by sqrt(2) sigma.
    scene.cycles.seed = 2
    again = render(str(tmp_path / "cycles2.exr"), engine="CYCLES", passes=("Diffuse Direct",))[0]
    noise = metrics.errors(again["Diffuse Direct"][mask], cycles)["rel_rms"] / math.sqrt(2)
    truncation = metrics.errors(sh9, truth)["rel_rms"]
    agreement = metrics.errors(sh9, cycles)["rel_rms"]
    print(f"\ncycles noise {noise:.4f}, 9-band truncation {truncation:.4f}, agreement {agreement:.4f}")
    assert noise < 0.04  # measured 2.6 % at 256 samples on this 96 x 96 sphere
    assert truncation < 0.005  # DESIGN.md: 0.3 % for forest at 9 bands
    # No bias: mapping, rotation and radiance scale agree with Cycles to well under the noise.
    np.testing.assert_allclose(np.median(cycles / truth, axis=0), 1.0, atol=CYCLES_BIAS)
    # Independent errors add in quadrature; 10 % slack for the finite sample of pixels.
    assert agreement < 1.1 * math.hypot(noise, truncation)
    # And the test can fail: the same lighting turned 180 degrees is far off.
    flipped = irradiance.evaluate(coefficients(world), n * [-1, -1, 1]) / math.pi
    assert metrics.errors(flipped, cycles)["rel_rms"] > 0.2


def test_saved_file_renders_live_with_auto_run_disabled(extension, tmp_path):
    """Reopen a saved file with Auto Run Python Scripts off: the drivers still read the World."""
    environment_world(load_bundled("city"), name="Saved world")
    assert bpy.ops.basis_lighting.project_world(bands=5) == {"FINISHED"}
    preview_scene()
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    canary = bpy.data.objects.new("Python canary", None)
    canary["value"] = 0.0
    canary.driver_add('["value"]').driver.expression = "__import__('math').pi"  # needs Python
    bpy.context.scene.collection.objects.link(canary)
    with reopened_without_auto_run(str(tmp_path / "saved.blend")):
        assert bpy.app.autoexec_fail  # Python really was blocked for this file
        world = bpy.context.scene.world
        assert world.name == "Saved world"
        bpy.context.scene.eevee.taa_render_samples = 1
        passes, mask = render(str(tmp_path / "reopened.exr"))
        check_render(passes, mask, coefficients(world))
        values = list(world["basis_lighting"]["sh"])
        values[0:3] = [v * 1.5 for v in values[0:3]]  # brighter mean: the next render follows
        world["basis_lighting"]["sh"] = values
        world.update_tag()
        after, mask2 = render(str(tmp_path / "reopened-edited.exr"))
        check_render(after, mask & mask2, coefficients(world))
        assert np.median(after["Combined"][mask & mask2] / passes["Combined"][mask & mask2]) > 1.1
