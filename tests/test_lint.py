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
def test_mypy_is_clean_with_no_module_excused(tmp_path):
    """mypy src/rrps with the project's configuration (function bodies checked, typed or
    not) finds nothing, and the configuration excuses no module (no ignore_errors
    override); the check can fail."""
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mypy"]
    assert conf["check_untyped_defs"] is True
    assert not [o for o in conf.get("overrides", []) if o.get("ignore_errors")]
    r = _mypy(tmp_path, "src/rrps")
    assert r.returncode == 0 and "Success" in r.stdout, r.stdout[-3000:]
    bad = tmp_path / "bad.py"  # and the check can fail
    bad.write_text('def f():\n    x: int = "one"\n    return x\n')  # an untyped body
    r = _mypy(tmp_path, str(bad))
    assert r.returncode == 1 and "incompatible types" in r.stdout.lower()


def _mypy(tmp_path, target: str):
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "mypy",
            "--config-file",
            str(ROOT / "pyproject.toml"),
            "--cache-dir",
            str(tmp_path / "cache"),
            target,
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=900,
    )
