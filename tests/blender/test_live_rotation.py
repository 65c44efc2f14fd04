"""Turning the world's Mapping rotation updates the preview without re-projecting (under bpy)."""
import math
import time

import bpy
import numpy as np

from basis_lighting.addon.core.basis import haar, irradiance, rotation
from basis_lighting.addon.core.image import pixels
from basis_lighting.addon.core.model import fit
from tests.blender.scene import (coefficients, environment_world, fp16_normal_budget, load_bundled, preview_scene,
                                 render, unit)
from tests.data import read_exr

START, TURNED = (0.0, 0.0, math.radians(30)), (math.radians(10), 0.0, math.radians(120))


def turn(world, euler):
    """Sets the Mapping rotation as an artist would; returns the depsgraph update time."""
    mapping = next(n for n in world.node_tree.nodes if n.type == "MAPPING")
    mapping.inputs["Rotation"].default_value = euler
    t0 = time.perf_counter()
    bpy.context.view_layer.update()
    return time.perf_counter() - t0


def check(passes, mask, model, tolerance):
    normals = passes["Normal"][mask].astype(np.float64)
    predicted = model(unit(normals))
    diff = np.abs(passes["Combined"][mask] - predicted)
    assert (diff <= tolerance * np.abs(predicted) + fp16_normal_budget(model, normals)).all()


def test_sh_preview_follows_the_mapping_rotation(extension, hdris, tmp_path):
    world = environment_world(load_bundled("forest"), name="Turning SH", rotation=START)
    assert bpy.ops.basis_lighting.project_world(bands=3) == {"FINISHED"}
    stored = coefficients(world).copy()
    preview_scene()
    bpy.context.scene.eevee.taa_render_samples = 1
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    seconds = turn(world, TURNED)
    passes, mask = render(str(tmp_path / "turned.exr"))
    np.testing.assert_array_equal(coefficients(world), stored)  # nothing was re-projected
    # Truth, independently: projecting the image afresh under the new rotation.
    img, _ = pixels.sanitize(read_exr(hdris["forest"]))
    fresh = fit.project_sh(img, bands=3, image_from_world=rotation.euler_xyz(TURNED)).coeffs
    check(passes, mask, lambda n: irradiance.evaluate(fresh, n) / math.pi, 0.005)
    print(f"\nMapping rotation change: depsgraph update {1e3 * seconds:.1f} ms, no projection")


def test_haar_preview_follows_the_mapping_rotation(extension, tmp_path):
    world = environment_world(load_bundled("forest"), name="Turning Haar", rotation=START)
    assert bpy.ops.basis_lighting.project_world(method="HAAR", terms=128) == {"FINISHED"}
    from basis_lighting.addon.core.record import storage
    n, index, rgb = storage.haar_terms(world["basis_lighting"].to_dict())
    preview_scene()
    bpy.context.scene.eevee.taa_render_samples = 1
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    turn(world, TURNED)
    passes, mask = render(str(tmp_path / "turned.exr"))
    # The stored terms describe the world turned by START; seen under TURNED they are read at
    # M0^T M1 n. Haar does not rotate exactly, so this is the model's own rotated lighting.
    m0, m1 = rotation.euler_xyz(START), rotation.euler_xyz(TURNED)
    model = lambda v: haar.irradiance_of(index, rgb, n, v @ (m0.T @ m1).T) / math.pi
    check(passes, mask, model, 0.01)
