import os

import pytest

from rrps.atomic import atomic_path, write_text
from tests.conftest import gone_pid


def test_atomic_write_leaves_nothing_on_error(tmp_path):
    target = tmp_path / "out.csv"
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("boom")
    assert os.listdir(tmp_path) == []


def test_atomic_write_replaces(tmp_path):
    target = tmp_path / "sub" / "out.txt"
    write_text(target, "one")
    write_text(target, "two")
    assert target.read_text() == "two" and os.listdir(target.parent) == ["out.txt"]


def test_an_immediate_write_lands_at_once_and_clears_what_killed_runs_left(tmp_path):
    """immediate_path: renamed onto its target at the end of the block even inside an
    open transaction (a cache file or a sweep's part outlives a failed run), deleted on
    error, and a temporary file of a process that is gone is removed first; a running
    process's is left."""
    from rrps.atomic import immediate_path, transaction, write_now

    gone = gone_pid()
    dead, alive = tmp_path / f".x.bin.tmp-{gone}", tmp_path / f".y.bin.tmp-{os.getppid()}"
    dead.write_bytes(b"half")
    alive.write_bytes(b"half")
    with transaction(commit=False) as tx:
        write_now(tmp_path / "z.bin", b"whole")
        tx.rollback()
    assert (tmp_path / "z.bin").read_bytes() == b"whole"
    assert not dead.exists() and alive.exists()
    with pytest.raises(RuntimeError), immediate_path(tmp_path / "w.bin") as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("killed")
    assert not (tmp_path / "w.bin").exists() and not tmp.exists()
