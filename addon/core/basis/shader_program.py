"""The SH irradiance shader as a small straight-line program that the node group is built from.

E(n) = sum over live coefficients of k_i * L_i * B_i(n), where B_i = R_l^m(z) * C_m(x, y) (or S_m)
with C_m + i S_m = (x + i y)^m and R_l^m a rescaled Legendre polynomial in z:
R_m = 1, R_(m+1) = z, R_l = z R_(l-1) - beta_l R_(l-2). The rescaling is folded into k_i, so each
recurrence step is two nodes. Odd bands above 1 have A_l = 0 and are left out entirely, and the
recurrence stops at the highest live band: a model gets exactly the nodes it needs. With other
per-band weights (ones, for the specular output's band sums) every band of nonzero weight lives.
"""
from dataclasses import dataclass, field
import math

import numpy as np

from . import irradiance, sh

__all__ = ["Program", "live_degrees", "build", "run"]


@dataclass
class Program:
    """ops: (name, op, a, b, c) with a, b, c earlier names or float constants.

    op is 'MULTIPLY' (a*b) or 'MULTIPLY_ADD' (a*b + c), the Math node's operations. terms are
    (coefficient index, basis name, k): E += k * L_index * value(basis).
    """
    ops: list = field(default_factory=list)
    terms: list = field(default_factory=list)


def live_degrees(bands, weights=None):
    """(l, m) pairs of nonzero per-band weight; by default Lambert's A_l, nonzero for l <= 1 or
    l even: those that reach diffuse irradiance."""
    l, m = sh.degrees(bands)
    keep = np.asarray(irradiance.lambert(bands) if weights is None else weights)[l] != 0
    return l[keep], m[keep]


def build(bands, weights=None):
    """The program of E = sum_l w_l sum_m L_lm Y_lm, w_l = weights (default Lambert's A_l)."""
    l_live, m_live = live_degrees(bands, weights)
    top = int(l_live.max())
    a = irradiance.lambert(top + 1) if weights is None else np.asarray(weights, np.float64)
    prog = Program()

    def emit(name, op, *args):
        prog.ops.append((name, op) + args)
        return name

    neg_y = emit("-y", "MULTIPLY", "y", -1.0, None) if top >= 2 else None
    cos_m, sin_m = {0: None}, {0: None}  # None stands for the constant 1 / 0
    for m in range(1, top + 1):
        if m == 1:
            cos_m[1], sin_m[1] = "x", "y"
            continue
        c, s = cos_m[m - 1], sin_m[m - 1]
        cos_m[m] = emit(f"C{m}", "MULTIPLY_ADD", "x", c, emit(f"-yS{m-1}", "MULTIPLY", neg_y, s, None))
        sin_m[m] = emit(f"S{m}", "MULTIPLY_ADD", "x", s, emit(f"yC{m-1}", "MULTIPLY", "y", c, None))

    live = set(zip(l_live.tolist(), m_live.tolist()))
    for m in range(top + 1):
        g = 1.0 / math.sqrt(4.0 * math.pi)  # Q_m^m = Pbar_m^m / sin^m, built up to this m
        for k in range(1, m + 1):
            g *= math.sqrt((2 * k + 1) / (2.0 * k))
        r = {m: None}  # R_m = 1
        g_l = {m: g}
        for l in range(m, top + 1):
            if l == m + 1:
                r[l], g_l[l] = "z", g * math.sqrt(2 * m + 3)
            elif l > m + 1:
                a_lm = math.sqrt((4.0 * l * l - 1.0) / (l * l - m * m))
                b_lm = math.sqrt(((l - 1.0) ** 2 - m * m) / (4.0 * (l - 1.0) ** 2 - 1.0))
                g_l[l] = a_lm * g_l[l - 1]
                beta = b_lm * g_l[l - 2] / g_l[l - 1]
                t = emit(f"t{l},{m}", "MULTIPLY", r[l - 2], -beta, None) if r[l - 2] else -beta
                r[l] = emit(f"R{l},{m}", "MULTIPLY_ADD", "z", r[l - 1], t)
            for sign, trig in ((1, cos_m[m]), (-1, sin_m[m])):
                if (l, sign * m) not in live or (sign < 0 and m == 0):
                    continue
                basis = _product(emit, f"B{l},{sign * m}", r[l], trig)
                k = a[l] * g_l[l] * (sh.SQRT2 if m else 1.0)
                prog.terms.append((sh.index(l, sign * m), basis, k))
    return prog


def _product(emit, name, p, q):
    """Name of p * q where None means 1."""
    if p is None or q is None:
        return q if p is None else p
    return emit(name, "MULTIPLY", p, q, None)


def run(prog, coeffs, normals):
    """Evaluates the program in numpy: what the node group computes, for the tests."""
    n = np.asarray(normals, dtype=np.float64)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    env = {"x": n[:, 0], "y": n[:, 1], "z": n[:, 2]}
    val = lambda v: env[v] if isinstance(v, str) else v
    for name, op, a, b, c in prog.ops:
        env[name] = val(a) * val(b) + (val(c) if op == "MULTIPLY_ADD" else 0.0)
    out = np.zeros((len(n), 3))
    for i, basis, k in prog.terms:
        value = np.ones(len(n)) if basis is None else val(basis)
        out += k * np.asarray(coeffs)[i] * value[:, None]
    return out
