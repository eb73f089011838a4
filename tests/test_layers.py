"""The README's architecture holds: each stage of src/rrps imports (at module level or
inside a function) only itself, earlier stages and the side modules."""

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "rrps"
STAGES = ["model", "kinematics", "symbolic", "singularity", "dynamics", "trajectory",
          "crossing", "planning", "control", "verify", "paper", "plotting", "report", "cli"]
SIDE = {"config", "errors", "io", "tables", "cluster", "_fast", "__init__", "__main__"}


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
    assert {"verify", "planning", "control"} <= _imports(SRC / "report.py")
    assert "crossing" in _imports(SRC / "control.py")
    assert len(_violations(STAGES[::-1])) > 10
