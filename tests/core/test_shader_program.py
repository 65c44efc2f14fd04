"""The node group's math, run in numpy, against the irradiance it must reproduce (no Blender)."""
import numpy as np
import pytest

from basis_lighting.addon.core.basis import irradiance, shader_program
from tests.samples import random_directions
from tests.tolerances import FLOAT64


@pytest.mark.parametrize("bands", [1, 2, 3, 4, 5, 9, 13])
def test_program_reproduces_irradiance(bands):
    c = np.random.default_rng(bands).normal(size=(bands * bands, 3))
    n = random_directions(500)
    expected = irradiance.evaluate(c, n)
    got = shader_program.run(shader_program.build(bands), c, n)
    np.testing.assert_allclose(got, expected, atol=FLOAT64 * np.abs(expected).max())


def test_program_is_as_small_as_the_model():
    # Band 4 (l = 3) has A_3 = 0: a 4-band model needs exactly the 3-band program.
    three, four = shader_program.build(3), shader_program.build(4)
    assert len(three.ops) == len(four.ops) and len(three.terms) == len(four.terms) == 9
    assert len(shader_program.build(1).ops) == 0
    sizes = [len(shader_program.build(b).ops) for b in (3, 5, 7, 9)]
    assert sizes == sorted(sizes) and sizes[0] < 20
