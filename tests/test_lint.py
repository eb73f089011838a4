"""The code base passes its linter and its formatter (ruff, configured in pyproject.toml),
as pre-commit and CI check it."""

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TREES = ["src", "tests", "benchmarks", "docs"]


def _ruff(*args, cwd=ROOT):
    return subprocess.run(
        [sys.executable, "-m", "ruff", *args], cwd=cwd, capture_output=True, text=True
    )


def test_ruff_finds_nothing():
    r = _ruff("check", *TREES)
    assert r.returncode == 0, r.stdout[-3000:]


def test_the_code_is_formatted():
    r = _ruff("format", "--check", *TREES)
    assert r.returncode == 0, r.stdout[-3000:]


def test_the_linter_and_the_formatter_can_fail(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("import os\nx = {'a':1}\n")  # an unused import, an unformatted line
    config = str(ROOT / "pyproject.toml")
    r = _ruff("check", "--config", config, str(bad))
    assert r.returncode == 1 and "F401" in r.stdout
    r = _ruff("format", "--check", "--config", config, str(bad))
    assert r.returncode == 1 and "bad.py" in r.stdout


@pytest.mark.slow
def test_mypy_is_clean_outside_its_listed_debt(tmp_path):
    """mypy src/rrps, run without the list of not-yet-typed modules (pyproject.toml's
    ignore_errors override): no error outside that list, and every module in it still has
    one (a module that became clean must leave the list)."""
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mypy"]
    listed = {m for o in conf.get("overrides", []) if o.get("ignore_errors") for m in o["module"]}
    bare = tmp_path / "mypy.ini"
    bare.write_text("[mypy]\npython_version = 3.11\nignore_missing_imports = True\n")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "mypy",
            "--config-file",
            str(bare),
            "--cache-dir",
            str(tmp_path / "cache"),
            "src/rrps",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=900,
    )
    with_errors = {
        _module(line.split(":")[0]) for line in r.stdout.splitlines() if ": error:" in line
    }
    assert with_errors - listed == set(), r.stdout[-3000:]
    assert listed - with_errors == set(), "clean now, take them off the list"
    assert r.returncode == (1 if with_errors else 0)
    bad = tmp_path / "bad.py"  # and the check can fail
    bad.write_text('x: int = "one"\n')
    r = subprocess.run(
        [sys.executable, "-m", "mypy", "--config-file", str(bare), str(bad)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 1 and "incompatible types" in r.stdout.lower()


def _module(path: str) -> str:
    parts = Path(path).with_suffix("").parts[1:]  # src/rrps/a/b.py -> rrps.a.b
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
