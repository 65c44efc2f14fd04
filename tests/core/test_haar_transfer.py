"""Haar transfer bakes (Ng et al. 2003) against closed forms and brute-force integrals: the blocked
part of a half-space and of a cap, the packing of terms, the sparse relight against the dense sum,
a transfer on coarser faces than the world's, the SH of the same visibility, a sun on a cube
edge and corner, popping under a slow turn, SH's ringing in shadow, and Auto's choice of basis."""
import math

import numpy as np
import pytest

from basis_lighting.addon.core import progress
from basis_lighting.addon.core.basis import haar, rotation
from basis_lighting.addon.core.basis import sh as sh_basis
from basis_lighting.addon.core.image import cubemap, pixels
from basis_lighting.addon.core.transfer import choose
from basis_lighting.addon.core.transfer import haar as transfer
from basis_lighting.addon.core.transfer import sh as sh_transfer
from tests.core.test_rotation_stability import STEPS, worst_step
from tests.core.test_transfer import sphere_caster
from tests.data import read_exr
from tests.samples import random_directions, sun_world

# A kept value goes through float16: 2^-11 = 4.9e-4 relative per term.
FLOAT16 = 5e-4
NOTHING = staticmethod(lambda o, d: np.zeros(len(o), bool))


def baked(points, normals, occluded, n=16, terms=transfer.TERMS, bands=0):
    return progress.drain(transfer.bake(np.asarray(points, float), np.asarray(normals, float), occluded, n, terms, bands))


def dense(packed, n):
    """The stored terms as a dense (V, 6 n^2) array, decoded here."""
    word = packed.view(np.uint32)
    out = np.zeros((len(packed), 6 * n * n))
    np.put_along_axis(out, (word >> 16).astype(np.int64), (word & 0xFFFF).astype(np.uint16).view(np.float16), 1)
    return out


def constant(n, value=1.0):
    return haar.analyse(np.full((6, n, n, 3), value))


def test_packing_keeps_index_and_value_to_float16():
    rng = np.random.default_rng(0)
    index, value = rng.integers(0, 6 * 64 * 64, (50, 8)), rng.normal(size=(50, 8)).astype(np.float32)
    got_index, got_value = transfer.unpack(transfer.pack(index, value))
    assert np.array_equal(got_index, index)
    np.testing.assert_allclose(got_value, value, rtol=FLOAT16)
    with pytest.raises(ValueError, match="at most 64"):
        transfer.texels(128)


def test_an_open_vertex_blocks_nothing():
    n = random_directions(40, seed=1)
    packed, share, _ = baked(np.zeros((40, 3)), n, NOTHING)
    assert not dense(packed, 16).any() and (share == 1).all()


def test_a_wall_through_the_vertex_blocks_half_of_a_constant_world():
    # Normal +z, everything with x > 0 blocked: half the cosine, by symmetry exactly, and no texel
    # centre lies on x = 0 (a face's centres sit at odd multiples of 1/n). With every term kept,
    # the blocked light of a constant world is 1/2 to float16; the relit value 1 - 1/2.
    for n in (16, 32):
        packed, share, _ = baked([[0, 0, 0]], [[0, 0, 1]], lambda o, d: d[:, 0] > 0, n, terms=6 * n * n)
        matrix = transfer.Terms(packed, n).at(np.arange(6 * n * n), n)
        relit = transfer.relight(matrix, constant(n), np.ones((1, 3)))
        np.testing.assert_allclose(relit, 0.5, rtol=2 * FLOAT16)
        assert share[0] == pytest.approx(1.0)


def test_a_cap_blocks_sin_squared_of_its_angle():
    # A sphere of angular radius a at the zenith blocks pi sin^2 a of the cosine integral, so the
    # blocked light of a constant world is sin^2 a. Texel centres sample the cap's edge: at 32^2
    # faces (2.8 degree texels) the sum is within 1 % of the integral. 256 terms keep it within
    # another 0.5 %.
    a = math.radians(35.0)
    caster = sphere_caster(np.array([0, 0, 1.0]), math.sin(a))
    packed, share, _ = baked([[0, 0, 0]], [[0, 0, 1]], caster, 32, terms=256)
    blocked = transfer.Terms(packed, 32).at(np.arange(6 * 32 * 32), 32) @ constant(32)
    assert blocked[0, 0] == pytest.approx(math.sin(a) ** 2, rel=0.015)
    assert share[0] > 0.99


def test_the_sparse_relight_is_the_dense_sum_of_kept_terms():
    rng = np.random.default_rng(3)
    n = 16
    normals = random_directions(60, seed=2)
    packed, _, _ = baked(rng.normal(size=(60, 3)) * 0.1, normals, sphere_caster(np.array([0.3, 0, 0.5]), 0.4), n, 64)
    light = rng.normal(size=(6 * n * n, 3))
    index, rgb = haar.select(light, 100, "MAGNITUDE")
    open_ = np.abs(rng.normal(size=(60, 3))) * 10
    got = transfer.relight(transfer.Terms(packed, n).at(index, n), rgb, open_)
    kept = np.zeros_like(light)
    kept[index] = rgb
    want = np.maximum(open_ - dense(packed, n) @ kept, 0.0)
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)  # float32 sums of 64 products


def test_a_transfer_on_coarser_faces_relights_a_finer_world():
    # The coarse block of a 64^2 transform is the 32^2 transform to the texels' solid-angle
    # variation across 2 x 2 blocks: a 32^2 bake lit by a world's 64^2 terms (finest level
    # dropped) agrees with the same world on 32^2 faces to 1 %.
    img, _ = pixels.sanitize(sun_world(128, radius_deg=8.0) + np.float32(0.2))
    normals = random_directions(80, seed=4)
    packed, _, _ = baked(np.zeros((80, 3)), normals, lambda o, d: d[:, 0] > 0.3, 32, 6 * 32 * 32)
    fine, coarse = haar.analyse(cubemap.from_equirect(img, 64)), haar.analyse(cubemap.from_equirect(img, 32))
    a = transfer.Terms(packed, 32).at(np.arange(len(fine)), 64) @ fine
    b = transfer.Terms(packed, 32).at(np.arange(len(coarse)), 32) @ coarse
    assert np.sqrt(np.mean((a - b) ** 2) / np.mean(b**2)) < 0.01


def test_the_same_visibility_gives_the_sh_transfer():
    # Under the cap the SH transfer of texel visibility matches the closed forms of
    # test_transfer (B = cos^2 a for unit radiance, T_10 = 2 c cos^3 a / 3) to the texels' 1.5 %,
    # and an open vertex's is the Lambert kernel exactly.
    a = math.radians(35.0)
    caster = sphere_caster(np.array([0, 0, 1.0]), math.sin(a))
    _, _, t = baked([[0, 0, 0]], [[0, 0, 1]], caster, 32, 8, bands=3)
    unit = np.zeros((9, 3))
    unit[0] = math.sqrt(4 * math.pi)
    assert sh_transfer.relight(t, unit)[0, 0] == pytest.approx(math.cos(a) ** 2, rel=0.015)
    c = math.sqrt(3 / (4 * math.pi))
    assert t[0, sh_basis.index(1, 0)] == pytest.approx(2 * c * math.cos(a) ** 3 / 3, rel=0.015)
    n = random_directions(20, seed=5)
    _, _, open_t = baked(np.zeros((20, 3)), n, NOTHING, 16, 8, bands=3)
    np.testing.assert_allclose(open_t, sh_transfer.unshadowed(n, 3), atol=1e-6)


@pytest.mark.parametrize("sun", [(1.0, 1.0, 0.0), (1.0, 1.0, 1.0)], ids=["edge", "corner"])
def test_a_sun_on_a_cube_edge_or_corner(sun):
    # A 1-degree sun centred on a cube edge (two faces) or corner (three): its energy is shared
    # between the faces' texels exactly, and a vertex half turned away (normal 60 degrees off
    # the sun) gets power cos(60) / pi: 1 % for the sun's texels about its centre. A wall
    # that hides the sun from it blocks it all but what coarse terms spill (2 % of the open value).
    s = np.asarray(sun) / np.linalg.norm(sun)
    img, _ = pixels.sanitize(sun_world(512, sun=s, radius_deg=1.0, power=1.0))
    n = 32
    terms = haar.select(haar.analyse(cubemap.from_equirect(img, n)), 128)
    axis = np.cross(s, [0.0, 0.0, 1.0])
    normal = math.cos(math.radians(60)) * s + math.sin(math.radians(60)) * np.cross(axis / np.linalg.norm(axis), s)
    normal = normal[None] / np.linalg.norm(normal)
    open_ = haar.irradiance_of(*terms, n, normal) / math.pi
    assert open_[0, 0] == pytest.approx(0.5 / math.pi, rel=0.01)
    for occluded, want in ((NOTHING, open_), (lambda o, d: d @ s > math.cos(math.radians(10)), 0.0 * open_)):
        packed, _, _ = baked([[0, 0, 0]], normal, occluded, n, 256)
        relit = transfer.relight(transfer.Terms(packed, n).at(*terms[:1], n), terms[1], open_)
        assert np.abs(relit - want).max() < 0.02 * open_.max()


def test_the_shadowed_haar_preview_pops_no_more_than_its_sampling(hdris):
    # Floor vertices beside a wall, baked once; the world (sunrise: a sun) turns about Z in 0.25
    # degree steps over 5 degrees, the shadows moving with it. The relight's lighting is the
    # stored 128 terms turned and kept again (haar.turned); the floor is every term of the image
    # projected anew at each angle, which moves as the true shadows do and as the sun's texels
    # do. Measured: 1.37 % at worst against the floor's 3.02 % (read by nearest texel, the turned
    # cube moved the sun's energy in sixteenths: 22 % per step unshadowed).
    img, _ = pixels.sanitize(read_exr(hdris["sunrise"]))
    rng = np.random.default_rng(6)
    points = np.column_stack([rng.uniform(-1, 1, 150), rng.uniform(0.05, 1.5, 150), np.zeros(150)])
    normals = np.tile([0.0, 0.0, 1.0], (150, 1))
    n = 32
    packed, _, _ = baked(points, normals, wall, n, 256)
    every = transfer.Terms(packed, n).at(np.arange(6 * n * n), n)
    index, rgb = haar.select(haar.analyse(cubemap.from_equirect(img, n)), 128)
    model, floor = [], []
    for angle in STEPS[:21]:
        m = rotation.euler_xyz([0.0, 0.0, angle])
        k_index, k_rgb = haar.turned(index, rgb, n, m.T, 128)
        open_ = haar.irradiance_of(k_index, k_rgb, n, normals) / math.pi
        model.append(transfer.relight(transfer.Terms(packed, n).at(k_index, n), k_rgb, open_))
        full = haar.analyse(cubemap.from_equirect(img, n, m.T))
        floor.append(transfer.relight(every, full, haar.irradiance_of(np.arange(len(full)), full, n, normals) / math.pi))
    print(f"worst step: model {100 * worst_step(model):.2f} %, every term projected anew {100 * worst_step(floor):.2f} %")
    assert worst_step(model) < min(0.02, worst_step(floor))


def wall(origins, dirs, height=0.5):
    """Exact occlusion by an infinite wall in the plane y = 0, from z = 0 up to `height`."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -origins[:, 1] / dirs[:, 1]
    return (dirs[:, 1] < 0) & (origins[:, 2] + t * dirs[:, 2] < height)


def auto_choice(img, tolerance):
    """choose_basis on floor vertices beside a wall, under `img`, against the dense reference."""
    from basis_lighting.addon.core.basis import projection
    from basis_lighting.addon.core.transfer import reference
    # The sun's shadow edge falls at y = 0.375; vertices keep 0.075 off it, where the penumbra
    # of the sun and of a texel lie and the reference, a sun at one point, is no truth.
    rng = np.random.default_rng(8)
    y = rng.uniform(0.02, 0.85, 200)
    points = np.column_stack([rng.uniform(-1, 1, 200), np.where(y < 0.3, y, y + 0.15), np.zeros(200)])
    normals = np.tile([0.0, 0.0, 1.0], (200, 1))
    n = 32
    packed, _, sh_t = baked(points, normals, wall, n, 256, bands=9)
    truth = progress.drain(reference.shadowed(points, normals, wall, *reference.lights(img, "EQUIRECTANGULAR")))
    coeffs = projection.project_equirect(img, 9)
    return choose.choose_basis(sh_t, coeffs, packed, n, normals, haar.analyse(cubemap.from_equirect(img, n)), truth,
                               tolerance)


def test_auto_takes_sh_for_soft_light_and_haar_for_a_sun_shadow():
    # A constant sky: one SH coefficient per channel is exact at any visibility (the transfer's
    # first term is the visible share), 3 numbers, where Haar needs its 6 face means (k = 8, 32
    # numbers). A 2-degree sun over a dim sky casting the wall's shadow: SH of up to 9 bands (243
    # numbers) blurs the edge far across the floor, and Haar meets 5 % with fewer numbers.
    soft = auto_choice(np.full((64, 128, 3), 0.5, np.float32), 0.05)
    assert (soft.method, soft.size, soft.met) == ("SH", 1, True) and "SH 1 bands (3 numbers" in soft.why
    sunny = sun_world(256, sun=(0.0, -0.6, 0.8), radius_deg=2.0, power=1.0) + np.float32(0.05)
    sharp = auto_choice(sunny, 0.05)
    assert sharp.method == "HAAR" and sharp.met, sharp.why
    assert all(e["rel_rms"] > 0.05 for k, e in sharp.errors.items() if k.startswith("SH ")), sharp.errors
    # Nothing cheaper that met the tolerance was passed over.
    cost = lambda key: 3 * int(key.split()[1]) ** 2 if key.startswith("SH") else 4 * int(key.split()[1])
    chosen = f"HAAR {sharp.size}"
    assert all(cost(k) >= cost(chosen) for k, e in sharp.errors.items() if e["rel_rms"] <= 0.05 and e["min_rel"] >= -1e-4)


def test_sh_shadows_ring_below_zero_where_the_preview_shows_zero():
    # Truncated SH rings across a sharp shadow: the raw product T . L of floor vertices in a
    # 2-degree sun's wall shadow goes below zero (measured: down to -12.8 % of the brightest at
    # 5 bands); the preview clamps at zero, nearer the truth than negative light.
    from basis_lighting.addon.core.basis import projection
    img = sun_world(256, sun=(0.0, -0.6, 0.8), radius_deg=2.0, power=1.0) + np.float32(0.002)
    rng = np.random.default_rng(9)
    points = np.column_stack([rng.uniform(-1, 1, 300), rng.uniform(0.02, 1.0, 300), np.zeros(300)])
    normals = np.tile([0.0, 0.0, 1.0], (300, 1))
    _, _, t = baked(points, normals, wall, 32, 8, bands=5)
    coeffs = projection.project_equirect(img, 5)
    raw = t.astype(np.float64) @ coeffs
    print(f"most negative raw T . L: {100 * raw.min() / raw.max():.1f} % of the brightest")
    assert raw.min() < -0.01 * raw.max()
    shown = sh_transfer.relight(t, coeffs)
    assert shown.min() >= 0.0
    np.testing.assert_allclose(shown, np.maximum(raw, 0.0), rtol=1e-5, atol=1e-6 * raw.max())


def test_each_texels_ray_aims_at_its_light_so_a_suns_shadow_edge_falls_where_the_sun_casts_it():
    """A half-degree sun off its texel's centre, a wall edge between the two: the sun is seen, the
    centre is not. Aimed at the sun (within its disc's half-degree), the texel's ray sees it and the
    point blocks nothing of its light (truth: a wall that hides no part of the disc blocks 0);
    along the centre the whole sun is blocked. A black world aims every ray at its texel's centre."""
    n = 32
    centres, _ = transfer.texels(n)
    texel = int(np.argmax(centres @ np.array([0.3, 0.1, 0.95]) / np.linalg.norm([0.3, 0.1, 0.95])))
    c = centres[texel]
    side = np.cross(c, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    sun = c + math.tan(math.radians(1.1)) * side  # inside the 2.8-degree texel, 1.1 degrees off centre
    sun /= np.linalg.norm(sun)
    world = sun_world(1024, sun, radius_deg=0.25, power=1.0)
    aim = transfer.aims(world, "EQUIRECTANGULAR", n)
    assert np.degrees(np.arccos(min(aim[texel] @ sun, 1.0))) < 0.25
    edge = c + math.tan(math.radians(0.55)) * side  # the wall's edge halfway: blocks d.side < edge's
    wall = lambda o, d: d @ side < edge @ side / np.linalg.norm(edge) * np.ones(len(d))  # noqa: E731
    light = haar.analyse(cubemap.from_equirect(world, n))
    lit = {}
    for name, where in (("aimed", aim), ("centres", None)):
        packed, _, _ = progress.drain(transfer.bake(np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]), wall, n,
                                                    6 * n * n, aim=where))
        lit[name] = (transfer.Terms(packed, n).at(np.arange(6 * n * n), n) @ light)[0, 0]
    assert abs(lit["aimed"]) < 0.05 * lit["centres"] and lit["centres"] > 0
    np.testing.assert_array_equal(transfer.aims(np.zeros((64, 128, 3), np.float32), "EQUIRECTANGULAR", n), centres)
