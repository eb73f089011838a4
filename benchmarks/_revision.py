"""Running an older rrps beside the installed one, for the benchmarks' before-and-after
columns (never imported by rrps or its tests).

:func:`checkout` extracts ``src/`` of a git revision (``git archive``) into a folder;
:func:`rrps_command` gives the command and environment that run that source with this
interpreter (``python -m rrps`` with the folder first on ``PYTHONPATH``), or the installed
``rrps`` for None. Both share the installed dependencies; an older revision's own pins
may differ, which the benchmark's output says by naming the revision.
"""

import io
import os
import subprocess
import sys
import tarfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def checkout(rev: str, into: str) -> str:
    """``src/`` of git revision ``rev``, extracted under ``into``; its path."""
    data = subprocess.run(
        ["git", "archive", rev, "src"], cwd=ROOT, capture_output=True, check=True
    ).stdout
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(into, filter="data")
    return os.path.join(into, "src")


def rrps_command(src: str | None, env: dict | None = None) -> tuple[list[str], dict]:
    """(argv prefix, environment) that run rrps: installed (``src`` None) or from ``src``."""
    env = dict(os.environ if env is None else env)
    if src is None:
        return ["rrps"], env
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    return [sys.executable, "-m", "rrps"], env


def short(rev: str) -> str:
    """The abbreviated hash of ``rev``."""
    return subprocess.run(
        ["git", "rev-parse", "--short", rev], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.strip()
