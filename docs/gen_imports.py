"""The import graph of src/rrps, package by package (``python docs/gen_imports.py``):
writes docs/imports.md, which tests/test_layers.py checks is current.

Each module's imports are read from its source (module level and inside functions, by
``ast``); a module's stage is its package under rrps (``rrps.rrps3.kinematics`` ->
``rrps3``) or, for a top-level module, its name. The page lists each stage's imports of
other stages in the pipeline's order and the cycles among modules (none).
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "rrps"
OUT = ROOT / "docs" / "imports.md"

#: the side modules, in order: each imports only the ones before it
SIDE = ["errors", "_doc", "atomic", "defaults", "runtime", "tables", "protocol"]
#: the pipeline's stages, in order: each imports only side modules, itself and earlier ones
STAGES = [
    "core",
    "rrps3",
    "described",
    "singularity",
    "trajectory",
    "crossing",
    "planning",
    "sim",
    "sweeps",
    "paper",
    "inputs",
    "plotting",
    "report",
    "cli",
]
#: the package's root (its public names) and entry point import from anywhere
ROOTS = {"__init__", "__main__"}


def module_name(path: Path) -> str:
    """'rrps.rrps3.kinematics' for src/rrps/rrps3/kinematics.py, 'rrps.report' for
    src/rrps/report/__init__.py."""
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    if parts[-1] == "__init__" and len(parts) > 1:
        parts = parts[:-1]
    return ".".join(parts)


def stage(module: str) -> str:
    """The stage of a module ('rrps.rrps3.kinematics' -> 'rrps3'; 'rrps' -> '__init__')."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def imports(path: Path) -> set[str]:
    """The rrps modules a file imports (``from rrps.x import y`` gives rrps.x.y where that
    is a module, else rrps.x)."""
    known = modules()
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "rrps":
            for a in node.names:
                sub = f"{node.module}.{a.name}"
                out.add(sub if sub in known else node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.split(".")[0] == "rrps")
    return out


_MODULES: dict = {}


def modules() -> dict[str, Path]:
    """Every module of src/rrps: {dotted name: path}."""
    if not _MODULES:
        _MODULES.update({module_name(p): p for p in sorted(SRC.rglob("*.py"))})
    return _MODULES


def graph() -> dict[str, set[str]]:
    """{module: the rrps modules it imports, itself left out}."""
    return {m: imports(p) - {m} for m, p in modules().items()}


def upward(g: dict[str, set[str]]) -> list[str]:
    """Imports against the order: a side module importing a later side module or a stage,
    a stage importing a later stage, any module outside SIDE, STAGES and ROOTS."""
    order = {s: i for i, s in enumerate(SIDE)}
    order.update({s: len(SIDE) + i for i, s in enumerate(STAGES)})
    wrong = []
    for m, deps in sorted(g.items()):
        me = stage(m)
        if me in ROOTS:
            continue
        if me not in order:
            wrong.append(f"{m}: in no stage")
            continue
        for d in sorted(deps):
            dep = stage(d)
            if dep in ROOTS:
                wrong.append(f"{m} imports the package root ({d}): import the defining module")
            elif dep not in order:
                wrong.append(f"{m} imports {d}, in no stage")
            elif order[dep] > order[me]:
                wrong.append(f"{m} imports {d}: {dep} comes after {me}")
    return wrong


def cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index, low, onstack, stack, out = {}, {}, set(), [], []
    sys.setrecursionlimit(10000)

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        onstack.add(v)
        for w in g.get(v, ()):
            if w not in g:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in onstack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                onstack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


def page() -> str:
    """docs/imports.md."""
    g = graph()
    by_stage: dict[str, set[str]] = {}
    for m, deps in g.items():
        by_stage.setdefault(stage(m), set()).update(stage(d) for d in deps)
    lines = [
        "# Import graph",
        "",
        "Written by `python docs/gen_imports.py` from the source (imports at module level",
        "and inside functions); `tests/test_layers.py` checks that it is current, that no",
        "module imports a later stage and that no modules import each other in a cycle.",
        "",
        "| stage | modules | imports (stages) |",
        "|---|---|---|",
    ]
    for s in SIDE + STAGES + sorted(ROOTS):
        mods = sorted(m for m in g if stage(m) == s)
        deps = sorted(
            by_stage.get(s, set()) - {s},
            key=lambda d: (SIDE + STAGES).index(d) if d in SIDE + STAGES else 99,
        )
        lines.append(
            f"| `{s}` | {', '.join(f'`{m}`' for m in mods)} | "
            f"{', '.join(f'`{d}`' for d in deps) or '-'} |"
        )
    up, cyc = upward(g), cycles(g)
    lines += ["", f"Imports against the order: {len(up)}. Cycles among modules: {len(cyc)}."]
    lines += [f"* {w}" for w in up] + [f"* cycle: {' -> '.join(c)}" for c in cyc]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    OUT.write_text(page())
    print(OUT)
