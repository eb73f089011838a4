"""The results cache (rrps.report.cache): stage entries sealed by their digest, refreshed
when asked, pruned to the most recently used; temporary entries of killed runs removed."""

import os

import pytest

from rrps.report import cache as report_cache
from tests.conftest import gone_pid


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("RRPS_REPORT_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("RRPS_CACHE_REFRESH", raising=False)
    return tmp_path / "cache"


def _counting(value):
    calls = []

    def compute():
        calls.append(1)
        return value

    return compute, calls


def test_a_stage_is_computed_once_then_loaded(cache):
    compute, calls = _counting({"peak": 8.17, "x": [1.0, 2.0]})
    assert report_cache.stage("case", {"key": "I"}, compute) == {"peak": 8.17, "x": [1.0, 2.0]}
    assert report_cache.stage("case", {"key": "I"}, compute) == {"peak": 8.17, "x": [1.0, 2.0]}
    assert len(calls) == 1
    other, more = _counting(3)
    assert report_cache.stage("case", {"key": "II"}, other) == 3 and more == [1]
    assert len(list((cache / report_cache.STAGES).glob("case-*.pickle"))) == 2


def test_a_damaged_stage_file_is_computed_again(cache):
    compute, calls = _counting(list(range(100)))
    report_cache.stage("case", {"key": "I"}, compute)
    (path,) = (cache / report_cache.STAGES).glob("case-*.pickle")
    data = bytearray(path.read_bytes())
    data[-5] ^= 0xFF  # one byte of the pickle changed
    path.write_bytes(bytes(data))
    assert report_cache.stage("case", {"key": "I"}, compute) == list(range(100))
    assert len(calls) == 2  # the check can fail: a trusted file is not recomputed
    path.write_bytes(path.read_bytes()[:40])  # cut short, as by a full disk
    assert report_cache.stage("case", {"key": "I"}, compute) == list(range(100))
    assert len(calls) == 3
    assert report_cache.stage("case", {"key": "I"}, compute) == list(range(100))
    assert len(calls) == 3


def test_refresh_and_off_compute_afresh(cache, monkeypatch):
    compute, calls = _counting(1.5)
    report_cache.stage("case", {}, compute)
    monkeypatch.setenv("RRPS_CACHE_REFRESH", "1")
    report_cache.stage("case", {}, compute)
    assert len(calls) == 2
    monkeypatch.setenv("RRPS_CACHE_REFRESH", "0")
    report_cache.stage("case", {}, compute)
    assert len(calls) == 2
    monkeypatch.setenv("RRPS_REPORT_CACHE", "off")
    report_cache.stage("case", {}, compute)
    assert len(calls) == 3


def test_the_stage_files_are_pruned_to_the_most_recently_used(cache, monkeypatch):
    monkeypatch.setattr(report_cache, "KEEP_STAGES", 3)
    for k in range(3):
        report_cache.stage("case", {"k": k}, lambda: k)
    folder = cache / report_cache.STAGES
    first = next(p for p in folder.glob("*.pickle") if report_cache._sealed_load(p) == (0,))
    os.utime(first, (1e9, 1e9))  # k = 0 used long ago
    report_cache.stage("case", {"k": 3}, lambda: 3)
    kept = sorted(report_cache._sealed_load(p)[0] for p in folder.glob("*.pickle"))
    assert kept == [1, 2, 3]


def test_a_killed_runs_temporary_files_go_a_running_ones_stay(cache):
    folder = cache / report_cache.STAGES
    folder.mkdir(parents=True)
    gone = gone_pid()
    dead = folder / f".case-x.pickle.tmp-{gone}"
    alive = folder / f".case-y.pickle.tmp-{os.getppid()}"
    dead.write_bytes(b"half")
    alive.write_bytes(b"half")
    report_cache.stage("case", {}, lambda: 1)
    assert not dead.exists() and alive.exists()
