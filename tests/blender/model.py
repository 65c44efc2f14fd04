"""What a preview material should show, in numpy, from the stored model alone: the Diffuse and
Specular outputs of a world's node group at rendered normals, with the world's live Mapping
rotation and strength applied as the group applies them."""
import math

import bpy
import numpy as np

from basis_lighting.addon.core.basis import haar, irradiance, rotation, specular, split_sum
from basis_lighting.addon.core.model.glossy import MAP_RUNGS
from basis_lighting.addon.core.record import storage
from tests.blender.scene import unit


def image_rgb(image):
    w, h = image.size
    buf = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(buf)
    return buf.reshape(h, w, 4)[..., :3].astype(np.float64)  # bottom row first, as Blender keeps it


def bilinear(rgb, d):
    """A lat-long (bottom row first) sampled at unit directions as a GPU's linear filter does:
    texel centres at (i + 0.5) / size, wrapping in u, clamped in v."""
    h, w, _ = rgb.shape
    u = (0.5 - np.arctan2(d[:, 1], d[:, 0]) / (2 * math.pi)) * w - 0.5
    v = np.clip((0.5 + np.arcsin(np.clip(d[:, 2], -1, 1)) / math.pi) * h - 0.5, 0, h - 1)
    u0, v0 = np.floor(u).astype(int), np.minimum(np.floor(v).astype(int), h - 2)
    fu, fv = (u - u0)[:, None], (v - v0)[:, None]
    at = lambda r, c: rgb[r, c % w]
    return ((1 - fv) * ((1 - fu) * at(v0, u0) + fu * at(v0, u0 + 1))
            + fv * ((1 - fu) * at(v0 + 1, u0) + fu * at(v0 + 1, u0 + 1)))


def mapping(world):
    """The world's Mapping node, or None."""
    found = [n for n in world.node_tree.nodes if n.type == "MAPPING"] if world.node_tree else []
    return found[0] if found else None


def _matrix(node, euler):
    m = rotation.euler_xyz(np.asarray(euler, dtype=np.float64))
    return m.T if node.vector_type == "TEXTURE" else m


def to_stored(world, d):
    """World directions d (N, 3) in the frame the stored model was projected in: M0^T M1 d."""
    group, node = world[storage.KEY].to_dict(), mapping(world)
    if node is None:
        return d
    m0 = _matrix(node, group.get(storage.MAPPING_ROTATION, (0.0, 0.0, 0.0)))
    m1 = _matrix(node, node.inputs["Rotation"].default_value)
    return d @ (m0.T @ m1).T


def strength_factor(world):
    """The world's strength now over the one the model was projected under (1 when not live)."""
    stored = world[storage.KEY].get(storage.STRENGTH)
    if stored is None:
        return 1.0
    shader = next(n for n in world.node_tree.nodes if n.type in {"BACKGROUND", "EMISSION"})
    return shader.inputs["Strength"].default_value / stored


def irradiance_of(group, d):
    """E at directions d (N, 3) of a stored group of either method, in its own frame."""
    if group["method"] == "HAAR":
        size, index, rgb = storage.haar_terms(group)
        return haar.irradiance_of(index, rgb, size, d)
    return irradiance.evaluate(storage.sh_coefficients(group), d)


def diffuse(world, n):
    """albedo 1 * E(n) / pi of the stored model."""
    group = world[storage.KEY].to_dict()
    return strength_factor(world) * irradiance_of(group, to_stored(world, n)) / math.pi


def glossy(world, roughness, n, view, occlusion=1.0, faces=None, sunlit=1.0):
    """The Specular output at unit normals n (N, 3) seen along `view` (camera to surface): along
    the lobe's dominant direction, at its matched roughness M from the split-sum texture, SH with the
    factor polynomials from specular_sh_from, the stored maps mixed between neighbouring levels below
    it (by alpha = roughness^2 from the mirror, linearly in roughness above), times `occlusion`, plus
    the stored sun as GGX reflects it where the faces (true normals, N x 3; n if None) face it, times
    `sunlit` (N,) (0 where the sun is hidden)."""
    group = world[storage.KEY].to_dict()
    low, sh_from = group["specular_min_roughness"], group.get("specular_sh_from")
    d = to_stored(world, reflections(n, view, roughness))
    a, b, rough = split_sum.nearest(split_sum.texture(), -(n @ view), max(roughness, low))
    rough = np.maximum(rough, low)
    out = np.zeros_like(n)
    sh_part = np.zeros(len(n), bool) if sh_from is None else rough >= sh_from
    if sh_part.any():
        polys = specular.factor_polynomials(group["bands"], sh_from)
        factors = specular.polynomial_factors(polys, rough[sh_part], sh_from).T  # each pixel's (bands,)
        out[sh_part] = specular.sh_radiance(storage.sh_coefficients(group), d[sh_part], factors)
    if not sh_part.all():
        levels = np.asarray(group["specular_levels"])
        images = {im["basis_lighting_level"]: im for im in bpy.data.images
                  if im.get("basis_lighting_model") == world and isinstance(im.get("basis_lighting_level"), int)}
        keys = [int(np.argmin([abs(rung - level) for _, rung in MAP_RUNGS])) for level in levels]
        maps = np.stack([bilinear(image_rgb(images[key]), d[~sh_part]) for key in keys])
        r = rough[~sh_part]
        k = np.clip(np.searchsorted(levels, r + 1e-9) - 1, 0, len(levels) - 1)
        upper = np.minimum(k + 1, len(levels) - 1)
        power = np.where(levels[k] == 0.0, 2, 1)  # from the mirror the mix goes by alpha = roughness^2
        lo, hi = levels[k] ** power, levels[upper] ** power
        t = np.where(hi > lo, (r**power - lo) / np.where(hi > lo, hi - lo, 1), 0.0)
        pick = np.arange(len(r))
        out[~sh_part] = (1 - t)[:, None] * maps[k, pick] + t[:, None] * maps[upper, pick]
    out *= occlusion
    sun = storage.sun(group)
    if sun is not None and not sh_part.all():  # over the environment BRDF of Fresnel 1, as the shader divides it
        views = to_stored(world, np.broadcast_to(-view, n.shape)[~sh_part])
        lit = (to_stored(world, (n if faces is None else faces)[~sh_part]) @ sun.direction > 0)[:, None]
        lit = lit * np.broadcast_to(sunlit, (len(n),))[~sh_part, None]
        out[~sh_part] += lit * (specular.sun_reflected(sun, to_stored(world, n[~sh_part]), views, max(roughness, low))
                                / (a + b)[~sh_part, None])
    return strength_factor(world) * out


def reflections(n, view, roughness=0.0):
    """The GGX lobe's dominant direction for the view direction (camera to surface): its mirror
    r about each normal, drawn towards the normal by (1 - a) (sqrt(1 - a) + a), a = roughness^2
    (Lagarde and de Rousiers 2014)."""
    r = unit(view - 2 * (n @ view)[:, None] * n)
    a = roughness * roughness
    s = (1 - a) * (np.sqrt(1 - a) + a)
    return unit(n + s * (r - n))


def shown(world, shading, roughness, n, view):
    """What the preview material shows for `shading` (DIFFUSE, SPECULAR or BOTH; MATERIALS: the
    clay of the slots without a material of their own, diffuse)."""
    out = np.zeros_like(n)
    if shading in {"DIFFUSE", "BOTH", "MATERIALS"}:
        out = out + diffuse(world, n)
    if shading in {"SPECULAR", "BOTH"} and "specular_min_roughness" in world[storage.KEY]:
        out = out + glossy(world, roughness, n, view)
    return np.maximum(out, 0.0)  # an emission that rings below zero renders black


def rel_rms(got, want):
    return float(np.sqrt(np.mean((got - want) ** 2) / np.mean(want**2)))
