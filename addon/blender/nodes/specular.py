"""The groups' Specular output: the prefiltered radiance along the view's reflection at the
Roughness input (clamped to the lowest roughness served), read at the BRDF lobe's matched
roughness M from the split-sum table (wider than the Roughness at grazing). From the roughness where the SH model
meets the tolerance (specular_sh_from), the SH band sums at the reflection times the lobe's
factors, each a polynomial in roughness; below it, the prefiltered lat-long maps sampled by
direction, two neighbouring levels mixed as engines mix mips: from the mirror to the first rung by
alpha = roughness^2, above it linearly in roughness (model.glossy), plus the sun the maps leave out
as GGX reflects it (specular.sun_reflected). The Occlusion input scales the world's part, not the
sun's: its glint is the sun's visibility, which ambient occlusion does not tell; a bake's rays to
the sun tell it (common.sunlit)."""
import math

import bpy

from ...core.basis import specular
from ...core.model import glossy
from ...core.record import storage
from .common import environment_brdf, float_image, latlong, level_image, live_rotation, node, sunlit, write_image

__all__ = ["key", "write_maps", "build"]


def key(group):
    """What the specular nodes are built for, as a tag value: "" without specular."""
    if "specular_min_roughness" not in group:
        return ""
    sun = storage.sun(group)  # a group without one keeps the tag it had before suns were drawn apart
    return repr((round(group["specular_min_roughness"], 6), group.get("specular_sh_from"),
                 [round(r, 6) for r in group.get("specular_levels", [])])
                + (() if sun is None else ([round(float(v), 6) for v in (*sun.direction, *sun.energy, sun.radius)],)))


def _level_of(roughness):
    """A map's image key: its rung's place in glossy.MAP_RUNGS."""
    return min(range(len(glossy.MAP_RUNGS)), key=lambda k: abs(glossy.MAP_RUNGS[k][1] - roughness))


def write_maps(world, levels):
    """Stores the prefiltered maps [(roughness, lat-long top row first)] as the world's images and
    removes its maps of other levels (a model without specular keeps none)."""
    kept = {_level_of(roughness) for roughness, _ in levels}
    for k in range(len(glossy.MAP_RUNGS)):
        image = level_image(world, k)
        if image is not None and k not in kept:
            bpy.data.images.remove(image)
    for roughness, rgb in levels:
        image = float_image(f"Basis Lighting Specular {roughness:.2f} ({world.name})", world, rgb.shape[1],
                            rgb.shape[0], level=_level_of(roughness))
        write_image(image, rgb)


def _ramp(tree, value, lo, hi, to_lo, to_hi, at):
    """value mapped from [lo, hi] onto [to_lo, to_hi], clamped."""
    ramp = node(tree, "ShaderNodeMapRange", at=at, i0=value, i1=lo, i2=hi, i3=to_lo, i4=to_hi)
    ramp.clamp = True
    return ramp.outputs[0]


def _sh(tree, sums, rough, sh_from, at):
    """sum_l f_l(rough) S_l: each factor by Horner's rule in factor_polynomials' variable."""
    polys = specular.factor_polynomials(len(sums), sh_from)
    x = _ramp(tree, rough, sh_from, 1.0, -1.0, 1.0, at) if sh_from < 1.0 else None
    acc = None
    for l, (band_sum, c) in enumerate(zip(sums, polys)):
        f = float(c[-1])
        for j, cj in enumerate(reversed(c[:-1].tolist())):
            f = node(tree, "ShaderNodeMath", "MULTIPLY_ADD", (at[0] + 160 * (j + 1), at[1] - 120 * l),
                      i0=f, i1=x, i2=cj).outputs[0]
        term = node(tree, "ShaderNodeVectorMath", "MULTIPLY_ADD", (at[0] + 2400, at[1] - 120 * l), i0=band_sum,
                    i1=(f,) * 3 if isinstance(f, float) else f)
        if acc is not None:
            tree.links.new(acc, term.inputs[2])
        acc = term.outputs["Vector"]
    return acc


def _weight(tree, rough, lo, hi, at):
    """The mix's t between rungs lo and hi: in alpha = roughness^2 from the mirror, else in roughness."""
    if lo == 0.0:
        alpha = node(tree, "ShaderNodeMath", "MULTIPLY", at, i0=rough, i1=rough).outputs[0]
        return _ramp(tree, alpha, 0.0, hi * hi, 0.0, 1.0, (at[0] + 150, at[1]))
    return _ramp(tree, rough, lo, hi, 0.0, 1.0, (at[0] + 150, at[1]))


def _maps(tree, world, group, direction, rough, at):
    """The maps at the reflection, mixed: level k + t_k (level k+1 - it) along the rungs, t_k in
    roughness, or in alpha from the mirror."""
    acc, prev = None, None
    for i, roughness in enumerate(group["specular_levels"]):
        color = latlong(tree, level_image(world, _level_of(roughness)), direction, (at[0], at[1] - 300 * i))
        if acc is None:
            acc = color
        else:
            t = _weight(tree, rough, prev, roughness, (at[0] + 150, at[1] - 300 * i))
            step = node(tree, "ShaderNodeVectorMath", "SUBTRACT", (at[0] + 450, at[1] - 300 * i), i0=color, i1=acc)
            acc = node(tree, "ShaderNodeVectorMath", "MULTIPLY_ADD", (at[0] + 600, at[1] - 300 * i),
                        i0=step.outputs["Vector"], i1=t, i2=acc).outputs["Vector"]
        prev = roughness
    return acc


def _math(tree, op, at, *inputs):
    return node(tree, "ShaderNodeMath", op, at, **{f"i{k}": v for k, v in enumerate(inputs)}).outputs[0]


def _g1(tree, x, a2, at):
    """Smith's G1 = 2x / (x + sqrt(a2 + (1 - a2) x^2))."""
    rest = _math(tree, "MULTIPLY", (at[0], at[1]), _math(tree, "SUBTRACT", (at[0] - 150, at[1]), 1.0, a2),
                 _math(tree, "MULTIPLY", (at[0] - 150, at[1] - 150), x, x))
    root = _math(tree, "SQRT", (at[0] + 300, at[1]), _math(tree, "ADD", (at[0] + 150, at[1]), rest, a2))
    return _math(tree, "DIVIDE", (at[0] + 600, at[1]), _math(tree, "MULTIPLY", (at[0] + 450, at[1] + 150), x, 2.0),
                 _math(tree, "ADD", (at[0] + 450, at[1]), x, root))


def _sun(tree, world, sun, normal, geometry, n_v, rough, white, at):
    """The sun as GGX reflects it (specular.sun_reflected) over the environment BRDF of Fresnel 1,
    `white` = A + B, which the materials multiply back by theirs: in the stored frame, so the
    normal and view turn with the world. None where the sun is below the true (face) normal's
    horizon, whatever the shading normal: the surface shadows itself there (Cycles reflects no light
    from behind the face either); none where a bake found the sun hidden."""
    x, y = at
    n = live_rotation(tree, world, normal, y=y)
    v = live_rotation(tree, world, geometry.outputs["Incoming"], y=y - 300)
    face = live_rotation(tree, world, geometry.outputs["True Normal"], y=y + 300)
    lit = _math(tree, "GREATER_THAN", (x + 750, y + 300), node(tree, "ShaderNodeVectorMath", "DOT_PRODUCT",
                (x + 600, y + 300), i0=face, i1=tuple(sun.direction)).outputs["Value"], 0.0)
    half = node(tree, "ShaderNodeVectorMath", "ADD", (x + 300, y - 300), i0=v, i1=tuple(sun.direction))
    half = node(tree, "ShaderNodeVectorMath", "NORMALIZE", (x + 450, y - 300), i0=half.outputs["Vector"])
    n_h = node(tree, "ShaderNodeVectorMath", "DOT_PRODUCT", (x + 600, y - 300), i0=n,
               i1=half.outputs["Vector"]).outputs["Value"]
    n_l = node(tree, "ShaderNodeVectorMath", "DOT_PRODUCT", (x + 600, y), i0=n,
               i1=tuple(sun.direction)).outputs["Value"]
    n_l = _math(tree, "MULTIPLY", (x + 900, y), _math(tree, "MAXIMUM", (x + 750, y), n_l, 0.0), lit)
    n_v = _math(tree, "MAXIMUM", (x + 750, y - 150), n_v, 1e-3)
    a2 = _math(tree, "MULTIPLY_ADD", (x + 300, y - 600), _math(tree, "POWER", (x + 150, y - 600), rough, 4.0), 1.0,
               specular.SUN_WIDEN * sun.radius**2)
    spread = _math(tree, "MULTIPLY_ADD", (x + 900, y - 450), _math(tree, "MULTIPLY", (x + 750, y - 450), n_h, n_h),
                   _math(tree, "SUBTRACT", (x + 750, y - 600), a2, 1.0), 1.0)
    d = _math(tree, "DIVIDE", (x + 1200, y - 450), a2,
              _math(tree, "MULTIPLY", (x + 1050, y - 450), _math(tree, "MULTIPLY", (x + 1050, y - 600), spread, spread),
                    math.pi))
    g = _math(tree, "MULTIPLY", (x + 1800, y), _g1(tree, n_l, a2, (x + 1050, y)),
              _g1(tree, n_v, a2, (x + 1050, y - 150)))
    under = _math(tree, "MULTIPLY", (x + 1800, y - 300), _math(tree, "MULTIPLY", (x + 1650, y - 300), n_v, 4.0), white)
    weight = _math(tree, "DIVIDE", (x + 2100, y), _math(tree, "MULTIPLY", (x + 1950, y), d, g), under)
    weight = _math(tree, "MULTIPLY", (x + 2250, y + 150), weight, sunlit(tree, world, (x + 1350, y + 600)))
    return node(tree, "ShaderNodeVectorMath", "MULTIPLY", (x + 2400, y), i0=weight,
                i1=tuple(float(v) for v in sun.energy)).outputs["Vector"]


def build(tree, world, group, inp, normal, direction, sums=None, at=(0, -1500)):
    """The Specular output's value (None when nothing serves it): `normal` the unit shading
    normal, `direction` the turned reflection, `sums` the SH band sums [S_l] there (None for Haar)."""
    low, sh_from = group["specular_min_roughness"], group.get("specular_sh_from")
    rough = node(tree, "ShaderNodeMath", "MAXIMUM", at, i0=inp.outputs["Roughness"], i1=low)
    rough.use_clamp = True
    geometry = node(tree, "ShaderNodeNewGeometry", at=(at[0], at[1] + 300))
    facing = node(tree, "ShaderNodeVectorMath", "DOT_PRODUCT", (at[0] + 150, at[1] + 300), i0=normal,
                  i1=geometry.outputs["Incoming"])
    a, b, matched = environment_brdf(tree, world, facing.outputs["Value"], rough.outputs[0], (at[0] + 300, at[1] + 300))
    served = rough.outputs[0]
    rough = node(tree, "ShaderNodeMath", "MAXIMUM", (at[0] + 900, at[1] + 300), i0=matched, i1=low).outputs[0]
    value = _sh(tree, sums, rough, sh_from, (at[0] + 200, at[1])) if sums and sh_from is not None else None
    levels, below = group.get("specular_levels"), (1.0, 1.0, 1.0)  # below: the maps' share
    if levels:
        mapped = _maps(tree, world, group, direction, rough, (at[0] + 200, at[1] - 120 * len(sums or ()) - 200))
        if value is None:
            value = mapped
        else:  # maps below sh_from, SH from it on
            below = node(tree, "ShaderNodeMath", "LESS_THAN", (at[0] + 3000, at[1]), i0=rough, i1=sh_from).outputs[0]
            gap = node(tree, "ShaderNodeVectorMath", "SUBTRACT", (at[0] + 3150, at[1]), i0=mapped, i1=value)
            value = node(tree, "ShaderNodeVectorMath", "MULTIPLY_ADD", (at[0] + 3300, at[1]),
                         i0=gap.outputs["Vector"], i1=below, i2=value).outputs["Vector"]
    if value is None:
        return None
    value = node(tree, "ShaderNodeVectorMath", "SCALE", (at[0] + 3450, at[1]), i0=value,
                 i3=inp.outputs["Occlusion"]).outputs["Vector"]
    sun = storage.sun(group) if levels else None
    if sun is not None:  # drawn with the maps, so only below sh_from
        white = _math(tree, "ADD", (at[0] + 900, at[1] + 450), a, b)
        glint = _sun(tree, world, sun, normal, geometry, facing.outputs["Value"], served,
                     white, (at[0] + 200, at[1] - 120 * len(sums or ()) - 2000))
        value = node(tree, "ShaderNodeVectorMath", "MULTIPLY_ADD", (at[0] + 3600, at[1]), i0=glint, i1=below,
                     i2=value).outputs["Vector"]
    return value
