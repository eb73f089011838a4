"""Closed-form Jacobians along a one-DOF path (SymPy), for holding against the paper.

:func:`jacobians_along_path` rebuilds the spec's kinematics symbolically (the same
conventions as :mod:`rrps.rrps3.kinematics`, no shared code, so it doubles as an independent
check) and returns A = dg/dx and B = dg/dq as functions of the varying coordinate, the
others fixed, in the paper's multiple-angle form (s_theta, c_theta, s_2theta, c_2theta).
The paper prints A with g scaled (by 128 in Eq. 23, 64 in Eq. 34); ``scale`` does the same.
"""

from __future__ import annotations

import ast
import math
from dataclasses import dataclass, replace

import sympy as sp
from sympy.simplify.fu import TR8

from rrps._doc import shared
from rrps.rrps3.model import BETA_ORTHOGONAL, ChartKind, InputError, Mechanism

__all__ = [
    "SymbolicJacobians",
    "describe_fixed",
    "exact",
    "jacobians_along_path",
    "parse_expression",
]


#: the safe grammar's limits: characters, nesting depth, |integer exponent|, and the
#: magnitude of every intermediate value (1e-100 .. 1e100, or 0)
EXPR_MAX_CHARS = 200
EXPR_MAX_DEPTH = 20
EXPR_MAX_POWER = 8
EXPR_MAX_LOG10 = 100
_BINOPS = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
}


def _expr_error(text: str, field: str = "value") -> InputError:
    return InputError(
        f"{field} = {text!r} is out of range: a number or an expression of "
        "numbers, + - * /, ** with an integer exponent up to "
        f"{EXPR_MAX_POWER}, sqrt( ) and pi (e.g. 3*sqrt(13)/32), at most "
        f"{EXPR_MAX_CHARS} characters, values within 1e-100 to 1e100"
    )


def _bounded(v, text: str, field: str):
    """v if its magnitude is within the grammar's limits, else the input error."""
    f = abs(complex(sp.N(v, 20)))
    if f != 0 and not (10.0**-EXPR_MAX_LOG10 <= f <= 10.0**EXPR_MAX_LOG10):
        raise _expr_error(text, field)
    return v


def _node(n, text: str, depth: int, field: str):
    """The SymPy value of one node of the safe grammar (nothing is evaluated as code)."""
    if depth > EXPR_MAX_DEPTH:
        raise _expr_error(text, field)

    def sub(m):
        return _node(m, text, depth + 1, field)

    if isinstance(n, ast.Constant) and type(n.value) in (int, float):
        assert isinstance(n.value, (int, float))
        if not math.isfinite(n.value):
            raise _expr_error(text, field)
        v = sp.Integer(n.value) if type(n.value) is int else sp.Rational(repr(n.value))
    elif isinstance(n, ast.Name) and n.id == "pi":
        v = sp.pi
    elif isinstance(n, ast.UnaryOp) and isinstance(n.op, (ast.USub, ast.UAdd)):
        v = -sub(n.operand) if isinstance(n.op, ast.USub) else sub(n.operand)
    elif isinstance(n, ast.BinOp) and type(n.op) in _BINOPS:
        a, b = sub(n.left), sub(n.right)
        if isinstance(n.op, ast.Div) and b == 0:
            raise _expr_error(text, field)
        v = _BINOPS[type(n.op)](a, b)
    elif isinstance(n, ast.BinOp) and isinstance(n.op, ast.Pow):
        neg = isinstance(n.right, ast.UnaryOp) and isinstance(n.right.op, ast.USub)
        e = n.right.operand if isinstance(n.right, ast.UnaryOp) else n.right
        if not (
            isinstance(e, ast.Constant) and type(e.value) is int and abs(e.value) <= EXPR_MAX_POWER
        ):
            raise _expr_error(text, field)
        base = sub(n.left)
        fb = abs(complex(sp.N(base, 20)))
        if fb == 0 and neg or fb and abs(e.value * math.log10(fb)) > EXPR_MAX_LOG10:
            raise _expr_error(text, field)
        v = base ** (-e.value if neg else e.value)
    elif (
        isinstance(n, ast.Call)
        and isinstance(n.func, ast.Name)
        and n.func.id == "sqrt"
        and len(n.args) == 1
        and not n.keywords
    ):
        a = sub(n.args[0])
        if a.is_negative:
            raise _expr_error(text, field)
        v = sp.sqrt(a)
    else:
        raise _expr_error(text, field)
    return _bounded(v, text, field)


def parse_expression(text: str, field: str = "value"):
    """An exact SymPy number from text, by a safe grammar.

    Parameters
    ----------
    text : str
        Numbers (decimals taken exactly as written), + - * /, ** with an integer
        exponent of at most EXPR_MAX_POWER, sqrt( ), pi and parentheses; at most
        EXPR_MAX_CHARS characters and EXPR_MAX_DEPTH levels.
    field : str
        The input's name in errors.

    Returns
    -------
    sympy.Expr

    Raises
    ------
    rrps.errors.BadValue
        Anything outside the grammar, or an intermediate value outside 1e-100 .. 1e100.

    Notes
    -----
    Nothing is evaluated as code: Python's ``ast`` is only parsed, never run.
    """
    if not isinstance(text, str) or not text.strip() or len(text) > EXPR_MAX_CHARS:
        raise _expr_error(str(text)[:40], field)
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except (SyntaxError, ValueError, RecursionError, MemoryError):
        raise _expr_error(text, field) from None
    return _node(tree.body, text, 0, field)


def exact(value, field: str = "value"):
    """A SymPy number for a value.

    Parameters
    ----------
    value : str or float
        A string is parsed exactly by :func:`parse_expression` ('3*sqrt(13)/32',
        'pi/3'); a float is the exact rational of its shortest decimal form
        (0.33799 -> 33799/100000). No guessing of surds.
    field : str
        The input's name in errors.

    Returns
    -------
    sympy.Expr
    """
    if isinstance(value, sp.Basic):
        return value
    if isinstance(value, str):
        return parse_expression(value, field)
    v = float(value)
    return sp.nsimplify(repr(v), rational=True)


def describe_fixed(fixed: dict) -> str:
    """The exact values a symbolic result used, as text.

    Parameters
    ----------
    fixed : dict
        Coordinate name -> SymPy value.

    Returns
    -------
    str
        e.g. 'phi = 0, z = 3*sqrt(13)/32 (= 0.338021)'.
    """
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
    e = sp.collect(
        sp.radsimp(e), [sp.sin(2 * s), sp.cos(2 * s), sp.sin(s), sp.cos(s)], evaluate=True
    )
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
    rows: str = "legs 1, 2, 3"

    def in_order(self, rows, cols, label: str) -> SymbolicJacobians:
        """The same matrices with rows (legs) and A's columns permuted.

        Parameters
        ----------
        rows, cols : sequence of int
            New row i is old row rows[i] (B's rows and columns both), new column j of A is
            old column cols[j].
        label : str
            What the rows are, for :meth:`to_text`.

        Returns
        -------
        SymbolicJacobians
        """
        rows, cols = list(rows), list(cols)
        return replace(self, A=self.A.extract(rows, cols), B=self.B.extract(rows, rows), rows=label)

    def to_text(self, latex: bool = False) -> str:
        lines = []
        if latex:
            lines.append(r"\mathbf{A} = " + sp.latex(self.A))
            lines.append(r"\mathbf{B} = " + sp.latex(self.B))
        else:
            lines.append(f"A (g scaled by {self.scale}; rows: {self.rows}):")
            for i in range(3):
                for j in range(3):
                    lines.append(f"  A[{i + 1},{j + 1}] = {sp.sstr(self.A[i, j])}")
            lines.append(f"B = {sp.sstr(self.B)}")
        return "\n".join(lines)


@shared
def jacobians_along_path(
    mech: Mechanism, vary: int, fixed: dict[int, object], scale=1
) -> SymbolicJacobians:
    """A = dg/dx and B = dg/dq in closed form along a one-coordinate path.

    @@mech
    vary : int
        The free coordinate.
    fixed : dict of int to object
        Coordinate index -> value (SI units, rad; strings allowed, see :func:`exact`).
    scale : object
        A factor applied to g (the paper's 128 or 64).

    Returns
    -------
    SymbolicJacobians
        Entries in terms of the varying coordinate's symbol.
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
    if cfg.chart_kind is ChartKind.TILT:
        phi, theta, z = X
        k = sp.Matrix([sp.cos(phi), sp.sin(phi), 0])
        K = sp.Matrix([[0, 0, k[1]], [0, 0, -k[0]], [-k[1], k[0], 0]])
        R = sp.cos(theta) * sp.eye(3) + sp.sin(theta) * K + (1 - sp.cos(theta)) * k * k.T
        p = sp.Matrix(
            [
                -(b * half) * (sp.cos(theta) - 1) * sp.cos(2 * phi),
                (b * half) * (sp.cos(theta) - 1) * sp.sin(2 * phi),
                z,
            ]
        )
    else:
        be = _angle(cfg.beta)
        al = [_angle(a) for a in cfg.leg_alphas]
        t = [
            sp.cos(al[i]) * (sp.sin(be) * er[i] + sp.cos(be) * ez) + sp.sin(al[i]) * et[i]
            for i in range(3)
        ]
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
    subs = {X[j]: exact(v, f"fix {X[j]}") for j, v in fixed.items() if j != vary}
    s = X[vary]
    A = sp.zeros(3, 3)
    sc = exact(scale, "scale")
    for i in range(3):
        for j in range(3):
            A[i, j] = _multiple_angle(sc * sp.diff(h[i], X[j]).subs(subs), s)
    q = sp.symbols("q1 q2 q3", positive=True)
    B = -2 * sc * sp.diag(*q)
    return SymbolicJacobians(s, A, B, sc, {str(k): v for k, v in subs.items()})
