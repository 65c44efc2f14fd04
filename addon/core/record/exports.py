"""SH probes for other engines, from a stored group (either method).

All three targets are Y-up: their axes are glTF's, as Blender's glTF exporter maps them
(x, y, z) = Blender (x, z, -y). Each evaluates its 9 coefficients c_i against the same
polynomials of the unit normal in those axes, p = [1, y, z, x, xy, yz, 3z^2 - 1, xz, x^2 - y^2],
scaled differently:

    three.js  LightProbe.sh   radiance L_i in three.js's basis (ours: K_i p_i, no Condon-Shortley
                              sign); the shader convolves, E = sum A_l L_i K_i p_i.
    glTF      EXT_lights_image_based irradianceCoefficients, as Babylon.js reads them: irradiance
                              A_l L_i in the Condon-Shortley basis (odd m negated), E = sum c_i s_i K_i p_i.
    Filament  cmgen sh.txt    "irradiance, pre-scaled base": A_l L_i K_i / pi, so E / pi = sum c_i p_i.
"""
import json
import math
import uuid

import numpy as np

from ..basis import haar, irradiance, projection, rotation
from ..image import cubemap
from . import storage

__all__ = ["Y_UP", "K", "CONDON_SHORTLEY", "NAMES", "KINDS", "radiance_sh9", "gltf", "threejs", "filament",
           "WRITERS"]

# Blender direction = Y_UP @ direction in the Y-up axes.
Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
_R = 1.0 / math.sqrt(math.pi)
K = np.array([_R / 2, math.sqrt(3) * _R / 2, math.sqrt(3) * _R / 2, math.sqrt(3) * _R / 2,
              math.sqrt(15) * _R / 2, math.sqrt(15) * _R / 2, math.sqrt(5) * _R / 4,
              math.sqrt(15) * _R / 2, math.sqrt(15) * _R / 4])  # Y_i = K_i p_i
CONDON_SHORTLEY = np.array([1, -1, 1, -1, 1, -1, 1, -1, 1.0])
NAMES = ("L00", "L1-1", "L10", "L11", "L2-2", "L2-1", "L20", "L21", "L22")
KINDS = ("gltf", "threejs", "filament")


def radiance_sh9(group):
    """(9, 3) radiance coefficients in the Y-up axes: an SH model's first three bands, or the
    projection of a Haar model's cube map."""
    if group.get("method") == "HAAR":
        n, index, rgb = storage.haar_terms(group)
        weights = np.broadcast_to(cubemap.solid_angles(n), (6, n, n))
        coeffs = projection.project_samples(cubemap.directions(n), haar.synthesise(index, rgb, n), weights, 3)
    else:
        coeffs = np.zeros((9, 3))
        stored = storage.sh_coefficients(group)[:9]
        coeffs[: len(stored)] = stored
    return rotation.rotate(coeffs, Y_UP)


def _irradiance(group):
    return irradiance.convolve(radiance_sh9(group))


def gltf(group):
    """The glTF document fragment: an `extensions` object with one image-based light."""
    coeffs = _irradiance(group) * CONDON_SHORTLEY[:, None]
    light = {"name": group.get("source", ""), "intensity": 1.0, "rotation": [0.0, 0.0, 0.0, 1.0],
             "irradianceCoefficients": coeffs.tolist()}
    return json.dumps({"extensions": {"EXT_lights_image_based": {"ibls": [light]}}}, indent=1) + "\n"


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


def filament(group):
    """cmgen's sh.txt: one '(r, g, b); // name' line per coefficient."""
    coeffs = _irradiance(group) * (K / math.pi)[:, None]
    return "".join(f"({r:18.15f}, {g:18.15f}, {b:18.15f}); // {name}, irradiance, pre-scaled base\n"
                   for (r, g, b), name in zip(coeffs, NAMES))


WRITERS = {"gltf": (gltf, ".ibl.gltf.json"), "threejs": (threejs, ".lightprobe.json"), "filament": (filament, ".sh.txt")}
