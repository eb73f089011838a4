"""The architecture of docs/architecture.md holds: each stage of src/rrps imports (at module
level or
inside a function) only itself, earlier stages and the side modules."""

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "rrps"
STAGES = ["model", "mechanics", "kinematics", "symbolic", "singularity", "dynamics", "mjcf",
          "builtin", "generic", "mechanisms", "trajectory", "crossing", "planning", "control",
          "verify", "design", "paper", "reproduction", "plotting", "sections", "report",
          "design_report", "cli"]
SIDE = {"config", "errors", "io", "tables", "cluster", "_fast", "_doc", "protocol", "__init__",
        "__main__"}


def _stage(name: str) -> str:
    return name.split(".")[0]


def _imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("rrps"):
            mod = node.module.split(".")
            if len(mod) > 1:
                out.add(mod[1])
            else:  # from rrps import kinematics as kin
                out.update(a.name for a in node.names)
        elif isinstance(node, ast.Import):
            out.update(a.name.split(".")[1] for a in node.names
                       if a.name.startswith("rrps.") and "." in a.name)
    return out


def _violations(stages):
    wrong = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).with_suffix("")
        me = _stage(".".join(rel.parts))
        if me in SIDE:
            continue
        for dep in _imports(path):
            if dep in SIDE or dep == me:
                continue
            if dep in stages and me in stages and stages.index(dep) > stages.index(me):
                wrong.append(f"{rel}: imports {dep}, a later stage")
    return wrong


def test_every_stage_imports_only_earlier_stages():
    assert not _violations(STAGES), _violations(STAGES)


def test_the_layer_check_can_fail():
    """The import scan sees function-level imports, and a wrong order is caught."""
    assert {"verify", "planning", "control"} <= _imports(SRC / "reproduction.py")
    assert "crossing" in _imports(SRC / "control.py")
    assert len(_violations(STAGES[::-1])) > 10


def test_the_report_only_formats():
    """The report formats typed results (rrps.reproduction, the maps of
    rrps.singularity.path_maps, rrps.verify.check_motion) and computes nothing itself: it
    imports none of the numeric stages."""
    numeric = {"kinematics", "mechanics", "dynamics", "builtin", "crossing", "planning",
               "control", "_fast", "symbolic"}
    assert not _imports(SRC / "report.py") & numeric, _imports(SRC / "report.py") & numeric
    assert {"dynamics", "planning"} <= _imports(SRC / "reproduction.py")  # the check can fail


def _private_uses(path: Path) -> list[str]:
    """``from rrps.m import _x`` and ``alias._x`` where alias is an imported rrps module."""
    tree = ast.parse(path.read_text())
    aliases, out = {}, []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("rrps"):
            for a in node.names:
                if a.name.startswith("_"):
                    out.append(f"from {node.module} import {a.name}")
                if node.module == "rrps":
                    aliases[a.asname or a.name] = a.name
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("rrps.") and a.asname:
                    aliases[a.asname] = a.name
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in aliases and node.attr.startswith("_")
                and not node.attr.startswith("__")):
            out.append(f"{node.value.id}.{node.attr}")
    return out


def test_no_module_uses_another_modules_private_names(tmp_path):
    """No private imports across modules (the compiled kernel, the
    private module _fast, is imported by name on purpose)."""
    wrong = {str(p.relative_to(SRC)): _private_uses(p) for p in sorted(SRC.rglob("*.py"))}
    wrong = {k: v for k, v in wrong.items() if v}
    assert not wrong, wrong
    probe = tmp_path / "probe.py"  # and the scan does see one
    probe.write_text("from rrps import kinematics as kin\nkin._KERNELS\n"
                     "from rrps.singularity import _refine_zero\n")
    assert len(_private_uses(probe)) == 2
