"""The code base passes its linter (ruff, configured in pyproject.toml), as pre-commit and
CI check it."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_finds_nothing():
    r = subprocess.run([sys.executable, "-m", "ruff", "check", "src", "tests", "benchmarks",
                        "docs"], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-3000:]


def test_the_linter_can_fail(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("import os\n")   # an unused import
    r = subprocess.run([sys.executable, "-m", "ruff", "check", "--config",
                        str(ROOT / "pyproject.toml"), str(bad)], capture_output=True, text=True)
    assert r.returncode == 1 and "F401" in r.stdout
