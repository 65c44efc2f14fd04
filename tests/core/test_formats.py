"""Image files in (OpenImageIO), layouts, and engine exports; bpy-free."""
import json
import math

import numpy as np
import OpenImageIO as oiio
import pytest

from basis_lighting.addon.core.basis import irradiance, projection, sh
from basis_lighting.addon.core.image import image_io, layouts, pixels, sphere
from basis_lighting.addon.core.model import fit
from basis_lighting.addon.core.record import exports, maps, storage
from tests.engines import babylon_irradiance, filament_irradiance, sh9_terms, threejs_irradiance
from tests.samples import from_equirect
from tests.tolerances import FLOAT32_VALUE, FLOAT64


# three.js's constants have 6 digits, Filament's file 15: 1e-5 of the peak covers both.
ENGINE_DIGITS = 1e-5


def write(path, data, fmt=oiio.FLOAT, names=None):
    data = np.asarray(data)
    spec = oiio.ImageSpec(data.shape[1], data.shape[0], data.shape[2], fmt)
    if names:
        spec.channelnames = names
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec), oiio.geterror()
    assert out.write_image(data)
    out.close()
    return str(path)


RNG = np.random.default_rng(7)
HDR = (RNG.random((8, 16, 3)) * 4).astype(np.float32)


@pytest.mark.parametrize("suffix, fmt, tolerance", [
    (".exr", oiio.FLOAT, 0), (".exr", oiio.HALF, 2**-11), (".tif", oiio.FLOAT, 0),  # half: 11-bit mantissa
    (".hdr", oiio.FLOAT, 2**-7)])  # RGBE: 8-bit mantissas sharing the brightest channel's exponent
def test_float_formats_read_linear(tmp_path, suffix, fmt, tolerance):
    img = image_io.read(write(tmp_path / f"a{suffix}", HDR, fmt))
    assert img.rgb.shape == HDR.shape and img.rgb.dtype == np.float32 and not img.notes
    assert (np.abs(img.rgb - HDR) <= tolerance * HDR.max(axis=-1, keepdims=True)).all()


def test_channel_order_and_multipart(tmp_path):
    path = str(tmp_path / "multi.exr")
    depth, beauty = oiio.ImageSpec(16, 8, 1, oiio.HALF), oiio.ImageSpec(16, 8, 4, oiio.FLOAT)
    depth.channelnames, beauty.channelnames = ("Z",), ("B", "A", "G", "R")
    depth.attribute("name", "depth")
    beauty.attribute("name", "beauty")
    out = oiio.ImageOutput.create(path)
    out.open(path, [depth, beauty])
    out.write_image(np.zeros((8, 16, 1), np.float16))
    out.open(path, beauty, "AppendSubimage")
    out.write_image(np.concatenate([HDR[..., 2:3], np.ones((8, 16, 1), np.float32), HDR[..., 1:2], HDR[..., :1]], -1))
    out.close()
    img = image_io.read(path)  # the first part with RGB, whatever the stored channel order
    assert img.part == "beauty"
    np.testing.assert_array_equal(img.rgb, HDR)
    np.testing.assert_array_equal(image_io.read(path, part="beauty").rgb, HDR)
    with pytest.raises(pixels.ImageError, match="no part or layer named 'diffuse'; found: beauty"):
        image_io.read(path, part="diffuse")


def test_layers_by_name(tmp_path):
    path = write(tmp_path / "layers.exr", np.concatenate([HDR, 2 * HDR], -1), names=(
        "diffuse.R", "diffuse.G", "diffuse.B", "R", "G", "B"))
    np.testing.assert_array_equal(image_io.read(path).rgb, 2 * HDR)  # the unnamed layer first
    np.testing.assert_array_equal(image_io.read(path, part="diffuse").rgb, HDR)


def test_8bit_is_srgb_decoded(tmp_path):
    codes = np.arange(256, dtype=np.uint8).reshape(16, 16, 1).repeat(3, axis=2)
    img = image_io.read(write(tmp_path / "ramp.png", codes, oiio.UINT8))
    c = codes / 255.0  # IEC 61966-2-1, written out here
    expected = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    np.testing.assert_allclose(img.rgb, expected, atol=FLOAT32_VALUE)
    assert img.encoding == "uint8 sRGB" and "highlights clip at 1.0" in img.notes[0]
    jpg = image_io.read(write(tmp_path / "ramp.jpg", codes, oiio.UINT8))
    assert np.abs(jpg.rgb - expected).max() < 0.05  # JPEG is lossy: a few code values off


@pytest.mark.parametrize("content, message", [
    (b"", "the file is empty"), (b"not an image at all" * 10, "not a readable image")])
def test_unreadable_files(tmp_path, content, message):
    path = tmp_path / "bad.exr"
    path.write_bytes(content)
    with pytest.raises(pixels.ImageError, match=message):
        image_io.read(str(path))


def test_truncated_file(tmp_path, hdris):
    data = open(hdris["forest"], "rb").read()
    path = tmp_path / "cut.exr"
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(pixels.ImageError, match="truncated or corrupt"):
        image_io.read(str(path))


def test_verify_decodes_whole_files_and_leaves_unknown_formats_to_blender(tmp_path, hdris):
    # Blender 4.2 hangs on some truncated EXRs, so files are verified before Blender reads them.
    data = open(hdris["forest"], "rb").read()
    image_io.verify(hdris["forest"])
    for name, cut in (("header.exr", 300), ("pixels.exr", len(data) // 2)):
        (tmp_path / name).write_bytes(data[:cut])
        with pytest.raises(pixels.ImageError, match="truncated or corrupt|not a readable image"):
            image_io.verify(str(tmp_path / name))
    (tmp_path / "other.blend_image").write_bytes(data[:300])  # no OpenImageIO reader: Blender's call
    image_io.verify(str(tmp_path / "other.blend_image"))


# Independent inverse maps, world direction -> (row, column) in a size-N image of the layout,
# written from each layout's definition (README), not from the code under test.
def _pixel(x, y, n):
    return (1 - y) / 2 * n, (x + 1) / 2 * n


def inverse_mirrorball(d, n):
    h = d - np.array([0.0, 1.0, 0.0])  # ball normal between the view ray (0, 1, 0) and d
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    return _pixel(h[..., 0], h[..., 2], n)


def inverse_angular(d, n):
    px, py, pz = d[..., 0], d[..., 2], -d[..., 1]  # probe axes: x right, y up (world z), z toward the viewer
    r = np.arccos(np.clip(pz, -1, 1)) / math.pi / np.maximum(np.hypot(px, py), 1e-12)
    return _pixel(px * r, py * r, n)


CROSS_CELLS = {  # face forward axis: (cell row, cell column, right, up) as seen from inside, Z up
    "HORIZONTAL_CROSS": {(1, 0, 0): (1, 1, (0, -1, 0), (0, 0, 1)), (0, 1, 0): (1, 0, (1, 0, 0), (0, 0, 1)),
                         (0, -1, 0): (1, 2, (-1, 0, 0), (0, 0, 1)), (-1, 0, 0): (1, 3, (0, 1, 0), (0, 0, 1)),
                         (0, 0, 1): (0, 1, (0, -1, 0), (-1, 0, 0)), (0, 0, -1): (2, 1, (0, -1, 0), (1, 0, 0))},
    "VERTICAL_CROSS": {(1, 0, 0): (1, 1, (0, -1, 0), (0, 0, 1)), (0, 1, 0): (1, 0, (1, 0, 0), (0, 0, 1)),
                       (0, -1, 0): (1, 2, (-1, 0, 0), (0, 0, 1)), (-1, 0, 0): (3, 1, (0, -1, 0), (0, 0, -1)),
                       (0, 0, 1): (0, 1, (0, -1, 0), (-1, 0, 0)), (0, 0, -1): (2, 1, (0, -1, 0), (1, 0, 0))},
}


def inverse_cross(layout, d, n):
    rows, cols = np.zeros(len(d)), np.zeros(len(d))
    for forward, (cell_row, cell_col, right, up) in CROSS_CELLS[layout].items():
        f = np.array(forward, float)
        mine = np.argmax(np.abs(d), axis=1) == np.argmax(np.abs(f))
        mine &= np.sign(d[np.arange(len(d)), np.argmax(np.abs(f))]) == f.sum()
        depth = d[mine] @ f
        a, b = d[mine] @ np.array(right, float) / depth, d[mine] @ np.array(up, float) / depth
        r, c = _pixel(a, b, n)
        rows[mine], cols[mine] = cell_row * n + r, cell_col * n + c
    return rows, cols


def smooth_world(d):
    """A smooth test radiance with features in every direction, so lookups can be compared."""
    return np.stack([1.5 + d[..., 0], 1.5 + 0.8 * d[..., 1] * d[..., 2], 1.2 + d[..., 2] ** 2], -1)


LAYOUT_SIZES = {"MIRROR_BALL": 256, "ANGULAR": 256, "HORIZONTAL_CROSS": 64, "VERTICAL_CROSS": 64}


@pytest.mark.parametrize("layout", LAYOUT_SIZES)
def test_resampled_layouts_put_each_direction_where_the_layout_says(layout):
    dirs_eq, _ = sphere.equirect_grid(256, 512)
    size = LAYOUT_SIZES[layout]
    img = from_equirect(smooth_world(dirs_eq).astype(np.float32), layout, size)
    d = sphere.fibonacci(400)
    if layout == "MIRROR_BALL":
        row, col = inverse_mirrorball(d, size)
    elif layout == "ANGULAR":
        row, col = inverse_angular(d, size)
    else:
        row, col = inverse_cross(layout, d, size)
    r, c = np.clip(row.astype(int), 0, img.shape[0] - 1), np.clip(col.astype(int), 0, img.shape[1] - 1)
    error = np.abs(img[r, c] - smooth_world(d))
    # The nearest pixel of a smooth world (slope <= 1.6 per radian, pixels <= 0.05 rad apart);
    # a flipped or swapped face or disk is off by about 1. Disks: away from the rim, where a
    # pixel spans far more of the sphere.
    disk = layout in ("MIRROR_BALL", "ANGULAR")
    inside = np.hypot(row / size * 2 - 1, col / size * 2 - 1) < 0.97 if disk else np.ones(len(d), bool)
    assert inside.mean() > 0.8 and error[inside].max() < 0.1


# Relative to the largest coefficient (L00). The crosses resample energy-exactly (2e-4 is the
# float32 image); the disks are point-sampled (bilinear), so forest's sun pixels weigh in by
# luck: 0.2 % at 512^2 for the mirror ball, and 1.2 % for the angular map, which squeezes the
# back hemisphere into its rim ring.
@pytest.mark.parametrize("layout, tolerance", [
    ("MIRROR_BALL", 0.002), ("HORIZONTAL_CROSS", 2e-4), ("VERTICAL_CROSS", 2e-4), ("ANGULAR", 0.012)])
def test_layout_round_trip_keeps_the_coefficients(forest, layout, tolerance):
    reference = projection.project(forest, "EQUIRECTANGULAR", 3)
    img = from_equirect(forest, layout, 512 if layout in ("MIRROR_BALL", "ANGULAR") else 128)
    assert layouts.detect(img.shape[1], img.shape[0], layout) == layout
    got = projection.project(img, layout, 3)
    assert np.abs(got - reference).max() / np.abs(reference).max() < tolerance


def test_layout_solid_angles_cover_the_sphere():
    for layout, (h, w) in {"MIRROR_BALL": (128, 128), "ANGULAR": (128, 128), "HORIZONTAL_CROSS": (96, 128),
                           "VERTICAL_CROSS": (128, 96), "EQUIRECTANGULAR": (64, 128)}.items():
        dirs, weights = layouts.grid(layout, h, w)
        assert abs(weights.sum() - 4 * math.pi) < 1e-3, layout  # rim subsampling for the disks
        np.testing.assert_allclose(np.linalg.norm(dirs, axis=-1), 1.0, atol=FLOAT64)


def test_equirect_pixel_finds_the_pixel_of_a_direction():
    # Each pixel's centre direction, and directions a hair inside its four edges, land in it.
    h, w = 32, 64
    dirs, _ = sphere.equirect_grid(h, w)
    rows, cols = np.indices((h, w))
    np.testing.assert_array_equal(np.stack(sphere.equirect_pixel(dirs, h, w)), np.stack([rows, cols]))
    el = math.pi / 2 - math.pi * (rows + np.array([[[0.01]], [[0.99]]])) / h  # near the top and bottom edge
    az = math.pi - 2 * math.pi * (cols + np.array([[[0.01]], [[0.99]]])) / w  # near the left and right edge
    edges = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)
    for d in edges:
        np.testing.assert_array_equal(np.stack(sphere.equirect_pixel(d, h, w)), np.stack([rows, cols]))


def test_layout_detection_and_overrides():
    assert layouts.detect(1024, 512) == "EQUIRECTANGULAR"
    assert layouts.detect(512, 512) == "MIRROR_BALL"  # Blender's square layout
    assert layouts.detect(512, 512, "angular") == "ANGULAR"
    assert layouts.detect(256, 192) == "HORIZONTAL_CROSS" and layouts.detect(192, 256) == "VERTICAL_CROSS"
    with pytest.raises(layouts.LayoutError, match="cannot tell the layout of a 1000x300 image"):
        layouts.detect(1000, 300)
    with pytest.raises(layouts.LayoutError, match="vcross needs width:height 3:4"):
        layouts.detect(1024, 512, "vcross")
    with pytest.raises(layouts.LayoutError, match="angular needs a square image"):
        layouts.detect(1024, 512, "angular")


def test_exports_reconstruct_the_same_irradiance(forest):
    result = fit.project_sh(forest, bands=3)
    group = storage.sh_group(result, source="forest")
    d_yup = sphere.fibonacci(300)
    blender = np.stack([d_yup[:, 0], -d_yup[:, 2], d_yup[:, 1]], -1)  # glTF (x, y, z) = Blender (x, z, -y)
    truth = irradiance.evaluate(result.coeffs, blender)
    scale = np.abs(truth).max()
    chain = fit.prefilter(forest, size=16)  # the asset's specular part, small: its own tests are elsewhere
    for got in (babylon_irradiance(json.loads(exports.gltf(group, chain)), d_yup),
                threejs_irradiance(json.loads(exports.threejs(group)), d_yup)):
        np.testing.assert_allclose(got, truth, atol=ENGINE_DIGITS * scale)


def cmgen_direction(u, v):
    """The direction cmgen gives lat-long point (u, v) (0..1 from the left and top), from its
    source: equirectangularToCubemap reads pixel (u, v) for s with atan2(s.x, s.z) = pi (2u - 1) and
    asin(s.y) = pi (1/2 - v), and its default mirror then puts that pixel at (-s.x, s.y, s.z)."""
    theta, phi = math.pi * (2 * u - 1), math.pi * (0.5 - v)
    return np.stack([-np.cos(phi) * np.sin(theta), np.sin(phi), np.cos(phi) * np.cos(theta)], -1)


def test_the_filament_export_sits_beside_cmgens_output(forest):
    # Each lat-long pixel's lighting must come out where cmgen puts that pixel, the pixel's
    # Blender direction giving the truth: so the sh.txt matches cmgen's own for the same image.
    result = fit.project_sh(forest, bands=3)
    group = storage.sh_group(result, source="forest")
    dirs, _ = sphere.equirect_grid(32, 64)
    v, u = np.meshgrid((np.arange(32) + 0.5) / 32, (np.arange(64) + 0.5) / 64, indexing="ij")
    truth = irradiance.evaluate(result.coeffs, dirs.reshape(-1, 3))
    got = filament_irradiance(exports.filament(group), cmgen_direction(u, v).reshape(-1, 3))
    np.testing.assert_allclose(got, truth, atol=ENGINE_DIGITS * np.abs(truth).max())


def test_haar_model_exports_its_own_three_bands(forest):
    result = fit.project_haar(forest, terms=256, face_size=32)
    group = storage.haar_group(result)
    d = sphere.fibonacci(300)
    blender = np.stack([d[:, 0], -d[:, 2], d[:, 1]], -1)
    haar_e = maps.irradiance_at(group, blender)
    got = threejs_irradiance(json.loads(exports.threejs(group)), d)
    # a 3-band fit of the Haar model's lighting: within forest's 3-band error (2.5 %, DESIGN.md)
    assert np.sqrt(np.mean((got - haar_e) ** 2)) / np.sqrt(np.mean(haar_e ** 2)) < 0.035


def test_export_constants_are_the_basis():
    d = sphere.fibonacci(50)
    # The Filament writer's K must be our basis's constants: Y_i = K_i * p_i
    np.testing.assert_allclose(sh9_terms(d) * exports.K, sh.evaluate(d, 3), atol=FLOAT64)
