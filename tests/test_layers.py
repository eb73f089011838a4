"""The layout of docs/architecture.md holds: every module of src/rrps (inputs and atomic
writes included, none exempt) imports, at module level or inside a function, only the side
modules before it, its own stage and earlier stages; no modules import each other in a
cycle; docs/imports.md, the graph written by docs/gen_imports.py, is current."""

import ast
import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "rrps"


def _docs_script(name: str):
    """A script of docs/ (gen_imports, gen_walk), loaded as a module."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "docs" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


gi = _docs_script("gen_imports")


def test_no_module_imports_a_later_stage_or_the_package_root():
    assert not gi.upward(gi.graph()), gi.upward(gi.graph())


def test_no_import_cycles():
    assert gi.cycles(gi.graph()) == []


def test_every_module_is_in_a_stage():
    stages = set(gi.SIDE) | set(gi.STAGES) | gi.ROOTS
    assert {gi.stage(m) for m in gi.modules()} <= stages
    assert set(gi.STAGES) | set(gi.SIDE) <= {gi.stage(m) for m in gi.modules()}


def test_the_import_graph_page_is_current():
    assert (ROOT / "docs" / "imports.md").read_text() == gi.page(), "run python docs/gen_imports.py"


def test_the_layer_check_can_fail():
    """The scan sees function-level imports; a reversed order, an import of the package
    root and a cycle are each caught."""
    g = gi.graph()
    assert {"rrps.sim.verify", "rrps.planning", "rrps.sim.control"} <= g["rrps.report.reproduction"]
    assert "rrps.crossing" in g["rrps.sim.control"]
    saved = gi.STAGES[:]
    try:
        gi.STAGES[:] = saved[::-1]
        assert len(gi.upward(g)) > 10
    finally:
        gi.STAGES[:] = saved
    bad = dict(g, **{"rrps.crossing": g["rrps.crossing"] | {"rrps", "rrps.planning"}})
    assert any("package root" in w for w in gi.upward(bad))
    assert gi.cycles(dict(g, **{"rrps.rrps3.kinematics": {"rrps.planning.convex"}}))


def test_the_generic_engine_borrows_nothing_from_the_3rrps():
    """rrps.described.generic and .linkage take everything they share with the 3-(rR)PS
    from core and protocol; only the built-in library's 3-(rR)PS description (a cross-check
    of the hand-written kernels) reads rrps3."""
    g = gi.graph()
    for m in ("rrps.described.generic", "rrps.described.linkage"):
        assert not [d for d in g[m] if d.startswith("rrps.rrps3")], (m, g[m])
    assert any(d.startswith("rrps.rrps3") for d in g["rrps.described.mechanisms"])


def test_the_report_only_formats():
    """The report's pages and writers format typed results (rrps.report.reproduction
    computes them; the records of rrps.rrps3.model and rrps.sim.verify are read) and
    import none of the numeric modules."""
    numeric = (
        "rrps.core",
        "rrps.rrps3.kinematics",
        "rrps.rrps3.dynamics",
        "rrps.rrps3.builtin",
        "rrps.rrps3._fast",
        "rrps.rrps3.symbolic",
        "rrps.described",
        "rrps.crossing",
        "rrps.planning",
        "rrps.sim.control",
    )
    g = gi.graph()
    for m in ("rrps.report", "rrps.report.sections", "rrps.report.sweep"):
        assert not [d for d in g[m] if d.startswith(numeric)], (m, g[m])
    assert {"rrps.rrps3.dynamics", "rrps.planning"} <= g["rrps.report.reproduction"]


def _package(dotted: str) -> str:
    """The package a module belongs to ('rrps.report.run' -> 'rrps.report'; a top-level
    module is its own)."""
    parts = dotted.split(".")
    return ".".join(parts[:2]) if len(parts) > 2 or dotted in _packages() else dotted


def _packages() -> set[str]:
    return {m for m, p in gi.modules().items() if p.name == "__init__.py"}


def _private_uses(path: Path, me: str = "") -> list[str]:
    """``from rrps.m import _x`` and ``alias._x`` where alias is an imported rrps module,
    unless rrps.m is in the same package as the importing module ``me`` (a package's
    private names are shared by its modules, never beyond)."""
    tree = ast.parse(path.read_text())
    aliases, out = {}, []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("rrps"):
            for a in node.names:
                inside = me and _package(node.module) == _package(me)
                if (
                    a.name.startswith("_")
                    and not _is_module(f"{node.module}.{a.name}")
                    and not inside
                ):
                    out.append(f"from {node.module} import {a.name}")
                if _is_module(f"{node.module}.{a.name}"):
                    aliases[a.asname or a.name] = a.name
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("rrps.") and a.asname:
                    aliases[a.asname] = a.name
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id in aliases
            and node.attr.startswith("_")
            and not node.attr.startswith("__")
        ):
            out.append(f"{node.value.id}.{node.attr}")
    return out


def _is_module(dotted: str) -> bool:
    return dotted in gi.modules()


def test_no_module_uses_another_packages_private_names(tmp_path):
    """No private imports across packages (the compiled kernel, the private module
    rrps.rrps3._fast, is imported by name on purpose); the modules of one package share
    its private names."""
    wrong = {
        str(p.relative_to(SRC)): _private_uses(p, gi.module_name(p))
        for p in sorted(SRC.rglob("*.py"))
    }
    wrong = {k: v for k, v in wrong.items() if v}
    assert not wrong, wrong
    probe = tmp_path / "probe.py"  # and the scan does see one
    probe.write_text(
        "from rrps.rrps3 import kinematics as kin\nkin._KERNELS\n"
        "from rrps.singularity import _refine_zero\n"
    )
    assert len(_private_uses(probe)) == 2
    assert len(_private_uses(probe, "rrps.singularity")) == 1  # its own package's: allowed


@pytest.mark.slow
def test_the_mechanism_walks_one_way_and_its_page_is_current():
    """docs/walk.md, the mechanism object's walk through `rrps plan --verify`, is what a
    fresh process records now: it reaches the command line, planning, the simulator
    checks and the report, and no call carries it to a later stage."""
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, str(ROOT / "docs" / "gen_walk.py"), "--print"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "**0 calls carry the object against the order**" in out
    for stage in ("cli", "planning", "sim", "report"):
        assert f"| `{stage}` |" in out, stage
    assert (ROOT / "docs" / "walk.md").read_text() == out, "run python docs/gen_walk.py"


def test_the_walk_check_can_fail():
    """A call that carries the object from planning into the report counts as against
    the order; a call from the report into planning does not."""
    gw = _docs_script("gen_walk")
    assert gw.against([("rrps.planning.planner", "rrps.report.writers", "f")])
    assert not gw.against([("rrps.report.writers", "rrps.planning.planner", "f")])


def _private_conversions(src: str, where: str) -> list[str]:
    """The calls of as_model inside a private function (one whose name, or an enclosing
    one's, starts with a single underscore) of a module's source."""
    found = []

    def visit(node, private: bool) -> None:
        for ch in ast.iter_child_nodes(node):
            if isinstance(ch, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                mine = ch.name.startswith("_") and not ch.name.startswith("__")
                visit(ch, private or mine)
                continue
            if private and isinstance(ch, ast.Call) and getattr(ch.func, "id", "") == "as_model":
                found.append(f"{where}:{ch.lineno}")
            visit(ch, private)

    visit(ast.parse(src), False)
    return found


def test_a_mechanism_is_converted_once_at_the_boundary():
    """as_model (a Mechanism -> its MechanismModel) is called only where a mechanism comes
    in: the public functions and methods, which take either and convert once, and the
    command line's helpers; the planner's, the controllers' and every other private stage
    take the model (records hold it: Plan.mech, Reference.mech, the planner's context)."""
    bad = []
    for f in sorted(SRC.rglob("*.py")):
        rel = f.relative_to(SRC).as_posix()
        if not rel.startswith("cli/"):
            bad += _private_conversions(f.read_text(), rel)
    assert bad == []
    leak = "def _stage(mech):\n    return as_model(mech).stroke\n"  # and the check can fail
    assert _private_conversions(leak, "x.py") == ["x.py:2"]
