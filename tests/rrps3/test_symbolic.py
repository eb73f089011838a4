"""SymPy closed forms: an independent derivation held against the numeric kernels and the
paper's printed entries."""

import math

import numpy as np
import pytest
import sympy as sp

from rrps.rrps3 import kinematics as kin
from rrps.rrps3.model import Configuration, InputError, Mechanism
from rrps.rrps3.symbolic import exact, jacobians_along_path


@pytest.mark.parametrize(
    "cfg,fixed",
    [
        (Configuration.named("III"), {0: 0, 2: "3*sqrt(13)/32"}),
        (Configuration.named("I", chart="paper"), {0: 0, 2: 0}),
        (
            Configuration.named("II", alpha=math.radians(30), beta=math.radians(30)),
            {0: 0.2, 2: -0.1},
        ),
        (Configuration.per_leg((0.0, math.pi / 2, math.pi / 2)), {0: 0.5, 2: -0.5}),
    ],
)
def test_symbolic_matches_numeric(cfg, fixed):
    mech = Mechanism(config=cfg)
    J = jacobians_along_path(mech, 1, fixed)
    f = sp.lambdify(J.var, J.A, "numpy")
    for th in (-1.1, 0.3, 0.9):
        x = np.array([float(exact(fixed[0])), th, float(exact(fixed[2]))])
        assert np.allclose(np.array(f(th), dtype=float), kin.jacobian_A(mech, x), atol=1e-13)


def test_symbolic_reproduces_eq34_first_row_exactly():
    # Eq. 34, first printed row = our leg 2, g scaled by 64
    J = jacobians_along_path(
        Mechanism(config=Configuration.named("III")), 1, {0: 0, 2: "3*sqrt(13)/32"}, scale=64
    )
    t = J.var
    s3, s13, s39 = sp.sqrt(3), sp.sqrt(13), sp.sqrt(39)
    row = [
        sp.Rational(3, 4) * s13 * sp.sin(t)
        + sp.Rational(3, 4) * s3 * sp.cos(2 * t)
        - 6 * s3 * sp.cos(t)
        + sp.Rational(21, 4) * s3,
        sp.Rational(3, 4) * s39 * sp.cos(t) - sp.sin(2 * t) / 4 + 4 * sp.sin(t),
        8 * s3 * sp.sin(t) + 12 * s13,
    ]
    for j in range(3):
        assert sp.simplify(sp.expand_trig(J.A[1, j] - row[j])) == 0
    assert J.B == sp.diag(*[-128 * q for q in sp.symbols("q1 q2 q3", positive=True)])


def test_exact_values():
    assert exact("3*sqrt(13)/32") == 3 * sp.sqrt(13) / 32
    assert exact(0.25) == sp.Rational(1, 4)
    assert exact(0.33799) == sp.Rational(33799, 100000)
    with pytest.raises(InputError):
        exact("sqrt(")


def test_expressions_are_parsed_never_evaluated(tmp_path, monkeypatch, capsys):
    """--fix and --scale go through a safe grammar: the code-execution example
    is refused with exit 2 and runs nothing (the marker file it would write never
    appears); an exponent tower is refused at once instead of hanging."""
    from rrps.cli import run

    monkeypatch.chdir(tmp_path)
    marker = tmp_path / "MARKER"
    code = run(
        [
            "jacobian",
            "--vary",
            "theta",
            "--symbolic",
            "--fix",
            f"phi=__import__('os').system('touch {marker}') or 0",
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and not marker.exists()
    assert "fix phi" in err and err.count("\n") == 1
    assert (
        run(
            [
                "jacobian",
                "--vary",
                "theta",
                "--fix",
                "phi=0,psi=0",
                "--symbolic",
                "--scale",
                "10**10**10",
            ]
        )
        == 2
    )
    assert "scale" in capsys.readouterr().err


def test_safe_grammar_values():
    """What the grammar accepts, exactly, and what it refuses."""
    import sympy as sp

    from rrps.rrps3.model import InputError
    from rrps.rrps3.symbolic import parse_expression

    assert parse_expression("3*sqrt(13)/32") == 3 * sp.sqrt(13) / 32
    assert parse_expression("0.33799") == sp.Rational(33799, 100000)
    assert parse_expression("-pi/3 + 2**-2") == -sp.pi / 3 + sp.Rational(1, 4)
    for bad in (
        "x",
        "{1: 2}",
        "1/0",
        "sqrt(-1)",
        "2**0.5",
        "2**100",
        "((9**8)**8)**8",
        "1e308*10",
        "nan",
        "",
        "1" * 300,
        "abs(-1)",
        "(lambda: 1)()",
    ):
        with pytest.raises(InputError, match="out of range"):
            parse_expression(bad)
