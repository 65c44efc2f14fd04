"""The World's `basis_lighting` property group: every custom-property key the extension writes,
the group's fields, the flat coefficient layout and the one-line summary of a stored model.

The same plain dict is stored as an ID-property group on the World and written as JSON by batch
conversion. `sh` is coefficient-major RGB: [c0.r, c0.g, c0.b, c1.r, ...].
"""
import hashlib

import numpy as np

from ..basis import sh, specular
from ..model.metrics import NEGATIVE

__all__ = ["KEY", "MAPPING_ROTATION", "STRENGTH", "INPUTS", "RENDER_TIME", "TABLE_KEY", "MATERIALS_KEY", "MODEL_TAG",
           "PICTURE_TAG", "LEVEL_KEY", "HASH_KEY", "SHOWN_KEY", "TRANSFER_KEY", "INSTANCES_KEY", "SHADOWED", "BAKED",
           "SUNLIT", "RELIT", "LIGHTMAP", "RECT", "BLOCK", "ATLAS", "FORMAT_VERSION", "StorageError", "group",
           "specular_fields", "sh_group", "haar_group", "haar_terms", "sun", "sh_coefficients", "validate",
           "at_strength", "model_digest", "params_of", "describe", "accuracy", "specular_text", "summary"]

KEY = "basis_lighting"  # World: the stored model (this module's groups), the contract
MAPPING_ROTATION = "mapping_rotation"  # field of KEY: the Mapping rotation it was projected under
STRENGTH = "strength"  # field of KEY: the live (non-zero) world strength its coefficients include
INPUTS = "inputs"  # field of KEY: {aspect: digest} of the world inputs it was projected from
RENDER_TIME = "render_time_s"  # field of KEY: the Cycles render a node-tree world needed first
TABLE_KEY = "basis_lighting_table"  # World: the error table, a JSON list of candidates (derived)
MATERIALS_KEY = "basis_lighting_materials"  # Object: {"count": n, "<slot>": its own material}
MODEL_TAG = "basis_lighting_model"  # node groups, Haar maps and preview materials: the world they serve
PICTURE_TAG = "basis_lighting_picture"  # pictures: {"world": World, "kind": maps.KINDS item}
LEVEL_KEY = "basis_lighting_level"  # specular maps: their level on the preview's ladder
HASH_KEY = "basis_lighting_hash"  # maps and pictures: model_digest() of what they show
SHOWN_KEY = "basis_lighting_shown"  # pictures as seen: {"view", "exposure"}, or the error's {"range"}
TRANSFER_KEY = "basis_lighting_transfer"  # Mesh (per vertex) or Object (per texel): its bake and what it was baked from
INSTANCES_KEY = "basis_lighting_instances"  # Collection instancer: {object name: the texel bake of that mesh it places}
# Mesh vector attribute (not a colour attribute: a bake leaves the active, render and exported
# colours alone): L . T per vertex (derived, relit live)
SHADOWED = "basis_lighting_shadowed"
BAKED = "basis_lighting_baked"  # Mesh float attribute: 1 where the node group shows SHADOWED
# Mesh float attribute: 1 where the bake's ray to the world's sun got through, 0 where it was
# blocked, shown where BAKED is 1 (derived; a texel's is the atlas's alpha)
SUNLIT = "basis_lighting_sunlit"
RELIT = (SHADOWED, BAKED, SUNLIT)  # the mesh attributes a relight writes, all of them derived
# Mesh corner vector attribute (not a UV map, so exports and UV editing never see it): the
# lightmap UV (u, v, 0) that per-texel transfer is laid on
LIGHTMAP = "basis_lighting_lightmap"
RECT = "basis_lighting_rect"  # Object: (u0, v0, size) of its lightmap's square in the world's atlas (derived)
# Object or instancer, read through the instancer: (du, dv, dsize) added to RECT, where an
# instance's square lies; a size of -2 shows none (derived)
BLOCK = "basis_lighting_block"
ATLAS = "shadows"  # LEVEL_KEY of the world's atlas image: L . T per texel of every texel-baked object (derived)
FORMAT_VERSION = 1


class StorageError(ValueError):
    """A stored group that does not follow the contract."""


def group(result, source=""):
    """Plain dict for a result of either method (model.results), with its specular fields."""
    out = haar_group(result, source) if result.method == "HAAR" else sh_group(result, source)
    return dict(out, **specular_fields(result.specular))


def specular_fields(glossy):
    """The fields of a model.glossy.Glossy (none without one): the lowest roughness served, where
    SH takes over (absent when it never does), the roughness of each prefiltered map, the sun the
    maps leave out (direction in world axes, RGB energy, RMS radius in radians), and the SH
    specular's relative RMS error at each checked roughness."""
    if glossy is None:
        return {}
    out = {"specular_min_roughness": float(glossy.min_roughness)}
    if glossy.sh_from is not None:
        out["specular_sh_from"] = float(glossy.sh_from)
    if glossy.maps:
        out["specular_levels"] = [float(r) for r, _ in glossy.maps]
    if glossy.sun is not None:
        out["specular_sun_direction"] = [float(v) for v in glossy.sun.direction]
        out["specular_sun_energy"] = [float(v) for v in glossy.sun.energy]
        out["specular_sun_radius"] = float(glossy.sun.radius)
    if glossy.errors:
        out["specular_checked"] = [float(r) for r, _ in glossy.errors]
        out["specular_errors"] = [e["rel_rms"] for _, e in glossy.errors]
    return out


def sh_group(result, source=""):
    """Plain dict for an SH result (model.results.SHResult)."""
    return {
        "format_version": FORMAT_VERSION,
        "method": "SH",
        "bands": int(result.bands),
        "sh": [float(v) for v in np.asarray(result.coeffs).reshape(-1)],
        "window": result.window,
        "window_weights": [float(v) for v in result.window_weights],
        "error_rel_rms": result.errors["rel_rms"],
        "error_max_rel": result.errors["max_rel"],
        "error_min_rel": result.errors["min_rel"],
        "project_time_s": result.timings["total_s"],
        "source": source,
    }


def haar_group(result, source=""):
    """Plain dict for a Haar result (model.results.HaarResult)."""
    return {
        "format_version": FORMAT_VERSION,
        "method": "HAAR",
        "face_size": int(result.face_size),
        "haar_index": [int(i) for i in result.index],
        "haar_rgb": [float(v) for v in np.asarray(result.rgb).reshape(-1)],
        "rule": result.rule,
        "error_rel_rms": result.errors["rel_rms"],
        "error_max_rel": result.errors["max_rel"],
        "error_min_rel": result.errors["min_rel"],
        "project_time_s": result.timings["total_s"],
        "source": source,
    }


def haar_terms(group):
    """(face_size, index (k,), rgb (k, 3)) from a stored group, checked for consistency."""
    if group is None or group.get("method") != "HAAR":
        raise StorageError("no Haar coefficients stored")
    n = int(group.get("face_size", 0))
    index = np.asarray(list(group.get("haar_index", [])), dtype=np.int64)
    rgb = np.asarray(list(group.get("haar_rgb", [])), dtype=np.float64)
    if n < 1 or n & (n - 1) or rgb.size != 3 * index.size or ((index < 0) | (index >= 6 * n * n)).any():
        raise StorageError(f"stored Haar terms are inconsistent: face_size {n}, {index.size} indices, "
                           f"{rgb.size} values")
    return n, index, rgb.reshape(-1, 3)


def sun(group):
    """The specular.Sun a stored group's maps leave out, or None."""
    if "specular_sun_energy" not in group:
        return None
    direction = np.asarray(list(group["specular_sun_direction"]), np.float64)
    energy = np.asarray(list(group["specular_sun_energy"]), np.float64)
    if direction.shape != (3,) or energy.shape != (3,) or not np.isclose(np.linalg.norm(direction), 1.0, atol=1e-4):
        raise StorageError(f"stored sun is inconsistent: direction {direction.tolist()}, energy {energy.tolist()}")
    return specular.Sun(direction, energy, float(group["specular_sun_radius"]), np.zeros(0, np.int64))


def sh_coefficients(group):
    """(n*n, 3) float64 coefficients from a stored group, checked against its band count."""
    if group is None or group.get("method") != "SH":
        raise StorageError("no SH coefficients stored")
    bands, flat = int(group.get("bands", 0)), np.asarray(list(group.get("sh", [])), dtype=np.float64)
    if bands < 1 or flat.size != 3 * sh.count(bands):
        raise StorageError(f"stored 'sh' has {flat.size} values; {bands} bands need {3 * sh.count(bands)}")
    return flat.reshape(-1, 3)


def validate(group):
    """Raises a StorageError unless `group` holds a usable model of either method."""
    if group is not None and group.get("method") == "HAAR":
        haar_terms(group)
    else:
        sh_coefficients(group)


def at_strength(group, strength):
    """The group as projected under another live `strength`: radiance, and so every coefficient,
    scales exactly with it. The group itself when it has no live strength or the same one."""
    stored = group.get(STRENGTH)
    if stored is None or strength is None or strength == stored:
        return group
    key = "haar_rgb" if group.get("method") == "HAAR" else "sh"
    return dict(group, **{key: [strength / stored * v for v in group[key]], STRENGTH: float(strength)})


def model_digest(group):
    """A digest of the stored model alone (method and coefficients): derived data (maps,
    pictures) records it to tell whether it is still current."""
    h = hashlib.sha1(str(group.get("method")).encode())
    if group.get("method") == "HAAR":
        n, index, rgb = haar_terms(group)
        for part in (np.int64(n), index, rgb):
            h.update(np.ascontiguousarray(part).tobytes())
    else:
        h.update(np.ascontiguousarray(sh_coefficients(group)).tobytes())
    return h.hexdigest()


def params_of(group):
    """The settings (model.settings names) that make the same model again from new inputs."""
    glossy = {"specular": "specular_min_roughness" in group,
              "min_roughness": float(group.get("specular_min_roughness", 0.0))}
    if group.get("method") == "HAAR":
        return {"method": "HAAR", "auto": False, "terms": len(group["haar_index"]), "face_size": group["face_size"],
                "rule": group["rule"], **glossy}
    return {"method": "SH", "auto": False, "bands": group["bands"], "window": group.get("window", "NONE"), **glossy}


def describe(group):
    """The stored model in words, e.g. "SH, 3 bands (9 coefficients), window None"."""
    if group.get("method") == "HAAR":
        n = group["face_size"]
        return f"Haar, {len(group['haar_index'])} terms on 6x{n}x{n}, rule {group.get('rule', '').title()}"
    return f"SH, {group['bands']} bands ({group['bands'] ** 2} coefficients), window {group.get('window', 'NONE').title()}"


def accuracy(group):
    """Its estimated irradiance error, e.g. "2.49 % RMS, max 43.0 %" (and the lowest value if negative)."""
    text = f"{100 * group['error_rel_rms']:.2f} % RMS, max {100 * group['error_max_rel']:.1f} %"
    return text + (f", lowest {100 * group['error_min_rel']:.1f} %" if group["error_min_rel"] < NEGATIVE else "")


def specular_text(group):
    """How the Specular output is served, e.g. "specular from roughness 0.00: SH from roughness 0.67,
    4 maps 0.00-0.67" (", the sun apart" where the maps leave one out); "" without."""
    if "specular_min_roughness" not in group:
        return ""
    low, sh_from, levels = group["specular_min_roughness"], group.get("specular_sh_from"), group.get("specular_levels")
    parts = ([f"SH from roughness {sh_from:.2f}"] if sh_from is not None else []) + (
        [f"{len(levels)} maps {levels[0]:.2f}-{levels[-1]:.2f}"] if levels else []) + (
        ["the sun apart"] if "specular_sun_energy" in group else [])
    return f"specular from roughness {low:.2f}: " + ", ".join(parts)


def summary(group, seconds=None):
    """The one-line summary the operator, the panel and the batch print."""
    seconds = group["project_time_s"] if seconds is None else seconds
    glossy = specular_text(group)
    return f"{describe(group)}; irradiance error {accuracy(group)}; {seconds:.2f} s" + (f"; {glossy}" if glossy else "")
