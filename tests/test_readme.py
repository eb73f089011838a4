"""The README's examples run, so they cannot rot."""

import re
import shlex
from pathlib import Path

import pytest

from rrps.cli import run

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def test_python_example_runs():
    blocks = re.findall(r"```python\n(.*?)```", README, re.S)
    assert blocks
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {})


@pytest.mark.slow
def test_cli_examples_run(tmp_path, monkeypatch, capsys):
    from .test_cli_dynamics import write_traj

    monkeypatch.chdir(tmp_path)
    write_traj(tmp_path / "motion.csv")  # the motion the README's dynamics examples read
    block = re.search(r"## Commands\n\n```bash\n(.*?)```", README, re.S).group(1)
    for line in block.strip().splitlines():
        cmd = line.split("#")[0].strip()
        args = shlex.split(cmd)
        assert args[0] == "rrps"
        if args[1] == "reproduce":
            assert args[2:] == ["--out", "reproduction"]
            continue  # tests/test_cli.py::test_reproduce_quick runs it (with --quick)
        assert run(args[1:]) == 0, line
    capsys.readouterr()


def test_exactly_two_set_up_commands():
    """The README keeps two set-up commands, one line each: the main job (rrps reproduce on
    Table 1's defaults) and the tests."""
    section = re.search(r"## Set-up: the two commands\n(.*?)\n## ", README, re.S).group(1)
    blocks = re.findall(r"```bash\n(.*?)```", section, re.S)
    assert len(blocks) == 2 and all(len(b.strip().splitlines()) == 1 for b in blocks), blocks
    assert blocks[0].strip().endswith("rrps reproduce --out reproduction")
    assert blocks[1].strip().endswith("python -m pytest")
