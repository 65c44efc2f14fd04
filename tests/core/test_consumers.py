"""The exports as the engines' own loaders read them: the Khronos glTF-Validator, Babylon.js's
glTF loader (NullEngine), three.js's ObjectLoader and Filament's KTX1 reader (WebAssembly), run
by node from tests/consumers (npm packages pinned in its package-lock.json; `make test` installs
them)."""
import json
import math
import os

import numpy as np
import pytest

from basis_lighting.addon.core.basis import irradiance
from basis_lighting.addon.core.image import cubemap, sphere
from basis_lighting.addon.core.image import pixels as px
from basis_lighting.addon.core.record import conversion, exports, storage
from tests.data import bundled_hdris, read_exr
from tests.engines import node

# Irradiance through an engine's own SH code: float64 arithmetic on our 9 coefficients, so the
# issue's 0.1 % is loose; it catches any sign, axis, scale or order slip at once.
ENGINE = 1e-3
# An RGBD byte: 8 bits in gamma 2.2 give 2.2 / 255 relative at full scale, ~1.5 % at a quarter.
RGBD = 0.03


@pytest.fixture(scope="module", params=["sunrise", "forest"])
def exported(request, tmp_path_factory):
    out = tmp_path_factory.mktemp("exports")
    opts = {"method": "SH", "bands": 3, "window": "NONE", "auto": False, "tolerance": 0.01, "terms": 128,
            "face_size": 64, "rule": "IRRADIANCE", "out": str(out), "exports": ["gltf", "threejs", "filament", "ktx"],
            "map_height": 32, "layout": None, "part": None, "backup": False,
            "root": os.path.dirname(bundled_hdris()[request.param])}
    record = conversion.convert_image(bundled_hdris()[request.param], opts)
    return request.param, record, str(out / request.param)


def normals_yup(count=100):
    return sphere.fibonacci(count)


def truth(record, d_yup):
    """The stored model's irradiance at Y-up directions, taken to Blender's axes."""
    return irradiance.evaluate(storage.sh_coefficients(record), d_yup @ exports.Y_UP.T)


def test_the_gltf_passes_the_khronos_validator(exported):
    issues = node("validate.mjs", exported[2] + ".gltf")
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"][:5]


@pytest.mark.parametrize("handed", ["right-handed", "left-handed"])
def test_babylon_loads_the_gltf_with_the_projects_irradiance(exported, handed):
    name, record, base = exported
    got = node("babylon.mjs", base + ".gltf", handed)
    h = np.asarray(got["harmonics"])
    d = normals_yup()
    x, y, z = d.T
    # Babylon's PBR shader (computeEnvironmentIrradiance, harmonics branch): E / pi in its scene's frame.
    terms = np.stack([np.ones_like(x), y, z, x, y * x, y * z, 3 * z * z - 1, z * x, x * x - y * y], -1)
    want = truth(record, d)
    np.testing.assert_allclose(math.pi * terms @ h, want, atol=ENGINE * np.abs(want).max())
    assert got["size"] == exports.SPECULAR_SIZE and got["lodGenerationScale"] == pytest.approx(3 / 7)
    # The environment keeps glTF's axes; a left-handed scene (Babylon's default) mirrors the glTF
    # content along X under its root node, and with it the lighting seen on that content.
    mirror = np.diag([1.0, 1.0, 1.0, 1.0] if handed == "right-handed" else [-1.0, 1.0, 1.0, 1.0])
    np.testing.assert_allclose(np.reshape(got["root"], (4, 4)), mirror, atol=1e-12)


def test_three_reads_the_light_probe_with_the_projects_irradiance(exported):
    _, record, base = exported
    d = normals_yup()
    got = node("three.mjs", base + ".lightprobe.json", stdin=json.dumps(d.tolist()))
    want = truth(record, d)
    np.testing.assert_allclose(got["irradiance"], want, atol=ENGINE * np.abs(want).max())


def gl_direction(face, row, col, n):
    """OpenGL's cube-map convention (glTF's face order +X -X +Y -Y +Z -Z), written here from the
    GL specification's table: s, t from the image's left and top, (sc, tc) = 2 (s, t) - 1."""
    sc, tc = 2 * (np.asarray(col) + 0.5) / n - 1, 2 * (np.asarray(row) + 0.5) / n - 1
    one = np.ones_like(sc)
    table = np.stack([np.stack(t, -1) for t in [(one, -tc, -sc), (-one, -tc, sc), (sc, one, tc), (sc, -one, -tc),
                                                (sc, -tc, one), (-sc, -tc, -one)]])
    d = table[np.asarray(face), np.arange(np.size(sc)).reshape(np.shape(sc))]
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def decoded_faces(doc, level):
    """The RGBD PNG faces of one specular level, decoded as Babylon's shader does."""
    import base64
    import tempfile

    import OpenImageIO as oiio
    light = doc["extensions"]["EXT_lights_image_based"]["lights"][0]
    faces = []
    for index in light["specularImages"][level]:
        with tempfile.NamedTemporaryFile(suffix=".png") as f:
            f.write(base64.b64decode(doc["images"][index]["uri"].split(",", 1)[1]))
            f.flush()
            config = oiio.ImageSpec()
            config.attribute("oiio:UnassociatedAlpha", 1)  # RGBD's alpha is D, not coverage
            rgba = oiio.ImageBuf(f.name, 0, 0, config).get_pixels(oiio.FLOAT)
        faces.append((rgba[..., :3] ** 2.2) / rgba[..., 3:] * light["intensity"])
    return np.stack(faces)


def test_the_specular_faces_put_the_sun_where_blender_has_it(exported):
    name, record, base = exported
    if name != "sunrise":
        pytest.skip("the sun test needs a sun")
    doc = json.load(open(base + ".gltf"))
    faces = decoded_faces(doc, 0)
    face, row, col = np.unravel_index(np.argmax(faces.sum(-1)), faces.shape[:3])
    sun_gltf = gl_direction([face], [row], [col], faces.shape[1])[0]
    rgb, _ = px.sanitize(read_exr(bundled_hdris()[name]))
    dirs, _ = sphere.equirect_grid(*rgb.shape[:2])
    sun_blender = dirs.reshape(-1, 3)[np.argmax(rgb.sum(-1))]
    # Within a texel of level 0 (0.9 degrees at 128^2 faces).
    assert sun_blender @ (exports.Y_UP @ sun_gltf) > math.cos(math.radians(1.5))


def test_the_specular_faces_hold_the_prefiltered_chain(exported):
    from basis_lighting.addon.core.model import fit
    name, _, base = exported
    doc = json.load(open(base + ".gltf"))
    chain = fit.prefilter(px.sanitize(read_exr(bundled_hdris()[name]))[0], size=exports.SPECULAR_SIZE)
    assert len(doc["extensions"]["EXT_lights_image_based"]["lights"][0]["specularImages"]) == len(chain)
    rng = np.random.default_rng(5)
    for level, (_, cube) in enumerate(chain):
        faces, n = decoded_faces(doc, level), cube.shape[1]
        face, row, col = (rng.integers(0, k, 256) for k in (6, n, n))
        want = cube[cubemap.texel_of(gl_direction(face, row, col, n) @ exports.Y_UP.T, n)]
        got = faces[face, row, col]
        bright = want.max(-1) > 1e-3 * cube.max()
        np.testing.assert_allclose(got[bright], want[bright], rtol=RGBD, atol=RGBD * 0.25 * want.max())


def test_filament_reads_the_ktx_as_cmgen_writes_it(exported):
    from basis_lighting.addon.core.model import fit
    name, _, base = exported
    got = node("filament.mjs", base + "_ibl.ktx")
    # What createIblFromKtx1 asks of it: a cube map in a float format it expects (RGB32F), and the
    # "sh" key it splits into 27 floats, here the same coefficients as the sh.txt beside it.
    assert got["cubemap"] and got["info"]["glInternalFormat"] in (35898, 33327, 34837)
    assert got["info"]["pixelWidth"] == got["info"]["pixelHeight"] == exports.SPECULAR_SIZE
    sh_txt = [float(v) for line in open(base + ".sh.txt") for v in line.split(")")[0][1:].split(",")]
    np.testing.assert_allclose([float(v) for v in got["sh"].split()[:27]], sh_txt, rtol=1e-12, atol=1e-15)
    # cmgen's full chain: 128 down to 1 at roughness level / 7; every texel as Filament reads it
    # equals the prefiltered chain at the GL cube-map direction (the GL table above) in cmgen's axes.
    rgb = px.sanitize(read_exr(bundled_hdris()[name]))[0]
    chain = fit.prefilter(rgb, size=exports.SPECULAR_SIZE, lowest=1)
    assert len(got["levels"]) == len(chain) == 8
    for level, (_, cube) in enumerate(chain):
        n = cube.shape[1]
        faces = np.reshape(got["levels"][level], (6, n, n, 3))
        face, row, col = (a.ravel() for a in np.meshgrid(np.arange(6), np.arange(n), np.arange(n), indexing="ij"))
        want = cube[cubemap.texel_of(gl_direction(face, row, col, n) @ exports.CMGEN.T, n)]
        np.testing.assert_array_equal(faces.reshape(-1, 3), want.astype(np.float32))
    if name == "sunrise":  # the sun where Blender has it: within a texel of level 0
        top = np.reshape(got["levels"][0], (6, exports.SPECULAR_SIZE, exports.SPECULAR_SIZE, 3))
        face, row, col = np.unravel_index(np.argmax(top.sum(-1)), top.shape[:3])
        sun_cmgen = gl_direction([face], [row], [col], exports.SPECULAR_SIZE)[0]
        dirs, _ = sphere.equirect_grid(*rgb.shape[:2])
        sun_blender = dirs.reshape(-1, 3)[np.argmax(rgb.sum(-1))]
        assert sun_blender @ (exports.CMGEN @ sun_cmgen) > math.cos(math.radians(1.5))
