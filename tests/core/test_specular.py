"""Prefiltered specular mip chains against a brute-force GGX convolution of the HDRI itself."""
import math
import os

import numpy as np
import pytest

from basis_lighting.addon.core.basis import irradiance, projection, rotation, specular
from basis_lighting.addon.core.image import cubemap, sphere
from basis_lighting.addon.core.image import pixels as px
from basis_lighting.addon.core.model import choose, fit, glossy
from tests.data import bundled_hdris, read_exr
from tests.samples import ggx_reference

SIZE = 128  # the panel's level 0: levels of 128, 64, 32, 16 at roughness 0, 1/3, 2/3, 1
DIRECTIONS = 64  # texel centres checked per level, seeded
# The bound; measured 0.10-0.72 % at roughness 1/3 (courtyard worst), under 0.13 % above.
PREFILTER = 0.01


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


@pytest.mark.parametrize("name", ["forest", "studio"])
def test_a_full_chain_matches_brute_force_below_a_third_too(name):
    # KTX's chain (128 down to 1) has levels at 1/7 and 2/7, narrower lobes than a 16-face source
    # resolves: from it 1/7 was 5.6 % (forest) and 11.6 % (studio) off; from 64 faces 0.6 and 0.1 %.
    rgb, _ = px.sanitize(read_exr(bundled_hdris()[name]))
    rng = np.random.default_rng(12)
    for roughness, cube in fit.prefilter(rgb, size=SIZE, lowest=1)[1:3]:
        n = cube.shape[1]
        pick = rng.choice(6 * n * n, DIRECTIONS, replace=False)
        want = ggx_reference(rgb, cubemap.directions(n).reshape(-1, 3)[pick], roughness)
        got = cube.reshape(-1, 3)[pick]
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


def test_band_factors_at_roughness_one_are_lamberts():
    # At roughness 1 GGX's D is constant, so the lobe is the clamped cosine: f_l = A_l / pi exactly
    # (Ramamoorthi-Hanrahan's closed form); the midpoint rule on 16384 nodes reaches 1e-9.
    np.testing.assert_allclose(specular.band_factors(1.0, 17), irradiance.lambert(17) / math.pi, atol=1e-8)
    assert (specular.band_factors(0.0, 9) == 1.0).all()  # a mirror keeps every band


@pytest.mark.parametrize("bands, low", [(7, 2 / 3), (17, 0.4), (33, 0.3), (64, 1.0)])
def test_factor_polynomials_stay_within_their_bound(bands, low):
    polys = specular.factor_polynomials(bands, low)
    r = np.random.default_rng(5).uniform(low, 1.0, 50)  # not the fit's own nodes
    got = np.stack([specular.polynomial_factors(polys, v, low) for v in r])
    assert np.abs(got - specular.band_factors(r, bands)).max() <= specular.FACTOR_ERROR
    # Below the range the shader clamps, so the factors hold their value at `low`.
    at_low = specular.polynomial_factors(polys, low, low)
    np.testing.assert_allclose(specular.polynomial_factors(polys, 0.0, low), at_low)


@pytest.fixture(scope="module")
def forest():
    rgb, _ = px.sanitize(read_exr(bundled_hdris()["forest"]))
    return rgb, projection.project(rgb, "EQUIRECTANGULAR", 33)


@pytest.mark.parametrize("roughness", [0.5, 0.75])
def test_sh_times_band_factors_is_the_brute_force_prefilter(forest, roughness):
    # Funk-Hecke against the integral itself: 33 bands of forest leave 1.6e-5 at roughness 0.5 and
    # 7.8e-5 at 0.75 (measured); 0.1 % is the truncation's room.
    rgb, c = forest
    d = sphere.fibonacci(128)
    want = ggx_reference(rgb, d, roughness)
    got = specular.sh_radiance(c, d, specular.band_factors(roughness, 33))
    assert np.sqrt(np.mean((got - want) ** 2)) <= 1e-3 * np.sqrt(np.mean(want**2))


def test_the_preview_maps_and_checks_match_brute_force(forest):
    rgb, c = forest
    found = glossy.glossy(rgb, coeffs=c[:49])
    # 7 bands of forest: 27 % at roughness 1/3, 0.46 % at 2/3 and 0.55 % at 1 (measured), so SH
    # serves from 2/3 and maps 0, 1/6, 1/3 and 2/3 below it.
    assert found.sh_from == pytest.approx(2 / 3)
    assert [r for r, _ in found.maps] == pytest.approx([0.0, 1 / 6, 1 / 3, 2 / 3])
    # The checks' truth (the coarse-plus-hot sum at 512 directions) against brute force at 64 of them.
    checks = glossy.Checks(*fit.specular_source(rgb, "EQUIRECTANGULAR")[:2], 0.0)
    assert [(r, e["rel_rms"]) for r, e in checks.errors(c[:49])] == [(r, e["rel_rms"]) for r, e in found.errors]
    pick = np.random.default_rng(4).choice(glossy.CHECKS, DIRECTIONS, replace=False)
    for r, truth in checks.truth:
        want = ggx_reference(rgb, checks.dirs[pick], r)
        assert np.sqrt(np.mean((truth[pick] - want) ** 2)) <= PREFILTER * np.sqrt(np.mean(want**2)), r
    rng = np.random.default_rng(3)
    for r, m in found.maps[1:]:
        dirs, _ = sphere.equirect_grid(*m.shape[:2])
        pick = rng.choice(m.shape[0] * m.shape[1], DIRECTIONS, replace=False)
        want = ggx_reference(rgb, dirs.reshape(-1, 3)[pick], r)
        got = m.reshape(-1, 3)[pick]
        assert np.sqrt(np.mean((got - want) ** 2)) <= PREFILTER * np.sqrt(np.mean(want**2)), r


def test_auto_sizes_sh_for_the_minimum_roughness(forest):
    rgb, _ = forest
    result, choice = choose.project({"auto": True, "specular": True, "min_roughness": 0.5}, rgb)
    bands = result.bands
    assert result.specular.sh_from == 0.5 and result.specular.maps == []
    d = sphere.fibonacci(256)
    want = ggx_reference(rgb, d, 0.5)
    rel = lambda b: np.sqrt(np.mean((specular.sh_radiance(result.coeffs[: b * b], d, specular.band_factors(0.5, b))
                                     - want) ** 2) / np.mean(want**2))
    # The chosen size meets 1 % at roughness 0.5 against brute force (with 0.2 % for the checks' own
    # truth), and the next smaller candidate does not: the smallest model that serves it.
    assert rel(bands) <= 0.012
    smaller = max(b for b in choose.SPECULAR_BANDS if b < bands)
    assert rel(smaller) > 0.01


def test_the_batch_records_where_sh_serves_specular(tmp_path):
    from basis_lighting.addon.core.record import conversion
    path = bundled_hdris()["sunset"]
    opts = {"method": "SH", "bands": 9, "window": "NONE", "auto": False, "tolerance": 0.01, "terms": 128,
            "face_size": 64, "rule": "IRRADIANCE", "specular": True, "min_roughness": 0.5, "out": str(tmp_path),
            "exports": [], "map_height": 32, "layout": None, "part": None, "root": os.path.dirname(path)}
    record = conversion.convert_image(path, opts)
    # Sunset at 9 bands serves roughness 0.5 within 1 % (docs/specular.md: it needs 9 there).
    assert record["specular_sh_from"] == 0.5 and "specular_levels" not in record
    assert record["specular_checked"] == pytest.approx([0.5, 2 / 3, 1.0]) and max(record["specular_errors"]) <= 0.01
    assert record["parameters"]["specular"] and record["parameters"]["min_roughness"] == 0.5


def _disc_world(radius_deg, centre=(0.3, -0.5, 0.81), radiance=1e4):
    """A 512 x 1024 sky of 1 with a disc of `radiance` and angular radius `radius_deg` at `centre`."""
    dirs, omega = sphere.equirect_grid(512, 1024)
    c = np.asarray(centre) / np.linalg.norm(centre)
    disc = dirs @ c > math.cos(math.radians(radius_deg))
    rgb = np.where(disc[..., None], radiance, 1.0) * np.array([1.0, 0.9, 0.8])
    return rgb, dirs, omega, c, (rgb * omega[..., None])[disc].sum(0)


def test_a_compact_sun_is_found_with_its_energy_and_size():
    rgb, dirs, omega, centre, energy = _disc_world(1.0)
    sun = specular.find_sun(rgb, dirs, omega)
    # Its direction within a tenth of the 0.35-degree pixel, its energy the disc's own pixels'.
    assert math.degrees(math.acos(min(1.0, sun.direction @ centre))) < 0.035
    assert sun.energy == pytest.approx(energy, rel=1e-9)
    # A uniform disc of radius R has RMS radius R / sqrt(2); pixels make it 10 % ragged at 3 pixels.
    assert math.degrees(sun.radius) == pytest.approx(1 / math.sqrt(2), rel=0.1)
    # A source too wide to be a sun, and a sky without one, stay in the maps.
    assert specular.find_sun(*_disc_world(1.5)[:3]) is None
    assert specular.find_sun(np.ones_like(rgb), dirs, omega) is None


@pytest.fixture(scope="module")
def sunny():
    rgb, _ = px.sanitize(read_exr(bundled_hdris()["sunset"]))
    found = glossy.glossy(rgb)  # Haar: maps at every rung, and the sun apart
    assert found.sun is not None and len(found.sun.pixels) > 0
    return rgb, found


@pytest.fixture(scope="module", params=["sunset", "sunrise"])
def sun_of(request):
    """A bundled HDRI with a sun (sunrise's holds 57 % of its energy) and that sun."""
    rgb, _ = px.sanitize(read_exr(bundled_hdris()[request.param]))
    dirs, omega = sphere.equirect_grid(*rgb.shape[:2])
    return rgb, specular.find_sun(rgb, dirs, omega)


def _near_sun(sun, dirs, degrees=5.0):
    return np.flatnonzero(dirs.reshape(-1, 3) @ sun.direction > math.cos(math.radians(degrees)))


def test_the_maps_are_the_prefilter_of_the_world_without_its_sun(sunny):
    rgb, found = sunny
    cool = rgb.copy()
    cool.reshape(-1, 3)[found.sun.pixels] = 0.0
    rng = np.random.default_rng(5)
    for r, m in found.maps[1:]:  # half the texels checked within 5 degrees of the sun, at the prefilter's bound
        dirs, _ = sphere.equirect_grid(*m.shape[:2])
        pick = np.concatenate([rng.choice(_near_sun(found.sun, dirs), DIRECTIONS),
                               rng.choice(m.shape[0] * m.shape[1], DIRECTIONS)])
        want = ggx_reference(cool, dirs.reshape(-1, 3)[pick], r)
        assert np.sqrt(np.mean((m.reshape(-1, 3)[pick] - want) ** 2)) <= PREFILTER * np.sqrt(np.mean(want**2)), r
    # and the mirror holds none of it: within 3 degrees of the sun only its halo (0.6 % of its peak)
    mirror = found.maps[0][1]
    dirs, _ = sphere.equirect_grid(*mirror.shape[:2])
    assert mirror.reshape(-1, 3)[_near_sun(found.sun, dirs, 3.0)].max() < 0.02 * rgb.max()


def _ggx(n, v, l, roughness):
    """GGX of Fresnel 1 times n.l: D G1 G1 / (4 n.v), Smith's G1, for unit normals (N, 3)."""
    a2 = roughness**4
    h = (v + l) / np.linalg.norm(v + l)
    nl, nv, nh = np.maximum(n @ l, 0.0), n @ v, n @ h
    g1 = lambda x: 2 * x / (x + np.sqrt(a2 + (1 - a2) * x * x))
    return a2 / (math.pi * (nh * nh * (a2 - 1) + 1) ** 2) * g1(nl) * g1(nv) / (4 * nv)


@pytest.mark.parametrize("roughness, bound", [(0.1, 0.08), (0.2, 0.02)])
def test_a_spheres_glint_is_the_suns_own_pixels(sun_of, roughness, bound):
    # An orthographic sphere of 400 pixels seen at right angles to the sun: its glint as the sun's
    # own pixels, each a point light, make it, against the one widened GGX lobe the shader draws.
    rgb, sun = sun_of
    v = np.cross(sun.direction, [0.0, 0.0, 1.0])
    v /= np.linalg.norm(v)
    x, z = np.meshgrid(np.linspace(-1, 1, 400), np.linspace(1, -1, 400))
    inside = x * x + z * z < 0.999
    up = np.cross(v, np.cross([0.0, 0.0, 1.0], v))
    up /= np.linalg.norm(up)
    n = (x[inside, None] * np.cross(up, v) + np.sqrt(np.clip(1 - x * x - z * z, 0, 1))[inside, None] * v
         + z[inside, None] * up)
    dirs, omega = sphere.equirect_grid(*rgb.shape[:2])
    pixels = zip(dirs.reshape(-1, 3)[sun.pixels], rgb.reshape(-1, 3)[sun.pixels] * omega.reshape(-1, 1)[sun.pixels])
    want = sum(_ggx(n, v, l, roughness)[:, None] * e for l, e in pixels)
    got = specular.sun_reflected(sun, n, np.broadcast_to(v, n.shape), roughness)
    # Measured 2.8 / 3.0 % at 0.1 and 0.2 / 0.6 % at 0.2 (sunset / sunrise; 4.2's sunrise, another
    # image, 5.4 and 1.1 %): the lobe's shape stands in for the sun's (SUN_WIDEN).
    assert np.sqrt(np.mean((got - want) ** 2)) <= bound * np.sqrt(np.mean(want**2))


def test_the_sun_is_stored_and_read_back_and_a_broken_one_is_named(sunny):
    from basis_lighting.addon.core.record import storage
    _, found = sunny
    fields = storage.specular_fields(found)
    back = storage.sun(fields)
    assert np.allclose(back.direction, found.sun.direction) and np.allclose(back.energy, found.sun.energy)
    assert back.radius == found.sun.radius
    with pytest.raises(storage.StorageError, match="stored sun is inconsistent"):
        storage.sun(dict(fields, specular_sun_direction=[0.0, 0.0]))
    assert storage.sun({}) is None  # a file from before suns were drawn apart: the maps hold it
