"""Prefiltered specular mip chains against a brute-force GGX convolution of the HDRI itself."""
import math

import numpy as np
import pytest

from basis_lighting.addon.core.basis import rotation, specular
from basis_lighting.addon.core.image import cubemap, sphere
from basis_lighting.addon.core.image import pixels as px
from basis_lighting.addon.core.model import fit
from tests.data import bundled_hdris, read_exr

SIZE = 128  # the panel's level 0: levels of 128, 64, 32, 16 at roughness 0, 1/3, 2/3, 1
DIRECTIONS = 64  # texel centres checked per level, seeded
# The bound; measured 0.10-0.72 % at roughness 1/3 (courtyard worst), under 0.13 % above.
PREFILTER = 0.01


def ggx_reference(rgb, r, roughness, chunk=1 << 16):
    """At unit directions r: the sum over every pixel of the lat-long image of L dOmega D(h)
    (r.l)+ divided by the sum of the weights, D the GGX distribution (alpha = roughness^2) of the
    half vector h = (r + l) / |r + l|, with n = v = r."""
    dirs, omega = sphere.equirect_grid(*rgb.shape[:2])  # float32 below: chunk sums good to 1e-6
    dirs, omega, rgb = (a.astype(np.float32) for a in (dirs.reshape(-1, 3), omega.reshape(-1), rgb.reshape(-1, 3)))
    r, a2 = r.astype(np.float32), np.float32(roughness**4)
    total = np.zeros((len(r), 4))
    for s in range(0, len(dirs), chunk):
        cos = r @ dirs[s : s + chunk].T
        nh = (1 + cos) / np.sqrt(np.maximum(2 + 2 * cos, np.float32(1e-12)))  # r . h
        d = a2 / (np.float32(math.pi) * (nh * nh * (a2 - 1) + 1) ** 2)
        w = d * np.maximum(cos, 0) * omega[s : s + chunk]
        total += np.concatenate([w @ rgb[s : s + chunk], w.sum(1, keepdims=True)], axis=1)
    return total[:, :3] / total[:, 3:]


@pytest.fixture(scope="module", params=sorted(bundled_hdris()))
def chain(request):
    rgb, _ = px.sanitize(read_exr(bundled_hdris()[request.param]))
    return rgb, fit.prefilter(rgb, size=SIZE)


def test_the_ladder_maps_levels_evenly_onto_roughness():
    assert specular.ladder(SIZE) == [(128, 0.0), (64, 1 / 3), (32, 2 / 3), (16, 1.0)]
    assert specular.ladder(16) == [(16, 0.0)]


def test_every_blurred_level_matches_brute_force(chain):
    rgb, levels = chain
    rng = np.random.default_rng(12)
    for roughness, cube in levels[1:]:
        n = cube.shape[1]
        pick = rng.choice(6 * n * n, DIRECTIONS, replace=False)
        got = cube.reshape(-1, 3)[pick]
        want = ggx_reference(rgb, cubemap.directions(n).reshape(-1, 3)[pick], roughness)
        assert np.sqrt(np.mean((got - want) ** 2)) <= PREFILTER * np.sqrt(np.mean(want**2)), roughness


def test_roughness_zero_is_the_radiance_with_its_energy(chain):
    rgb, levels = chain
    roughness, top = levels[0]
    _, omega = sphere.equirect_grid(*rgb.shape[:2])
    energy = (rgb * omega[..., None]).sum((0, 1))
    assert roughness == 0.0 and top.shape == (6, SIZE, SIZE, 3)
    # Energy-exact resampling: the same sum, to float64 rounding of a million terms.
    np.testing.assert_allclose((top * cubemap.solid_angles(SIZE)[None, ..., None]).sum((0, 1, 2)), energy, rtol=1e-9)


def test_a_constant_world_stays_constant_and_a_turn_turns_the_chain():
    flat = fit.prefilter(np.full((256, 512, 3), 0.5, np.float32), size=64)
    for _, cube in flat[1:]:
        # The weights partition the sphere: constant up to float32 sums and the resampler's share
        # of each pixel per texel (measured 1.2e-5).
        np.testing.assert_allclose(cube, 0.5, rtol=1e-4)
    sky = np.zeros((64, 128, 3), np.float32)
    sky[20:24, 30:34] = 100.0  # a small bright patch
    turn = rotation.euler_xyz(np.array([0.0, 0.0, math.pi / 2]))  # 90 degrees about Z
    plain, turned = fit.prefilter(sky, size=32), fit.prefilter(sky, size=32, image_from_world=turn)
    for (_, a), (_, b) in zip(plain[1:], turned[1:]):
        peak_a = cubemap.directions(a.shape[1]).reshape(-1, 3)[np.argmax(a.sum(-1))]
        peak_b = cubemap.directions(b.shape[1]).reshape(-1, 3)[np.argmax(b.sum(-1))]
        # The world sees the patch where image direction = M world direction puts it.
        assert peak_b @ (turn.T @ peak_a) > 0.99
