"""Projection of images onto SH against analytic results and brute-force sums (no Blender)."""
import math
import tracemalloc

import numpy as np
import pytest

from basis_lighting.addon.core.basis import irradiance, projection, rotation, sh
from basis_lighting.addon.core.image import sphere
from tests.samples import random_directions
from tests.tolerances import FLOAT64


# Exact pixel integrals leave only float32 rounding of the row sums (~1e-7).
FLOAT32_ROW_SUMS = 1e-6
# A 16k image: 1.3e8 float32 pixels summed in chunks, so rounding reaches 1e-5 absolute.
FLOAT32_16K = 1e-5
# rotate() integrates by a quadrature in float64: 1e-10 of the coefficients' sum even at 17 bands.
ROTATION_ROUNDING = 1e-10
# float64 pixels against a 24-point rule per pixel: only the rule's own error (~1e-10) remains.
FLOAT64_PIXELS = 1e-9


def relative(a, ref):
    return np.linalg.norm(a - ref) / np.linalg.norm(ref)


def pixel_integral_reference(img, bands, q=4):
    """Brute force: sum over pixels of L_p * (integral of Y over pixel p), each integral by a
    q x q Gauss-Legendre rule in (theta, phi) inside the pixel, with the mapping of DESIGN.md."""
    height, width = img.shape[:2]
    x, w = np.polynomial.legendre.leggauss(q)
    dt, dp = math.pi / height, 2 * math.pi / width
    theta = ((np.arange(height)[:, None] + 0.5) + 0.5 * x) * dt  # polar angle, top row first
    phi = math.pi - ((np.arange(width)[:, None] + 0.5) + 0.5 * x) * dp
    t, p = theta.reshape(-1), phi.reshape(-1)
    d = np.stack(np.broadcast_arrays(np.sin(t)[:, None] * np.cos(p), np.sin(t)[:, None] * np.sin(p),
                                     np.cos(t)[:, None]), -1)
    wt = (np.sin(t) * np.tile(w, height) * dt / 2)[:, None] * np.tile(w, width)[None] * dp / 2
    out = np.zeros((bands * bands, 3))
    for r in range(height):  # one pixel row of q sub-rows at a time keeps memory small
        sl = slice(r * q, (r + 1) * q)
        y = sh.evaluate(d[sl].reshape(-1, 3), bands).reshape(q, width, q, -1)
        per_pixel = np.einsum("awbi,awb->wi", y, wt[sl].reshape(q, width, q))
        out += per_pixel.T @ img[r, :, :3].astype(np.float64)
    return out


def test_constant_world_gives_pi_l():
    radiance = np.array([0.5, 2.0, 7.25])
    for shape in [(1, 1), (2, 4), (64, 128), (7, 5)]:
        img = np.broadcast_to(radiance.astype(np.float32), shape + (3,))
        e = irradiance.evaluate(projection.project_equirect(img, 3), random_directions(100))
        np.testing.assert_allclose(e, np.pi * radiance[None].repeat(100, 0), rtol=FLOAT32_ROW_SUMS)


@pytest.mark.parametrize("bands", [3, 5, 9, 17])
def test_band_limited_function_reprojects(bands):
    rng = np.random.default_rng(bands)
    c = rng.normal(size=(bands * bands, 3))
    height, width = 1024, 2048
    # Synthesised separably from the (separately verified) basis, on this file's own mapping.
    z = np.cos(math.pi * (np.arange(height) + 0.5) / height)
    phi = math.pi - 2 * math.pi * (np.arange(width) + 0.5) / width
    p, t = sh.legendre(z, bands), sh.trig(phi, bands)
    img = np.stack([(p * c[:, k]) @ t.T for k in range(3)], -1)
    # Columns integrate trig polynomials exactly; rows use the exact band solid angle with the
    # Legendre value at the row centre, a midpoint rule whose error is ~ l^2 (pi/H)^2 / 24.
    tolerance = bands**2 * (math.pi / height) ** 2 / 24 * 4
    assert relative(projection.project_equirect(img, bands), c) < tolerance


@pytest.mark.parametrize("bands", [3, 9, 17])
def test_fast_path_equals_pixel_integrals(bands):
    # Both kernels (interleaved RGBA for low bands, folded planar for high) against the
    # brute-force pixel integrals; the 6-point rule is exact to ~1e-12 for these pixel sizes,
    # so what remains is the float32 rounding of the row sums.
    img = np.random.default_rng(1).random((40, 80, 4)).astype(np.float32) ** 4 * 50
    reference = pixel_integral_reference(img, bands, q=6)
    assert relative(projection.project_equirect(img, bands), reference) < FLOAT32_ROW_SUMS


def test_odd_width_small_and_half_float_inputs():
    for shape in [(31, 63), (3, 5), (1, 2)]:
        img = np.random.default_rng(2).random(shape + (3,))
        # 24 points per pixel: a 1x2 image's pixels span 9 oscillations of the top band.
        reference = pixel_integral_reference(img, 9, q=24)
        assert relative(projection.project_equirect(img, 9), reference) < FLOAT64_PIXELS, shape
    half = np.random.default_rng(3).random((16, 32, 3)).astype(np.float16)
    assert relative(projection.project_equirect(half, 9), pixel_integral_reference(half, 9)) < FLOAT32_ROW_SUMS


def test_bundled_hdris_match_brute_force(hdris):
    from tests.data import read_exr
    for name, path in hdris.items():
        img = read_exr(path)
        # q = 2 is exact to ~1e-12 at 3 bands on 512-row images (4th-order rule, tiny rows).
        reference = pixel_integral_reference(img, 3, q=2)
        assert relative(projection.project_equirect(img, 3), reference) < FLOAT32_ROW_SUMS, name


@pytest.mark.parametrize("bands", [3, 9, 17])
def test_float32_4k_matches_float64(forest, bands):
    # google/spherical-harmonics drifts 5 % here by accumulating in float32 (DESIGN.md).
    img = np.repeat(np.repeat(forest, 4, axis=0), 4, axis=1)  # 4096 x 2048
    reference = projection.project_equirect(img.astype(np.float64), bands)
    assert relative(projection.project_equirect(img, bands), reference) < FLOAT32_ROW_SUMS


def test_16k_image_bounded_memory():
    # 16384 x 8192 float32 RGB is 1.6 GB; the projection may add only chunk-sized buffers.
    height, width = 8192, 16384
    img = np.empty((height, width, 3), np.float32)
    z, _ = sphere.equirect_rows(height)
    x_over_s = np.cos(sphere.equirect_phi(width)).astype(np.float32)
    img[:] = 1.0
    img[..., 0] += np.sqrt(1 - z * z).astype(np.float32)[:, None] * x_over_s  # 1 + x in red
    for bands in (3, 17):  # both kernels
        tracemalloc.start()
        c = projection.project_equirect(img, bands)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        # Measured: 8 MiB (3 bands, interleaved) and 61 MiB (17 bands, one 24 MiB chunk de-interleaved).
        assert peak < 128 << 20, f"peak extra memory {peak / 2**20:.0f} MiB at {bands} bands"
        expected = np.zeros((bands * bands, 3))
        expected[0] = math.sqrt(4 * math.pi)
        expected[3, 0] = math.sqrt(4 * math.pi / 3)
        np.testing.assert_allclose(c, expected, atol=FLOAT32_16K)


def test_mirror_ball_solid_angles_and_projection():
    size = 512
    dirs, w = sphere.mirrorball_grid(size, size)
    # Rim pixels are 4x4 sub-sampled: the disk's area is right to ~1/(size * 16).
    assert abs(w.sum() - 4 * math.pi) < 4 * math.pi / size
    # Independent forward map (Cycles' mirrorball_to_direction) of a smooth world.
    c = np.random.default_rng(3).normal(size=(9, 3))
    x = (np.arange(size) + 0.5) / size * 2 - 1
    zz = 1 - (np.arange(size) + 0.5) / size * 2
    X, Z = np.meshgrid(x, zz)
    ny = -np.sqrt(np.clip(1 - X**2 - Z**2, 0, None))
    n = np.stack([X, ny, Z], -1)
    d = 2 * (-ny)[..., None] * n - np.array([0, -1, 0])
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    img = (sh.evaluate(d.reshape(-1, 3), 3) @ c).reshape(size, size, 3)
    got = projection.project(img, "MIRROR_BALL", 3)
    # The map is singular at the rim (all of it is the +y direction): 0.5 % is the rim's share.
    assert relative(got, c) < 5e-3


@pytest.mark.parametrize("bands", [3, 9, 17])
def test_rotation_is_exact(bands):
    c = np.random.default_rng(4).normal(size=(bands * bands, 3))
    m = rotation.euler_xyz([0.3, -1.1, 2.5])
    d = random_directions(300, seed=5)
    # rotate() gives the coefficients of d -> f(M d): check pointwise at random directions.
    np.testing.assert_allclose(sh.evaluate(d, bands) @ rotation.rotate(c, m),
                               sh.evaluate(d @ m.T, bands) @ c, atol=ROTATION_ROUNDING * np.abs(c).sum())


def test_euler_matches_blender_convention():
    # Blender's XYZ Euler (mathutils.Euler((a, b, c), 'XYZ').to_matrix()) is Rz(c) Ry(b) Rx(a).
    m = rotation.euler_xyz([math.pi / 2, 0, 0])
    np.testing.assert_allclose(m @ [0, 1, 0], [0, 0, 1], atol=FLOAT64)
    m = rotation.euler_xyz([math.pi / 2, 0, math.pi / 2])
    np.testing.assert_allclose(m @ [0, 1, 0], [0, 0, 1], atol=FLOAT64)
    np.testing.assert_allclose(m @ [1, 0, 0], [0, 1, 0], atol=FLOAT64)
