"""The public functions of the documented modules carry
numpydoc docstrings that name every parameter (as python-control's docstrings_test.py
checks). DOCUMENTED lists every module (the CLI's commands document themselves in --help,
tested in tests/cli/test_cli.py)."""

import importlib
import inspect
import re

import pytest

#: module -> public functions exempt (internal kernel helpers, documented inline)
DOCUMENTED = {
    "rrps.rrps3.kinematics": {
        "A_kernel",
        "as_batch",
        "batched",
        "bucket",
        "det3",
        "geom_arrays",
        "legs_lists",
        "pad_rows",
        "pose_lists",
        "q_kernel",
        "unit_tangent",
    },
    "rrps.sim.control": set(),
    "rrps.protocol": set(),
    "rrps._doc": set(),
    "rrps.rrps3.builtin": set(),
    "rrps.rrps3.mjcf": set(),
    "rrps.described.generic": set(),
    "rrps.described.mechanisms": set(),
    "rrps.described.linkage": set(),
    "rrps.report.sections": set(),
    "rrps.sweeps.design": set(),
    "rrps.report.sweep": set(),
    "rrps.report.reproduction": {"paper_case"},
    "rrps.core.mechanics": {
        "adjugate_T_dot",
        "cofactor",
        "cross",
        "det3",
        "dot",
        "euler_torque",
        "vee_RtM",
        "work",
    },
    "rrps.rrps3.dynamics": {"config_vector"},
    "rrps.core.jets": {"second_order"},
    "rrps.core.batching": set(),
    "rrps.core.mujoco": set(),
    "rrps.core.lazy": set(),
    "rrps.defaults": set(),
    "rrps.runtime": set(),
    "rrps.sweeps.cluster": set(),
    "rrps.singularity": set(),
    "rrps.crossing": set(),
    "rrps.sim.verify": set(),
    "rrps.planning.knots": set(),
    "rrps.trajectory": set(),
    "rrps.rrps3.model": set(),
    "rrps.tables": set(),
    "rrps.errors": set(),
    "rrps.atomic": set(),
    "rrps.inputs": set(),
    **{f"rrps.{pkg}": set() for pkg in ("core", "described", "rrps3", "sim", "sweeps")},
    "rrps.plotting": set(),
    **{f"rrps.report{m}": set() for m in ("", ".run", ".writers", ".rows", ".html")},
    "rrps.report.cache": set(),
    "rrps.paper": set(),
    "rrps.rrps3.symbolic": set(),
    "rrps.rrps3._fast": set(),
    **{
        f"rrps.cli{m}": set()
        for m in ("", ".app", ".geometry", ".dynamics", ".planning", ".studies")
    },
    **{
        f"rrps.planning{m}": set()
        for m in (
            "",
            ".conditions",
            ".families",
            ".finish",
            ".knots",
            ".planner",
            ".problem",
            ".result",
            ".settings",
            ".solve",
            ".convex",
            ".timelaw",
            ".jetrows",
        )
    },
}


def _problems(fn) -> list[str]:
    doc = inspect.getdoc(fn) or ""
    names = [p for p in inspect.signature(fn).parameters if p not in ("self", "args", "kwargs")]
    names = [
        p
        for p in names
        if inspect.signature(fn).parameters[p].kind is not inspect.Parameter.VAR_KEYWORD
        or f"**{p}" not in doc
    ]
    out = [] if "Parameters\n----------" in doc or not names else ["no Parameters section"]
    if "Returns\n-------" not in doc:
        out.append("no Returns section")
    section = doc.split("Parameters\n----------")[-1].split("\n\n")[0:20]
    text = "\n".join(section)
    out += [
        f"parameter {p} undocumented"
        for p in names
        if not re.search(rf"^{re.escape(p)}\b|, {re.escape(p)}\b", text, re.M)
    ]
    return out


@pytest.mark.parametrize("module", sorted(DOCUMENTED))
def test_public_functions_document_their_parameters(module):
    mod = importlib.import_module(module)
    bad = {}
    for name in mod.__all__:
        fn = getattr(mod, name)
        if inspect.isfunction(fn) and name not in DOCUMENTED[module]:
            if problems := _problems(fn):
                bad[name] = problems
    assert not bad, bad


def test_the_docstring_check_can_fail():
    def f(a, b):
        """Parameters
        ----------
        a : int

        Returns
        -------
        int
        """

    assert _problems(f) == ["parameter b undocumented"]


def test_every_module_is_checked():
    import pkgutil

    import rrps

    mods = {
        m.name
        for m in pkgutil.walk_packages(rrps.__path__, "rrps.")
        if not m.name.endswith("__main__")
    }
    assert mods == set(DOCUMENTED), mods ^ set(DOCUMENTED)
