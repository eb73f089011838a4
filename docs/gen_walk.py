"""The mechanism object's walk through one command (``python docs/gen_walk.py``): writes
docs/walk.md, which tests/test_layers.py checks is current.

It runs ``rrps plan --config III ... --verify --out <temporary folder>`` in this process
under :func:`sys.setprofile`. The object the command line makes of its options (the
return value of ``rrps.cli.app._mechanism``: the one ``MechanismModel``) is followed: every
call of an rrps function that receives it as an argument is recorded with the stage of
the caller and of the callee (the stages of docs/gen_imports.py). The walk goes one way
when no call carries it from a stage to a later one (a later stage calls an earlier one,
never the reverse). The page lists the stages in the order the object first reaches them,
the functions that receive it in each, and the calls against the order (none).
"""

from __future__ import annotations

import contextlib
import io
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from gen_imports import ROOTS, SIDE, STAGES, stage  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "walk.md"
ORDER = {s: k for k, s in enumerate(SIDE + STAGES)}
COMMAND = (
    "plan --config III --vary theta --fix phi=0,z=0.33799 --through 30,60,90 --times 0,1,2 --verify"
)


def _module(frame) -> str | None:
    name = frame.f_globals.get("__name__", "")
    return name if name == "rrps" or name.startswith("rrps.") else None


def trace(argv: list[str]) -> tuple[list[tuple[str, str, str]], int]:
    """Run ``rrps <argv>`` and follow the model: ([(caller module, callee module,
    callee function)], the command's exit code)."""
    from rrps.cli import run

    model: list = []
    calls: list[tuple[str, str, str]] = []

    def hook(frame, event, arg):
        if event == "return" and frame.f_code.co_name == "_mechanism" and not model:
            if _module(frame) == "rrps.cli.app":
                model.append(arg)
        if event != "call" or not model:
            return
        callee = _module(frame)
        if callee is None:
            return
        code = frame.f_code
        args = [frame.f_locals.get(v) for v in code.co_varnames[: code.co_argcount]]
        if args and args[0] is model[0] and code.co_varnames[0] == "self":
            return  # the object's own method: it is the mechanism, wherever it is called from
        if any(a is model[0] for a in args):
            caller = _module(frame.f_back) if frame.f_back is not None else None
            calls.append((caller or "", callee, code.co_name))

    sys.setprofile(hook)
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            code = run(argv)
    finally:
        sys.setprofile(None)
    return calls, code


def _rank(module: str) -> int | None:
    s = stage(module)
    return None if s in ROOTS else ORDER.get(s)


def against(calls) -> list[tuple[str, str, str]]:
    """The calls that carry the model from a stage to a later one."""
    out = []
    for caller, callee, fn in calls:
        a, b = _rank(caller) if caller else None, _rank(callee)
        if a is not None and b is not None and b > a:
            out.append((caller, callee, fn))
    return out


def page(calls, code: int) -> str:
    """docs/walk.md from the recorded calls."""
    first: dict[str, set[str]] = {}
    for _, callee, fn in calls:
        first.setdefault(stage(callee), set()).add(f"`{callee}.{fn}`")
    bad = sorted(set(against(calls)))
    lines = [
        "# The mechanism's walk through one command",
        "",
        "Written by `python docs/gen_walk.py`, which runs",
        "",
        f"    rrps {COMMAND} --out <a temporary folder>",
        "",
        "and follows the one object the command line makes of its options",
        "(`rrps.cli.app._mechanism` returns a `MechanismModel`): every call of an rrps",
        "function that receives it is recorded with its caller's stage and its own",
        "([imports](imports.md) gives the stages' order). The walk goes one way when no",
        "call carries the object to a later stage; `tests/test_layers.py` checks this page",
        "is current.",
        "",
        "The object's own methods (the model's `terms`, `jacobian_A`, ...) are not listed:",
        "they are the mechanism, called through the contract from any stage.",
        "",
        f"The command exits {code}; **{len(bad)} calls carry the object against the order**.",
        "",
        "| stage | functions that receive it |",
        "|---|---|",
    ]
    for s in sorted(first, key=lambda s: ORDER.get(s, -1)):
        lines.append(f"| `{s}` | " + ", ".join(sorted(first[s])) + " |")
    lines += ["", *(f"* against the order: `{a}` -> `{b}.{f}`" for a, b, f in bad)]
    return "\n".join(lines).rstrip() + "\n"


def generate() -> str:
    """The page, from a fresh run."""
    with tempfile.TemporaryDirectory() as d:
        calls, code = trace([*COMMAND.split(), "--out", str(Path(d) / "plan")])
    return page(calls, code)


if __name__ == "__main__":
    text = generate()
    if "--print" in sys.argv:
        sys.stdout.write(text)
    else:
        OUT.write_text(text)
        print(OUT)
