"""docs/tutorial.md describes a new mechanism from scratch in a file
(docs/examples/two_leg.py) and plans a crossing for it; its Python blocks run here, in
order, from the repository's root, so the tutorial cannot rot."""

import os
import re
from pathlib import Path

import pytest

from tests.test_doc_numbers import CHECKED_ELSEWHERE, check_claim

ROOT = Path(__file__).resolve().parents[1]
TUTORIAL = (ROOT / "docs" / "tutorial.md").read_text()


@pytest.mark.simulator
def test_tutorial_runs(monkeypatch):
    blocks = re.findall(r"```python\n(.*?)```", TUTORIAL, re.S)
    assert len(blocks) == 5
    monkeypatch.chdir(ROOT)
    env = {}
    for code in blocks:
        exec(compile(code, "docs/tutorial.md", "exec"), env)
    assert env["p"].bounded and env["fw"].drift_q < 2e-3
    assert env["rise"].bounded  # section 7: the tripod from its TOML file
    p, rise, claim = env["p"], env["rise"], CHECKED_ELSEWHERE["docs/tutorial.md"]
    check_claim("docs/tutorial.md", claim["plan"], [p.peak, max(p.static)])
    check_claim("docs/tutorial.md", claim["falling"], [p.crossings[0].jet[2, 1]])
    check_claim("docs/tutorial.md", claim["rise"], [rise.peak, rise.lower_bound])


def test_tutorial_mechanism_file_is_the_one_described():
    assert os.path.exists(ROOT / "docs" / "examples" / "two_leg.py")
    assert "docs/examples/two_leg.py" in TUTORIAL
    assert os.path.exists(ROOT / "docs" / "examples" / "tripod.toml")
    assert "docs/examples/tripod.toml" in TUTORIAL
