"""Long projections: progress, cancel, and the stored coefficients (under bpy).

The operator's modal loop needs a window (timer and Esc events), which background mode does
not have; these tests drive the same job the modal loop polls and cancels.
"""
import time

import bpy
import numpy as np

from basis_lighting.addon.core.model import fit
from tests.blender.scene import environment_world, extension_module, load_bundled

PARAMS = {"method": "SH", "bands": 17, "window": "NONE"}


def big_reading(world, factor=4):
    """The world as the operator reads it, its image upscaled to 4k so the job takes a while."""
    reading = projecting().read(world)
    reading.light.pixels = np.repeat(np.repeat(reading.light.pixels, factor, axis=0), factor, axis=1)
    return reading


def projecting():
    return extension_module("addon.blender.projecting")


def test_cancelling_a_long_projection_keeps_the_old_coefficients(extension):
    world = environment_world(load_bundled("forest"), name="Cancel world")
    assert bpy.ops.basis_lighting.project_world(bands=3) == {"FINISHED"}
    before = world["basis_lighting"].to_dict()
    job = projecting().start(big_reading(world), PARAMS)
    while job.fraction == 0.0 and not job.done:
        time.sleep(0.005)
    job.cancel()
    assert job.wait(timeout=60)  # liveness only; README gives the measured latency
    # It stopped at a progress report, before the end, and handed nothing back to store.
    assert job.cancelled and job.result is None and job.error is None and job.fraction < 1.0
    assert world["basis_lighting"].to_dict() == before


def test_a_job_reports_progress_and_gives_what_execute_gives(extension):
    world = environment_world(load_bundled("city"), name="Job world")
    job = projecting().start(big_reading(world), PARAMS)
    seen = []
    while not job.done:
        seen.append(job.fraction)
        time.sleep(0.002)
    assert job.error is None and not job.cancelled and job.fraction == 1.0
    assert seen == sorted(seen) and len(set(seen)) > 3  # several steps, never backwards
    result, choice = job.result
    light = big_reading(world).light
    expected = fit.project_sh(light.pixels, light.layout, 17)
    np.testing.assert_array_equal(result.coeffs, expected.coeffs)
    assert result.bands == 17 and choice is None


def test_an_export_job_reports_progress_and_writes_what_execute_writes(extension, tmp_path):
    world = environment_world(load_bundled("forest"), name="Export job world")
    assert bpy.ops.basis_lighting.project_world(bands=3) == {"FINISHED"}
    path = str(tmp_path / "forest.gltf")
    job = extension_module("addon.blender.exporting").start(world, world["basis_lighting"].to_dict(), "gltf",
                                                            str(tmp_path / "forest.json"))
    seen = []
    while not job.done:
        seen.append(job.fraction)
        time.sleep(0.002)
    assert job.error is None and job.fraction == 1.0
    assert seen == sorted(seen) and len(set(seen)) > 3  # the prefilter's levels and chunks, never backwards
    # The operator without a window exports here and now: the same bytes.
    assert bpy.ops.basis_lighting.export(filepath=str(tmp_path / "again.gltf"), kind="GLTF") == {"FINISHED"}
    assert open(path).read() == open(tmp_path / "again.gltf").read()
