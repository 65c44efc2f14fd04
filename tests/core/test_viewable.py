"""Pictures people can read (core.image.viewable, --pictures): the diverging colour map as a PNG
decodes symmetric about 0 and monotonic, the view transforms are Blender's own, and the batch's
error picture of sunrise gives the sun's side the sign the brute-force truth gives it."""
import os

import numpy as np

from basis_lighting.addon.core.basis import irradiance
from basis_lighting.addon.core.image import image_io, sphere, viewable
from basis_lighting.addon.core.image import pixels as px
from basis_lighting.addon.core.record import conversion, storage
from tests.data import blender_ocio_config, bundled_hdris


def decoded(rgb8):
    """The bytes as a PNG file holds them, read back by OpenImageIO (no colour conversion)."""
    rgba = np.concatenate([rgb8, np.full(rgb8.shape[:-1] + (1,), 255, np.uint8)], -1)
    return image_io.bytes_rgba8(image_io.png(rgba), "colour map")[..., :3].astype(int)


def test_the_colour_map_is_symmetric_about_zero_and_monotonic():
    t = np.linspace(-1.5, 1.5, 301)[None, :]  # beyond +-1 it saturates
    c = decoded(viewable.diverging(t, 1.0))[0]
    assert (c[150] == 255).all()  # white at 0
    np.testing.assert_array_equal(c[::-1], c[:, ::-1])  # the colour at -t: red and blue swapped
    positive = c[150:]
    assert (np.diff(positive, axis=0) <= 0).all()  # every channel falls (or holds) from white to red
    assert (np.diff(positive[:100, 1:], axis=0) < 0).all()  # green and blue fall strictly within the range
    assert (positive[100:] == positive[100]).all()  # saturated beyond the range
    red, blue = c[-1], c[0]
    assert red[0] > 2 * red[2] and blue[2] > 2 * blue[0]


def test_the_range_is_round_and_holds_99_percent():
    values = np.random.default_rng(1).normal(0.0, 0.03, 10_000)
    limit = viewable.error_range(values)
    assert np.mean(np.abs(values) <= limit) >= 0.99
    assert limit / 10 ** np.floor(np.log10(limit)) in (1.0, 2.0, 5.0)
    assert viewable.range_text(0.05) == "\u00b15 %"


def test_standard_is_the_srgb_curve_of_the_exposed_light():
    rgb = np.random.default_rng(2).uniform(0.0, 1.5, (8, 16, 3)).astype(np.float32)
    got = viewable.view(rgb, "Standard", 1.0, blender_ocio_config()).astype(int)
    v = np.clip(2.0 * rgb, 0.0, 1.0)
    srgb = np.where(v <= 0.0031308, 12.92 * v, 1.055 * v ** (1 / 2.4) - 0.055)  # IEC 61966-2-1
    assert np.abs(got - np.round(255 * srgb)).max() <= 1  # one byte: OCIO's own curve evaluation


def test_agx_keeps_highlights_that_standard_clips():
    rgb = np.array([[[v, v, v] for v in (0.18, 1.0, 2.0, 4.0, 8.0)]], np.float32)
    agx = viewable.view(rgb, "AgX", 0.0, blender_ocio_config()).astype(int)[0, :, 0]
    standard = viewable.view(rgb, "Standard", 0.0, blender_ocio_config()).astype(int)[0, :, 0]
    assert (standard[1:] == 255).all() and (np.diff(agx) > 0).all() and agx[-1] < 255
    assert agx[0] == standard[0]  # both put mid-grey (0.18) at the same display value


def test_the_batch_error_picture_gives_the_suns_error_its_sign(tmp_path):
    # One band (a constant): physics fixes the signs. Facing the sun the truth is brighter than the
    # average the model holds (blue), facing away it is darker (red).
    path = bundled_hdris()["sunrise"]
    opts = {"method": "SH", "bands": 1, "window": "NONE", "auto": False, "tolerance": 0.01, "terms": 128,
            "face_size": 64, "rule": "IRRADIANCE", "out": str(tmp_path), "exports": ["pictures"], "map_height": 64,
            "layout": None, "part": None, "root": os.path.dirname(path), "ocio": blender_ocio_config()}
    record = conversion.convert_image(path, opts)
    pictures = {k: image_io.bytes_rgba8((tmp_path / f"sunrise.{k}.png").read_bytes(), k)[..., :3].astype(int)
                for k in ("radiance", "irradiance", "error")}
    assert all(p.shape == (64, 128, 3) for p in pictures.values())
    limit = record["pictures"]["error_range"]
    assert record["pictures"]["view"] == "AgX" and limit > 0

    # The sun: the HDRI's brightest pixel; the truth at it and opposite it, brute force over the whole image.
    hdr = image_io.read(path).rgb
    row, col = np.unravel_index(np.argmax(hdr @ px.LUMINANCE), hdr.shape[:2])
    dirs, weights = sphere.equirect_grid(*hdr.shape[:2])
    normals = np.stack([dirs[row, col], -dirs[row, col]])
    truth = irradiance.brute_force(dirs.reshape(-1, 3), hdr.reshape(-1, 3), weights.ravel(), normals) @ px.LUMINANCE
    model = irradiance.evaluate(storage.sh_coefficients(record), normals) @ px.LUMINANCE
    relative = (model - truth) / truth
    assert relative[0] < 0 < relative[1]
    r, c = sphere.equirect_pixel(normals, 64, 128)
    got = pictures["error"][r, c]
    assert got[0, 2] > got[0, 0] and got[1, 0] > got[1, 2], got  # blue, then red
    # Each pixel is the colour map of the truth's error, to a few bytes: the picture's truth merges
    # the image into 16k blocks (0.8 % of the luminance apart at worst), and a pixel's centre is
    # within half a pixel (1.4 degrees) of the normal asked for.
    assert np.abs(got - viewable.diverging(relative, limit)).max() <= 4
