"""The split-sum environment BRDF (core.basis.split_sum) against truth computed another way: a
mirror's Fresnel in closed form, and a brute-force integral of the GGX BRDF over a grid of light
directions (not of half vectors, as the table's sampler draws them)."""
import numpy as np
import pytest

from addon.core.basis import split_sum


def brute_force(n_v, roughness, steps=(1200, 240)):
    """(A, B) = the hemisphere integral of D G2 Fresnel-part / (4 n.l n.v) n.l over a midpoint grid
    in (cos theta_l, phi_l), and the length of the mean light direction under the same weights
    without Fresnel."""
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
    mean = np.sum(f[..., None] * l, axis=(0, 1)) / np.sum(f)
    return float(np.sum(f * (1 - fc)) * area), float(np.sum(f * fc) * area), float(np.linalg.norm(mean))


def test_a_mirror_reflects_schlicks_fresnel_at_the_view_angle():
    n_v = np.linspace(0.05, 1, 12)
    a, b, m = split_sum.integrate(n_v, np.zeros_like(n_v), samples=64)
    np.testing.assert_allclose(m, 0.0, atol=1e-5)  # and its lobe is a mirror's (alpha floored at 1e-3)
    np.testing.assert_allclose(a, 1 - (1 - n_v) ** 5, atol=1e-6)  # G2 = 1 and h = n exactly
    np.testing.assert_allclose(b, (1 - n_v) ** 5, atol=1e-6)


@pytest.mark.parametrize("n_v,roughness", [(0.9, 0.3), (0.5, 0.5), (0.2, 0.5), (0.7, 0.8), (0.3, 1.0), (0.05, 0.9)])
def test_the_table_matches_a_brute_force_integral(n_v, roughness):
    """The quadrature itself within 2e-4 of the brute-force grid (whose own error at these lobes
    is under 1e-4: doubling its steps moves it less; sharper lobes than roughness 0.3 need a far
    finer grid, and the mirror's limit is checked in closed form above), and the table's bilinear
    lookup between 32^2 samples within 4e-3 (measured up to 1.9e-3, where A bends fastest)."""
    *want, mean = brute_force(n_v, roughness)
    a, b, m = split_sum.integrate(n_v, roughness, samples=1 << 16)
    np.testing.assert_allclose((a, b), want, atol=2e-4)
    np.testing.assert_allclose(split_sum.lookup(split_sum.table(), n_v, roughness)[:2], want, atol=4e-3)
    # M: within 0.01 roughness of the grid's mean cosine matched (1 - that mean is 0.006 at
    # roughness 0.3, so a 2e-4 quadrature error moves M by up to 0.005), the table's lookup
    # within 0.04 (its 4,096 samples against 65,536 differ by up to 0.033 past the three most
    # grazing columns)
    assert m == pytest.approx(split_sum.matched(mean), abs=0.01)
    assert split_sum.lookup(split_sum.table(), n_v, roughness)[2] == pytest.approx(m, abs=0.04)


def test_the_matched_roughness_inverts_the_prefilter_lobes_mean_cosine():
    """matched() of a prefilter lobe's mean cosine, integrated on a fine grid of angles here, is
    that lobe's roughness (to 2e-3: the inverse interpolates between 513 roughness samples)."""
    theta = (np.arange(200_000) + 0.5) * (0.5 * np.pi / 200_000)
    for r in (0.1, 0.35, 0.6, 0.9):
        a2 = r ** 4  # GGX alpha^2
        k = np.cos(theta) / ((1 + np.cos(theta)) / 2 * (a2 - 1) + 1) ** 2 * np.sin(theta)
        assert split_sum.matched(np.sum(k * np.cos(theta)) / np.sum(k)) == pytest.approx(r, abs=2e-3)


def test_seen_at_grazing_the_lobe_is_wider():
    """Head on and smooth, the BRDF's lobe is the prefilter's own (M within 0.02 of the roughness
    up to 0.2; rougher, the BRDF lacks the prefilter's n.l and is wider); towards grazing it widens
    at every roughness (M rises by more than 0.04 from head on to n.v = 3/32 between 0.15 and 0.7; rougher, both near 1)."""
    a, b, m = split_sum.table()
    rows = np.linspace(0, 1, split_sum.SIZE)
    smooth = rows <= 0.2
    np.testing.assert_allclose(m[smooth, -1], rows[smooth], atol=0.02)
    middle = (rows > 0.15) & (rows < 0.7)
    assert np.all(m[middle, 2] > m[middle, -1] + 0.04)


def test_white_furnace_never_gains_energy():
    """A + B with F0 = 1 is single-scattering GGX's directional albedo: 1 for a mirror, at most 1
    anywhere (Smith's microfacets lose light, never make it), and below 1 once rough."""
    a, b, _ = split_sum.table()
    total = a + b
    assert total.max() <= 1 + 1e-3
    np.testing.assert_allclose(total[0, 1:], 1.0, atol=1e-3)
    assert total[-1].max() < 0.96


def test_the_texture_read_nearest_stays_near_the_tables_lookup():
    """A shader reads texture() with Closest: at any (n.v, roughness) within half a texel's step
    of the bilinear lookup, 0.009 past n.v = 0.2 and 0.017 down to 0.05 (measured 0.0089 and
    0.0172 over 10^5 random points: A and B bend fastest at grazing), 0.002 on average."""
    rng = np.random.default_rng(7)
    r = rng.uniform(0, 1, 20_000)
    for low, worst in ((0.2, 0.009), (0.05, 0.018)):
        n_v = rng.uniform(low, 1, 20_000)
        gap = np.abs(np.array(split_sum.lookup(split_sum.table(), n_v, r))
                     - np.array(split_sum.nearest(split_sum.texture(), n_v, r)))
        assert gap.max() <= worst and gap.mean() <= 0.0025
