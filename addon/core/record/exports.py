"""Lighting for other engines, from a stored group (either method) and, for glTF, the specular
mip chain of its radiance.

All three targets are Y-up. three.js and glTF use glTF's axes, as Blender's glTF exporter maps
them: (x, y, z) = Blender (x, z, -y); Filament's sh.txt uses the axes cmgen gives a lat-long.
Each evaluates its 9 coefficients c_i against the same polynomials of the unit normal in its axes,
p = [1, y, z, x, xy, yz, 3z^2 - 1, xz, x^2 - y^2],
scaled differently:

    three.js  LightProbe.sh   radiance L_i in three.js's basis (ours: K_i p_i, no Condon-Shortley
                              sign); the shader convolves, E = sum A_l L_i K_i p_i.
    glTF      EXT_lights_image_based irradianceCoefficients, as Babylon.js reads them: irradiance
                              A_l L_i in the Condon-Shortley basis (odd m negated), E = sum c_i s_i K_i p_i;
                              with the specular mip chain as RGBD PNG cube faces, in one .gltf asset.
    Filament  cmgen sh.txt    "irradiance, pre-scaled base": A_l L_i K_i / pi, so E / pi = sum c_i p_i,
                              in cmgen's own axes (CMGEN), not glTF's: beside cmgen's specular maps.
              cmgen _ibl.ktx  the specular mip chain as cmgen writes it for Filament's IBL: a KTX1
                              RGB32F cube map, a full chain down to 1x1 at roughness level / (N - 1),
                              GL faces in cmgen's axes, and the same 9 coefficients as "sh" metadata.
"""
import base64
import json
import math
import struct
import uuid

import numpy as np

from ..basis import haar, irradiance, projection, rotation
from ..basis import sh as sh_basis
from ..image import cubemap, image_io, sphere
from . import storage

__all__ = ["Y_UP", "CMGEN", "K", "CONDON_SHORTLEY", "NAMES", "KINDS", "GL_FACES", "RGBD_RANGE", "radiance_sh9",
           "gl_face_directions", "rgbd", "from_rgbd", "EXT", "ibl_light", "gltf", "gltf_radiance",
           "gl_cube_lat_long", "threejs", "filament", "ktx", "WRITERS", "ASSETS", "SPECULAR_SIZE"]

# Blender direction = Y_UP @ direction in the Y-up axes.
Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
# Blender direction = CMGEN @ direction in cmgen's axes. cmgen reads a lat-long with its centre
# column along +Z, +Y up (CubemapUtils::equirectangularToCubemap), then mirrors X by default; the
# same pixels in Blender put the centre along +X and +Z up: Blender (x, y, z) = cmgen (z, x, y).
CMGEN = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
_R = 1.0 / math.sqrt(math.pi)
K = np.array([_R / 2, math.sqrt(3) * _R / 2, math.sqrt(3) * _R / 2, math.sqrt(3) * _R / 2,
              math.sqrt(15) * _R / 2, math.sqrt(15) * _R / 2, math.sqrt(5) * _R / 4,
              math.sqrt(15) * _R / 2, math.sqrt(15) * _R / 4])  # Y_i = K_i p_i
CONDON_SHORTLEY = np.array([1, -1, 1, -1, 1, -1, 1, -1, 1.0])
EXT = "EXT_lights_image_based"
NAMES = ("L00", "L1-1", "L10", "L11", "L2-2", "L2-1", "L20", "L21", "L22")
KINDS = ("gltf", "threejs", "filament", "ktx")


def radiance_sh9(group, axes=Y_UP):
    """(9, 3) radiance coefficients in other axes (Blender direction = axes @ direction), Y-up
    by default: an SH model's first three bands, or the projection of a Haar model's cube map."""
    if group.get("method") == "HAAR":
        n, index, rgb = storage.haar_terms(group)
        weights = np.broadcast_to(cubemap.solid_angles(n), (6, n, n))
        coeffs = projection.project_samples(cubemap.directions(n), haar.synthesise(index, rgb, n), weights, 3)
    else:
        coeffs = np.zeros((9, 3))
        stored = storage.sh_coefficients(group)[:9]
        coeffs[: len(stored)] = stored
    return rotation.rotate(coeffs, axes)


def _irradiance(group, axes=Y_UP):
    return irradiance.convolve(radiance_sh9(group, axes))


# Cube faces in glTF's order (+X, -X, +Y, -Y, +Z, -Z) with OpenGL's orientation, in the Y-up
# axes: the direction of face coordinates (sc, tc), each -1..1 from the image's left and top.
GL_FACES = (lambda sc, tc: (np.ones_like(sc), -tc, -sc), lambda sc, tc: (-np.ones_like(sc), -tc, sc),
            lambda sc, tc: (sc, np.ones_like(sc), tc), lambda sc, tc: (sc, -np.ones_like(sc), -tc),
            lambda sc, tc: (sc, -tc, np.ones_like(sc)), lambda sc, tc: (-sc, -tc, -np.ones_like(sc)))
RGBD_RANGE = 255.0  # the largest value Babylon.js's RGBD holds (its rgbdMaxRange)


def gl_face_directions(n):
    """Unit Y-up directions (6, N, N, 3) of the texel centres of glTF's cube faces."""
    c = -1.0 + (2.0 * np.arange(n) + 1.0) / n
    sc, tc = np.meshgrid(c, c)
    d = np.stack([np.stack(face(sc, tc), -1) for face in GL_FACES])
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def rgbd(rgb):
    """Linear RGB (..., 3), at most RGBD_RANGE, as Babylon.js's RGBD bytes (..., 4): D =
    floor(255 / max) / 255 in alpha (at most 1), the RGB times D in gamma 2.2; rgb = rgb'^2.2 / D."""
    d = np.clip(np.floor(np.maximum(RGBD_RANGE / np.maximum(rgb.max(-1), 1e-6), 1.0)) / 255.0, 0.0, 1.0)
    encoded = np.clip(np.maximum(rgb * d[..., None], 0.0) ** (1 / 2.2), 0.0, 1.0)
    return np.round(np.concatenate([encoded, d[..., None]], -1) * 255.0).astype(np.uint8)


def _gl_cube(cube, axes):
    """A Blender-axis cube (6, N, N, 3) as GL cube faces in other axes, texel centres onto texel centres."""
    n = cube.shape[1]
    return cube[cubemap.texel_of(gl_face_directions(n) @ axes.T, n)]


def _accessor(doc, blob, values, kind, target=None, bounds=False):
    """Appends `values` to the binary blob with a bufferView and accessor of glTF `kind`; its index."""
    data = np.ascontiguousarray(values, np.uint32 if kind == "SCALAR" else np.float32)
    view = {"buffer": 0, "byteOffset": len(blob), "byteLength": data.nbytes}
    if target is not None:
        view["target"] = target
    blob.extend(data.tobytes())
    doc["bufferViews"].append(view)
    accessor = {"bufferView": len(doc["bufferViews"]) - 1, "componentType": 5125 if kind == "SCALAR" else 5126,
                "count": len(data), "type": kind}
    if bounds:
        accessor["min"], accessor["max"] = data.min(axis=0).tolist(), data.max(axis=0).tolist()
    doc["accessors"].append(accessor)
    return len(doc["accessors"]) - 1


def _shadowed_meshes(doc, shadows):
    """The baked meshes as glTF meshes with their transfer as _BASIS_SH0... attributes, and the
    radiance they pair with in the light's extras, all in glTF's axes (both turned by the same
    exact SH rotation, so each vertex's L . T is unchanged)."""
    coeffs, meshes = shadows
    blob, nodes = bytearray(), []
    doc.update(buffers=[], bufferViews=[], accessors=[], meshes=[])
    for name, points, normals, triangles, transfer in meshes:
        turned = rotation.rotate(np.asarray(transfer, np.float64).T, Y_UP).T
        groups = np.zeros((len(turned), -(-turned.shape[1] // 4) * 4), np.float32)
        groups[:, : turned.shape[1]] = turned
        unit = normals @ Y_UP
        unit = np.where(np.linalg.norm(unit, axis=1, keepdims=True) > 0.5, unit, (0.0, 1.0, 0.0))  # faceless: any unit
        attributes = {"POSITION": _accessor(doc, blob, points @ Y_UP, "VEC3", 34962, bounds=True),
                      "NORMAL": _accessor(doc, blob, unit, "VEC3", 34962)}
        for k in range(groups.shape[1] // 4):
            attributes[f"_BASIS_SH{k}"] = _accessor(doc, blob, groups[:, 4 * k : 4 * k + 4], "VEC4", 34962)
        indices = _accessor(doc, blob, np.asarray(triangles).ravel(), "SCALAR", 34963)
        doc["meshes"].append({"name": name, "primitives": [{"attributes": attributes, "indices": indices}]})
        nodes.append({"name": name, "mesh": len(doc["meshes"]) - 1})
    doc["buffers"].append({"byteLength": len(blob),
                           "uri": "data:application/octet-stream;base64," + base64.b64encode(bytes(blob)).decode()})
    bands = sh_basis.bands_of(len(coeffs))
    extras = {"basis_lighting_radiance": {"bands": bands, "coefficients": rotation.rotate(coeffs, Y_UP).tolist()}}
    return nodes, extras


def ibl_light(group, chain):
    """One EXT_lights_image_based light and its images (glTF image objects, PNG data URIs, which
    any glTF container holds): the irradiance coefficients as Babylon.js reads them and the
    specular mip chain [(roughness, Blender-axis cube)] as RGBD cube faces, its specularImages
    numbering the images from 0. Values are stored divided by `intensity`, chosen so that the
    brightest texel fits RGBD's range."""
    peak = max(float(cube.max()) for _, cube in chain)
    intensity = max(peak / RGBD_RANGE, 1.0)
    images, mips = [], []
    for _, cube in chain:
        faces = rgbd(_gl_cube(cube, Y_UP) / intensity)
        mips.append(list(range(len(images), len(images) + 6)))
        images += [{"uri": "data:image/png;base64," + base64.b64encode(image_io.png(f)).decode()} for f in faces]
    coeffs = _irradiance(group) * CONDON_SHORTLEY[:, None] / intensity
    light = {"name": group.get("source", ""), "intensity": intensity, "rotation": [0.0, 0.0, 0.0, 1.0],
             "irradianceCoefficients": coeffs.tolist(), "specularImageSize": chain[0][1].shape[1],
             "specularImages": mips}
    return light, images


def gltf(group, chain, shadows=None):
    """A glTF 2.0 asset (.gltf, its images inline) holding one EXT_lights_image_based light
    (ibl_light), referenced by its scene.

    With `shadows` = (radiance coefficients (n*n, 3) in Blender's world axes, [(name, points,
    normals, triangles, transfer (N, n*n))]), the baked meshes come along: each vertex's transfer
    as _BASIS_SH0, _BASIS_SH1, ... (VEC4 float, coefficients 4k..4k+3 in this project's SH basis,
    zero-padded), and the radiance as the light's extras.basis_lighting_radiance; an engine's
    shadowed diffuse is albedo * max(0, sum_i L_i T_i) per vertex."""
    light, images = ibl_light(group, chain)
    doc = {"asset": {"version": "2.0", "generator": "Basis Lighting"}, "extensionsUsed": [EXT],
           "extensions": {EXT: {"lights": [light]}}, "images": images, "scene": 0,
           "scenes": [{"name": group.get("source", ""), "nodes": [0], "extensions": {EXT: {"light": 0}}}],
           "nodes": [{"name": "Basis Lighting"}]}
    if shadows is not None:
        nodes, light["extras"] = _shadowed_meshes(doc, shadows)
        doc["scenes"][0]["nodes"] += list(range(1, 1 + len(nodes)))
        doc["nodes"] += nodes
    return json.dumps(doc, indent=1) + "\n"


def gltf_radiance(light):
    """The inverse of ibl_light's coefficients: a light's 9 irradianceCoefficients, as any tool
    writes them for Babylon.js, as radiance coefficients (9, 3) of this project's SH in Blender's
    axes. The light's rotation quaternion (x, y, z, w) turns the environment in glTF's axes."""
    c = np.asarray(light["irradianceCoefficients"], np.float64).reshape(9, 3) * float(light.get("intensity", 1.0))
    l, _ = sh_basis.degrees(3)
    radiance = c * CONDON_SHORTLEY[:, None] / irradiance.lambert(3)[l, None]
    x, y, z, w = light.get("rotation", (0.0, 0.0, 0.0, 1.0))
    turn = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    return rotation.rotate(rotation.rotate(radiance, turn.T), Y_UP.T)


def from_rgbd(rgba, intensity=1.0):
    """Linear RGB (..., 3) of Babylon.js's RGBD bytes (..., 4) (rgbd()'s inverse) times `intensity`."""
    value = rgba.astype(np.float64) / 255.0
    return value[..., :3] ** 2.2 / np.maximum(value[..., 3:], 1.0 / 255.0) * intensity


def gl_cube_lat_long(faces, height, supersample=4):
    """A lat-long (height, 2 height, 3) in Blender's axes of glTF's cube faces (6, N, N, 3) in Y-up
    axes (as ibl_light writes them), keeping each texel's energy: every pixel averages its
    supersample^2 sub-pixels, each the value of the texel holding it, rescaled so that the
    sub-pixels of a texel cover exactly its solid angle (nearest lookup alone put 10 % more of
    sunrise's sun in the image)."""
    n, s = faces.shape[1], supersample
    dirs, weights = sphere.equirect_grid(height * s, 2 * height * s)
    texel = np.ravel_multi_index(_gl_texel_of(dirs @ Y_UP, n), (6, n, n))
    covered = np.bincount(texel.ravel(), weights.ravel(), minlength=6 * n * n)
    texel_sa = np.tile(cubemap.solid_angles(n).ravel(), 6)
    energy = faces.reshape(-1, 3)[texel] * (texel_sa / np.maximum(covered, 1e-30))[texel, None] * weights[..., None]
    blocks = lambda a: a.reshape(height, s, 2 * height, s, *a.shape[2:]).sum((1, 3))
    return blocks(energy) / blocks(weights)[..., None]


def _gl_texel_of(d, n):
    """(face, row, column) of glTF's cube texel holding each Y-up direction (..., 3): GL_FACES inverted."""
    axis = np.argmax(np.abs(d), -1)
    major = np.take_along_axis(d, axis[..., None], -1)[..., 0]
    face = 2 * axis + (major < 0)
    x, y, z = (d / np.abs(major)[..., None]).transpose(-1, *range(d.ndim - 1))
    sc = np.choose(face, [-z, z, x, x, x, -x])
    tc = np.choose(face, [-y, -y, z, -z, -y, -y])
    texel = lambda t: np.clip(((t + 1.0) * 0.5 * n).astype(np.int64), 0, n - 1)
    return face, texel(tc), texel(sc)


def threejs(group):
    """three.js Object3D JSON of a LightProbe (ObjectLoader reads it); uuid from the content."""
    sh = radiance_sh9(group).reshape(-1).tolist()
    name = uuid.uuid5(uuid.NAMESPACE_URL, "basis-lighting:" + json.dumps(sh)).hex
    obj = {"uuid": f"{name[:8]}-{name[8:12]}-{name[12:16]}-{name[16:20]}-{name[20:]}".upper(),
           "type": "LightProbe", "name": group.get("source", ""), "layers": 1,
           "matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1], "up": [0, 1, 0],
           "color": 16777215, "intensity": 1, "sh": sh}
    return json.dumps({"metadata": {"version": 4.6, "type": "Object", "generator": "Basis Lighting"},
                       "object": obj}, indent=1) + "\n"


def _cmgen_sh(group):
    """cmgen's 9 "irradiance, pre-scaled base" coefficients (9, 3), in its axes."""
    return _irradiance(group, CMGEN) * (K / math.pi)[:, None]


def filament(group):
    """cmgen's sh.txt: one '(r, g, b); // name' line per coefficient, in cmgen's axes, so that it
    matches cmgen's own output for the same lat-long image."""
    return "".join(f"({r:18.15f}, {g:18.15f}, {b:18.15f}); // {name}, irradiance, pre-scaled base\n"
                   for (r, g, b), name in zip(_cmgen_sh(group), NAMES))


_KTX_ID = b"\xabKTX 11\xbb\r\n\x1a\n"
_GL_FLOAT, _GL_RGB, _GL_RGB32F = 0x1406, 0x1907, 0x8815  # one of the formats Filament's IBL loader expects


def ktx(group, chain):
    """cmgen's _ibl.ktx for Filament's IndirectLight: a KTX1 cube map of the specular mip chain
    [(roughness, Blender-axis cube)] as RGB32F GL faces in cmgen's axes, with the key "sh" holding
    the 9 pre-scaled irradiance coefficients as cmgen writes them ("r g b" lines)."""
    sh = "".join(f"{r!r} {g!r} {b!r}\n" for r, g, b in _cmgen_sh(group).tolist())
    pair = b"sh\0" + sh.encode() + b"\0"
    pair = struct.pack("<I", len(pair)) + pair + b"\0" * (-len(pair) % 4)
    n = chain[0][1].shape[1]
    out = [_KTX_ID, struct.pack("<13I", 0x04030201, _GL_FLOAT, 4, _GL_RGB, _GL_RGB32F, _GL_RGB, n, n, 0, 0, 6,
                                len(chain), len(pair)), pair]
    for _, cube in chain:
        faces = _gl_cube(cube, CMGEN).astype("<f4")
        out += [struct.pack("<I", faces[0].nbytes)] + [face.tobytes() for face in faces]  # rows are 4-byte aligned
    return b"".join(out)


WRITERS = {"threejs": (threejs, ".lightprobe.json"), "filament": (filament, ".sh.txt")}  # from the record alone
# From the record and the specular mip chain of its radiance, down to the face size given.
ASSETS = {"gltf": (gltf, ".gltf", 16), "ktx": (ktx, "_ibl.ktx", 1)}
SPECULAR_SIZE = 128  # face size of an asset's specular level 0
