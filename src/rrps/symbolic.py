"""Closed-form Jacobians along a one-DOF path (SymPy), for holding against the paper.

:func:`jacobians_along_path` rebuilds the spec's kinematics symbolically (the same
conventions as :mod:`rrps.kinematics`, no shared code, so it doubles as an independent
check) and returns A = dg/dx and B = dg/dq as functions of the varying coordinate, the
others fixed, in the paper's multiple-angle form (s_theta, c_theta, s_2theta, c_2theta).
The paper prints A with g scaled (by 128 in Eq. 23, 64 in Eq. 34); ``scale`` does the same.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import sympy as sp
from sympy.simplify.fu import TR8

from rrps.model import BETA_ORTHOGONAL, InputError, Mechanism

__all__ = ["SymbolicJacobians", "describe_fixed", "exact", "jacobians_along_path"]



def exact(value):
    """A SymPy number for ``value``: a string is parsed exactly ('3*sqrt(13)/32',
    'pi/3'); a float is the exact rational of its shortest decimal form (0.33799 ->
    33799/100000). No guessing of surds: write them out to get the paper's closed forms."""
    if isinstance(value, sp.Basic):
        return value
    if isinstance(value, str):
        try:
            out = sp.sympify(value, rational=True)
        except (sp.SympifyError, SyntaxError, TypeError) as exc:
            raise InputError(f"fixed value = {value!r} is out of range: a number or an "
                             "expression such as 3*sqrt(13)/32") from exc
        if not out.is_real or not out.is_number:
            raise InputError(f"fixed value = {value!r} is out of range: a real number")
        return out
    v = float(value)
    return sp.nsimplify(repr(v), rational=True)


def describe_fixed(fixed: dict) -> str:
    """'phi = 0, z = 3*sqrt(13)/32 (= 0.338021)': the exact values a symbolic result used."""
    parts = []
    for k, v in fixed.items():
        parts.append(f"{k} = {sp.sstr(v)}" + ("" if v.is_Rational else f" (= {float(v):.6g})"))
    return ", ".join(parts)


def _angle(rad: float):
    """An exact angle: atan(sqrt 2) for the orthogonal beta, else pi * degrees / 180."""
    if abs(rad - BETA_ORTHOGONAL) < 1e-9:
        return sp.atan(sp.sqrt(2))
    return sp.pi * sp.nsimplify(repr(round(math.degrees(rad), 10)), rational=True) / 180


def _rz(a):
    return sp.Matrix([[sp.cos(a), -sp.sin(a), 0], [sp.sin(a), sp.cos(a), 0], [0, 0, 1]])


def _rx(a):
    return sp.Matrix([[1, 0, 0], [0, sp.cos(a), -sp.sin(a)], [0, sp.sin(a), sp.cos(a)]])


def _multiple_angle(expr, s):
    """Rewrite in sin/cos of s and 2s (the paper's form) and simplify the radicals."""
    e = sp.expand(sp.expand_trig(sp.expand(expr)))
    e = sp.expand(TR8(e))
    e = sp.collect(sp.radsimp(e), [sp.sin(2 * s), sp.cos(2 * s), sp.sin(s), sp.cos(s)],
                   evaluate=True)
    return e


@dataclass(frozen=True)
class SymbolicJacobians:
    """A (3x3) and B (3x3) as SymPy matrices in the symbol ``var`` (rows: our legs 1-3;
    columns: x's coordinates in order), scaled by ``scale``."""

    var: sp.Symbol
    A: sp.Matrix
    B: sp.Matrix
    scale: sp.Expr
    fixed: dict

    def to_text(self, latex: bool = False) -> str:
        lines = []
        if latex:
            lines.append(r"\mathbf{A} = " + sp.latex(self.A))
            lines.append(r"\mathbf{B} = " + sp.latex(self.B))
        else:
            lines.append(f"A (g scaled by {self.scale}; rows: legs 1, 2, 3):")
            for i in range(3):
                for j in range(3):
                    lines.append(f"  A[{i + 1},{j + 1}] = {sp.sstr(self.A[i, j])}")
            lines.append(f"B = {sp.sstr(self.B)}")
        return "\n".join(lines)


def jacobians_along_path(mech: Mechanism, vary: int, fixed: dict[int, object],
                         scale=1) -> SymbolicJacobians:
    """A = dg/dx and B = dg/dq along x_vary free, the other coordinates fixed.

    ``fixed`` maps coordinate index -> value (SI units, rad; strings allowed, see
    :func:`exact`). Returns entries in terms of the varying coordinate's symbol.
    """
    cfg = mech.config
    names = cfg.coordinate_names
    X = sp.symbols(" ".join(names), real=True)
    a = exact(mech.params.a)
    b = exact(mech.params.b)
    half = sp.Rational(1, 2)
    gam = [0, 2 * sp.pi / 3, 4 * sp.pi / 3]
    er = [sp.Matrix([sp.cos(g), sp.sin(g), 0]) for g in gam]
    et = [sp.Matrix([-sp.sin(g), sp.cos(g), 0]) for g in gam]
    ez = sp.Matrix([0, 0, 1])
    Ai = [a * e for e in er]
    bi = [b * e for e in er]
    if cfg.chart_kind == "tilt":
        phi, theta, z = X
        k = sp.Matrix([sp.cos(phi), sp.sin(phi), 0])
        K = sp.Matrix([[0, 0, k[1]], [0, 0, -k[0]], [-k[1], k[0], 0]])
        R = sp.cos(theta) * sp.eye(3) + sp.sin(theta) * K + (1 - sp.cos(theta)) * k * k.T
        p = sp.Matrix([-(b * half) * (sp.cos(theta) - 1) * sp.cos(2 * phi),
                       (b * half) * (sp.cos(theta) - 1) * sp.sin(2 * phi), z])
    else:
        al, be = _angle(cfg.alpha), _angle(cfg.beta)
        t = [sp.cos(al) * (sp.sin(be) * er[i] + sp.cos(be) * ez) + sp.sin(al) * et[i]
             for i in range(3)]
        t = [sp.simplify(v) for v in t]
        if cfg.chart == "paper":
            F = sp.Matrix.hstack(t[1], t[2], t[0])
        else:
            F = sp.eye(3)
        R = F * _rz(X[0]) * _rx(X[1]) * _rz(X[2]) * F.T
        T = sp.Matrix.vstack(*[v.T for v in t])
        rhs = sp.Matrix([(t[i].T * (Ai[i] - R * bi[i]))[0] for i in range(3)])
        p = sp.simplify(T.inv()) * rhs
    h = [((p + R * bi[i] - Ai[i]).T * (p + R * bi[i] - Ai[i]))[0] for i in range(3)]
    subs = {X[j]: exact(v) for j, v in fixed.items() if j != vary}
    s = X[vary]
    A = sp.zeros(3, 3)
    sc = sp.sympify(scale)
    for i in range(3):
        for j in range(3):
            A[i, j] = _multiple_angle(sc * sp.diff(h[i], X[j]).subs(subs), s)
    q = sp.symbols("q1 q2 q3", positive=True)
    B = -2 * sc * sp.diag(*q)
    return SymbolicJacobians(s, A, B, sc, {str(k): v for k, v in subs.items()})
