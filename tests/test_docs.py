"""The README and the documentation site hold: their examples run, the command reference
is the commands' own --help, the site builds with no warning, the README stays short and
keeps its two set-up commands."""

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from rrps.cli import run
from tests.test_doc_numbers import CHECKED_ELSEWHERE, check_claim

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
DOCS = ROOT / "docs"


def _python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, re.S)


def test_the_readmes_example_runs():
    """The ten-line example plans the crossing and prints its certificate."""
    blocks = _python_blocks(README)
    assert len(blocks) == 1 and len([ln for ln in blocks[0].splitlines() if ln.strip()]) <= 10
    env: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), env)
    p = env["p"]
    assert p.bounded and p.certificate["lower_bound_N"] <= p.peak


@pytest.mark.parametrize("page", ["python.md", "sweeps.md"])
def test_the_docs_python_examples_run(page, monkeypatch):
    """Every page's Python blocks run, in order, in one namespace, from the repository's
    root as the pages say (the tutorial's run in tests/test_tutorial.py, with its own
    checks)."""
    blocks = _python_blocks((DOCS / page).read_text())
    assert blocks
    monkeypatch.chdir(ROOT)
    env: dict = {}
    for code in blocks:
        exec(compile(code, f"docs/{page}", "exec"), env)
    if page == "python.md":  # the numbers its comments state
        check_claim(
            "docs/python.md",
            CHECKED_ELSEWHERE["docs/python.md"]["five-bar"],
            [max(env["p"].tau_max)],
        )


def test_every_page_with_python_is_run():
    """No page's examples are left out of the tests above."""
    run_here = {"python.md", "sweeps.md", "tutorial.md"}
    with_code = {p.name for p in DOCS.glob("*.md") if _python_blocks(p.read_text())}
    assert with_code <= run_here, with_code - run_here


@pytest.mark.slow
def test_the_command_examples_run(tmp_path, monkeypatch, capsys):
    from tests.cli.test_cli_dynamics import write_traj

    monkeypatch.chdir(tmp_path)
    write_traj(tmp_path / "motion.csv")  # the motion the dynamics examples read
    page = (DOCS / "commands.md").read_text()
    block = re.search(r"# The command line\n\n```bash\n(.*?)```", page, re.S).group(1)
    for line in block.strip().splitlines():
        cmd = line.split("#")[0].strip()
        args = shlex.split(cmd)
        assert args[0] == "rrps"
        if args[1] == "reproduce":
            assert args[2:] == ["--out", "reproduction"]
            continue  # tests/cli/test_cli.py::test_reproduce_quick runs it (with --quick)
        assert run(args[1:]) == 0, line
    capsys.readouterr()


def test_the_readmes_command_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (line,) = re.findall(r"```bash\n(rrps plan .*?)\n```", README)
    assert run(shlex.split(line)[1:]) == 0 and (tmp_path / "rrps-plan" / "plan.json").exists()
    capsys.readouterr()


def test_exactly_two_set_up_commands():
    """The README keeps two set-up commands, one line each: the main job (rrps reproduce on
    Table 1's defaults) and the tests."""
    section = re.search(r"## Set-up: the two commands\n(.*?)\n## ", README, re.S).group(1)
    blocks = re.findall(r"```bash\n(.*?)```", section, re.S)
    assert len(blocks) == 2 and all(len(b.strip().splitlines()) == 1 for b in blocks), blocks
    assert blocks[0].strip().endswith("rrps reproduce --out reproduction")
    assert blocks[1].strip().endswith("python -m pytest")


def test_the_readme_is_short_and_links_only_inside_the_repository():
    assert len(README.splitlines()) <= 150
    for target in re.findall(r"\]\(([^)#]+)\)", README):
        assert not target.startswith(("http", "..", "/")), target
        assert (ROOT / target).exists(), target
    for page in DOCS.rglob("*.md"):
        assert "../shared" not in page.read_text(), page


def test_nothing_in_the_code_points_outside_the_repository():
    """The code's docstrings cite the project's own pages (docs/conventions.md), not a
    file beside the repository."""
    for f in [*(ROOT / "src").rglob("*.py"), *(ROOT / "tests").rglob("*.py")]:
        text = f.read_text()
        if f.name != "test_docs.py":
            assert "../shared" not in text and "shared/spec" not in text, f


def test_the_command_reference_is_the_commands_help():
    """docs/cli.md is what `python docs/gen_cli.py` writes from the commands' --help."""
    sys.path.insert(0, str(DOCS))
    try:
        import gen_cli
    finally:
        sys.path.remove(str(DOCS))
    assert (DOCS / "cli.md").read_text() == gen_cli.reference(), (
        "docs/cli.md is stale: run python docs/gen_cli.py"
    )


@pytest.mark.slow
def test_the_site_builds_strict(tmp_path):
    """`mkdocs build --strict` (MkDocs Material, mkdocstrings from the numpydoc
    docstrings): no warning, every page in the navigation, every public module in the API
    reference."""
    r = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    nav = (ROOT / "mkdocs.yml").read_text()
    for page in DOCS.glob("*.md"):
        assert page.name in nav, page.name
    api = "".join(p.read_text() for p in (DOCS / "api").glob("*.md"))
    import pkgutil

    import rrps

    public = [
        m.name
        for m in pkgutil.walk_packages(rrps.__path__, "rrps.")
        if not any(part.startswith("_") for part in m.name.split(".")[1:])
    ]
    assert all(f"::: {m}\n" in api for m in public), [m for m in public if f"::: {m}\n" not in api]
