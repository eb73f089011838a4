"""The code base passes its linter and its formatter (ruff, configured in pyproject.toml),
as pre-commit and CI check it."""

import subprocess
import sys
from pathlib import Path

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
