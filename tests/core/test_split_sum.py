"""The split-sum environment BRDF (core.basis.split_sum) against truth computed another way: a
mirror's Fresnel in closed form, and a brute-force integral of the GGX BRDF over a grid of light
directions (not of half vectors, as the table's sampler draws them)."""
import numpy as np
import pytest

from addon.core.basis import split_sum


def brute_force(n_v, roughness, steps=(1200, 240)):
    """(A, B) = the hemisphere integral of D G2 Fresnel-part / (4 n.l n.v) n.l over a midpoint grid
    in (cos theta_l, phi_l)."""
    alpha = roughness ** 2
    cos_l = (np.arange(steps[0]) + 0.5) / steps[0]
    phi = (np.arange(steps[1]) + 0.5) / steps[1] * 2 * np.pi
    c, p = np.meshgrid(cos_l, phi, indexing="ij")
    s = np.sqrt(1 - c * c)
    l = np.stack([s * np.cos(p), s * np.sin(p), c], -1)
    v = np.array([np.sqrt(1 - n_v * n_v), 0.0, n_v])
    h = l + v
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    n_h, v_h = h[..., 2], h @ v
    d = alpha ** 2 / (np.pi * (n_h ** 2 * (alpha ** 2 - 1) + 1) ** 2)
    g2 = 1 / (1 + split_sum.smith_lambda(n_v, alpha) + split_sum.smith_lambda(c, alpha))
    f = d * g2 / (4 * c * n_v) * c  # the BRDF without Fresnel, times n.l
    fc = (1 - v_h) ** 5
    area = (1 / steps[0]) * (2 * np.pi / steps[1])  # d(cos theta) d(phi)
    return float(np.sum(f * (1 - fc)) * area), float(np.sum(f * fc) * area)


def test_a_mirror_reflects_schlicks_fresnel_at_the_view_angle():
    n_v = np.linspace(0.05, 1, 12)
    a, b = split_sum.integrate(n_v, np.zeros_like(n_v), samples=64)
    np.testing.assert_allclose(a, 1 - (1 - n_v) ** 5, atol=1e-6)  # G2 = 1 and h = n exactly
    np.testing.assert_allclose(b, (1 - n_v) ** 5, atol=1e-6)


@pytest.mark.parametrize("n_v,roughness", [(0.9, 0.3), (0.5, 0.5), (0.2, 0.5), (0.7, 0.8), (0.3, 1.0), (0.05, 0.9)])
def test_the_table_matches_a_brute_force_integral(n_v, roughness):
    """The quadrature itself within 2e-4 of the brute-force grid (whose own error at these lobes
    is under 1e-4: doubling its steps moves it less; sharper lobes than roughness 0.3 need a far
    finer grid, and the mirror's limit is checked in closed form above), and the table's bilinear
    lookup between 32^2 samples within 4e-3 (measured up to 1.9e-3, where A bends fastest)."""
    want = brute_force(n_v, roughness)
    np.testing.assert_allclose(split_sum.integrate(n_v, roughness, samples=1 << 16), want, atol=2e-4)
    np.testing.assert_allclose(split_sum.lookup(split_sum.table(), n_v, roughness), want, atol=4e-3)


def test_white_furnace_never_gains_energy():
    """A + B with F0 = 1 is single-scattering GGX's directional albedo: 1 for a mirror, at most 1
    anywhere (Smith's microfacets lose light, never make it), and below 1 once rough."""
    a, b = split_sum.table()
    total = a + b
    assert total.max() <= 1 + 1e-3
    np.testing.assert_allclose(total[0, 1:], 1.0, atol=1e-3)
    assert total[-1].max() < 0.96
