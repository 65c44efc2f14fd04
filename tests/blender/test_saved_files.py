"""Files that survive: reopening with Auto Run off, and disabling the extension (under bpy)."""
import math

import bpy
import numpy as np

from basis_lighting.addon.core.basis import irradiance
from tests.blender.scene import (MODULE, coefficients, environment_world, load_bundled, preview_scene, render,
                                 reopened_without_auto_run)


# The same scene rendered again (the irradiance map packed in the file): EEVEE is deterministic
# here, so only float32 output rounding may differ.
SAME_RENDER = 1e-6


def haar_scene():
    world = environment_world(load_bundled("courtyard"), name="Saved Haar")
    assert bpy.ops.basis_lighting.project_world(method="HAAR", terms=64, face_size="32") == {"FINISHED"}
    preview_scene()
    bpy.context.scene.eevee.taa_render_samples = 1
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    return world


def test_reopened_haar_file_renders_the_same_pixels(extension, tmp_path):
    haar_scene()
    before, mask = render(str(tmp_path / "before.exr"))
    with reopened_without_auto_run(str(tmp_path / "haar.blend")):
        after, mask2 = render(str(tmp_path / "after.exr"))
    assert (mask == mask2).all()
    np.testing.assert_allclose(after["Combined"][mask], before["Combined"][mask], rtol=0, atol=SAME_RENDER)


def test_disabled_extension_keeps_data_and_reenabling_restores_live_updates(extension, tmp_path):
    world = environment_world(load_bundled("forest"), name="Disabled SH")
    assert bpy.ops.basis_lighting.project_world(bands=3) == {"FINISHED"}
    preview_scene()
    bpy.context.scene.eevee.taa_render_samples = 1
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    bpy.ops.preferences.addon_disable(module=MODULE)
    try:
        # SH needs no extension code: the drivers read the World, so edits still show.
        values = list(world["basis_lighting"]["sh"])
        values[0:3] = [1.3 * v for v in values[0:3]]
        world["basis_lighting"]["sh"] = values
        world.update_tag()
        passes, mask = render(str(tmp_path / "sh.exr"))
        n = passes["Normal"][mask].astype(np.float64)
        predicted = irradiance.evaluate(coefficients(world), n / np.linalg.norm(n, axis=1, keepdims=True)) / math.pi
        assert np.median(np.abs(passes["Combined"][mask] - predicted) / predicted) < 1e-3

        # Haar needs the extension's sync: a term edited while disabled is not shown...
        haar_world = haar_scene_disabled(tmp_path)
        group = haar_world["basis_lighting"]
        stale, mask = render(str(tmp_path / "stale.exr"))
        group["haar_rgb"] = [0.5 * v for v in group["haar_rgb"]]
        haar_world.update_tag()
        still, _ = render(str(tmp_path / "still.exr"))
        np.testing.assert_allclose(still["Combined"][mask], stale["Combined"][mask], atol=SAME_RENDER)
    finally:
        bpy.ops.preferences.addon_enable(module=MODULE)
    # ...until it is enabled again: the next render resyncs the map from the stored terms.
    fresh, mask2 = render(str(tmp_path / "fresh.exr"))
    ratio = np.median(fresh["Combined"][mask & mask2] / stale["Combined"][mask & mask2])
    assert abs(ratio - 0.5) < 0.01


def haar_scene_disabled(tmp_path):
    """A Haar preview built while enabled, re-rendered while the extension is off."""
    bpy.ops.preferences.addon_enable(module=MODULE)
    world = haar_scene()
    bpy.ops.preferences.addon_disable(module=MODULE)
    return world
