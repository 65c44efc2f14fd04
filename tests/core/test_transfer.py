"""SH transfer bakes against closed forms: the rays' distribution, the exact ends (nothing or
everything occluded) and a vertex under a sphere, whose shadowed integrals are analytic."""
import math

import numpy as np
import pytest

from basis_lighting.addon.core import progress
from basis_lighting.addon.core.basis import sh
from basis_lighting.addon.core.transfer import rays
from basis_lighting.addon.core.transfer import sh as transfer
from tests.samples import random_directions
from tests.tolerances import FLOAT64

# float32 storage of a transfer vector whose entries are at most 1/sqrt(pi): 2^-24 relative.
FLOAT32_TRANSFER = 1e-7


def sphere_caster(centre, radius):
    """Exact occlusion by one sphere: the independent truth a ray caster must match."""
    def occluded(origins, dirs):
        oc = origins - centre
        b = np.einsum("ij,ij->i", oc, dirs)
        disc = b * b - (np.einsum("ij,ij->i", oc, oc) - radius * radius)
        root = np.sqrt(np.maximum(disc, 0.0))
        return (disc > 0) & (-b + root > 0)
    return occluded


def baked(points, normals, occluded, bands, count=256):
    return progress.drain(transfer.bake(points, normals, occluded, bands, count))


def test_rays_are_cosine_distributed():
    # Under a cosine distribution E[cos] = 2/3 and E[cos^2] = 1/2; 256 Fibonacci points
    # integrate these smooth functions to about 1e-4 (a random set would be off by 2 %).
    d = rays.disk(256)
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0, atol=FLOAT64)
    assert abs(d[:, 2].mean() - 2 / 3) < 5e-4 and abs((d[:, 2] ** 2).mean() - 0.5) < 5e-4
    n = random_directions(50)
    w = rays.directions(n, 0, 64)
    assert (np.einsum("vdk,vk->vd", w, n) >= 0).all()
    assert np.allclose(np.linalg.norm(w, axis=2), 1.0, atol=FLOAT64)


def test_chunks_bound_the_rays():
    spans = rays.chunks(100_000, 256)
    assert spans[0][0] == 0 and spans[-1][1] == 100_000
    assert all(a[1] == b[0] for a, b in zip(spans, spans[1:]))
    assert max((e - s) * 256 for s, e in spans) <= rays.RAYS_PER_CHUNK


@pytest.mark.parametrize("bands", [1, 3, 9])
def test_open_sky_is_the_lambert_kernel_exactly(bands):
    n = random_directions(300, seed=3)
    t = baked(np.zeros((300, 3)), n, lambda o, d: np.zeros(len(o), bool), bands)
    assert np.abs(t - transfer.unshadowed(n, bands)).max() < FLOAT32_TRANSFER


def test_a_vertex_that_sees_nothing_is_zero_not_noise():
    n = random_directions(100, seed=4)
    t = baked(np.zeros((100, 3)), n, lambda o, d: np.ones(len(o), bool), 5)
    assert not t.any()


def test_no_normal_is_zero():
    t = baked(np.zeros((3, 3)), np.array([[0.0, 0, 0], [0, 0, 1], [0, 0, 1e-20]]),
              lambda o, d: np.zeros(len(o), bool), 3)
    assert not t[0].any() and not t[2].any() and t[1].any()


def test_under_a_sphere_matches_the_closed_form():
    # A ground point (normal +z) under a sphere of angular radius a at the zenith. Occluding the
    # cap removes pi sin^2 a of the cosine integral, so for unit radiance B = cos^2 a; against
    # z-shaped radiance Y_10 = c z, T_10 = 2 c cos^3 a / 3. 256 rays per vertex estimate a cap
    # edge to about 0.5 %; over 200 vertices (each turned differently) the mean is within 0.2 %.
    a = math.radians(35.0)
    count = 200
    points = np.column_stack([np.linspace(-1e-3, 1e-3, count), np.zeros(count), np.zeros(count)])
    t = baked(points, np.tile([0.0, 0, 1], (count, 1)), sphere_caster(np.array([0, 0, 1.0]), math.sin(a)), 3)
    constant = np.zeros((9, 3))
    constant[0] = math.sqrt(4 * math.pi)  # L = 1 everywhere
    b = transfer.relight(t, constant)[:, 0]
    assert abs(b.mean() - math.cos(a) ** 2) < 2e-3 and np.abs(b - math.cos(a) ** 2).max() < 0.01
    c = math.sqrt(3 / (4 * math.pi))
    assert abs(t[:, sh.index(1, 0)].mean() - 2 * c * math.cos(a) ** 3 / 3) < 2e-3
    # Symmetry about z: the x and y terms vanish up to the rays' noise.
    assert abs(t[:, sh.index(1, 1)].mean()) < 2e-3 and abs(t[:, sh.index(1, -1)].mean()) < 2e-3


def test_relight_pads_missing_bands_with_zero():
    t = np.random.default_rng(0).normal(size=(4, 9)).astype(np.float32)
    l = np.random.default_rng(1).normal(size=(16, 3))
    assert np.allclose(transfer.relight(t, l), np.maximum(t @ l[:9], 0), rtol=1e-5)
    assert np.allclose(transfer.relight(t, l[:4]), np.maximum(t[:, :4] @ l[:4], 0), rtol=1e-5)
    assert (transfer.relight(t, l) == 0).any()  # random signs: some are clamped


def test_reference_of_an_open_sky_is_the_brute_force_irradiance():
    # Without occluders the dense reference is the brute-force integral over the same lights
    # (which sums its cosines in float32: 1e-6 relative).
    from basis_lighting.addon.core.basis import irradiance
    from basis_lighting.addon.core.transfer import reference
    from tests.samples import sun_world
    img = sun_world(64, sun=(0.3, 0.2, 0.9), radius_deg=3.0) + np.float32(0.5)
    dirs, power = reference.lights(img, "EQUIRECTANGULAR")
    n = random_directions(64, seed=5)
    b = progress.drain(reference.shadowed(np.zeros((64, 3)), n, lambda o, d: np.zeros(len(o), bool), dirs, power))
    truth = irradiance.brute_force(dirs, power, np.ones(len(dirs)), n) / math.pi
    np.testing.assert_allclose(b, truth, rtol=1e-6)
    # Everything occluded: black.
    assert not progress.drain(reference.shadowed(np.zeros((64, 3)), n, lambda o, d: np.ones(len(o), bool),
                                                 dirs, power)).any()


def test_choose_takes_the_smallest_band_count_that_meets_the_tolerance():
    from basis_lighting.addon.core.transfer import choose
    rng = np.random.default_rng(2)
    t = np.abs(rng.normal(size=(500, 16))).astype(np.float32)
    coeffs = np.abs(rng.normal(size=(16, 3)))
    coeffs[4:9] *= 0.01  # band 2 adds 1 % of the light, band 3 much more
    truth = t @ coeffs
    picked = choose.choose(t, coeffs, truth, tolerance=0.2)
    assert picked.errors[4]["rel_rms"] < 1e-6 and picked.met  # all 4 bands: exact up to float32
    # Every band count is measured; the smallest under the tolerance wins, not the most accurate.
    assert picked.bands == min(n for n, e in picked.errors.items() if e["rel_rms"] <= 0.2)
    strict = choose.choose(t, coeffs, truth * 2.0, tolerance=0.01)  # nothing can meet a wrong truth
    assert not strict.met and strict.bands == min(strict.errors, key=lambda n: strict.errors[n]["rel_rms"])


def test_one_bounce_off_a_uniform_enclosure():
    # A vertex whose rays all hit surfaces of albedo 0.5, each with the same direct transfer t0,
    # gets 0.5 t0 back (cosine-distributed rays weigh 1/D), up to float32 sums of 256 terms
    # (1e-5 relative); rays that miss add nothing.
    n = random_directions(40, seed=6)
    t0 = np.tile(transfer.unshadowed(np.array([[0.0, 0, 1]]), 3), (7, 1))
    everything = lambda o, d: (np.ones(len(o), bool), np.arange(len(o)) % 7)
    t1 = progress.drain(transfer.bounce(np.zeros((40, 3)), n, everything, t0, np.full(7, 0.5)))
    np.testing.assert_allclose(t1, 0.5 * np.broadcast_to(t0[0], t1.shape), rtol=1e-5)
    nothing = lambda o, d: (np.zeros(len(o), bool), np.full(len(o), -1))
    assert not progress.drain(transfer.bounce(np.zeros((40, 3)), n, nothing, t0, np.full(7, 0.5))).any()
    # Half the rays hit: half the bounce.
    half = lambda o, d: (np.arange(len(o)) % 2 == 0, np.zeros(len(o), int))
    t_half = progress.drain(transfer.bounce(np.zeros((40, 3)), n, half, t0, np.full(7, 0.5)))
    np.testing.assert_allclose(t_half, 0.25 * np.broadcast_to(t0[0], t1.shape), rtol=1e-5)
