"""The reproduction's results cache: a finished report kept whole, and each computed stage
(the crossing cases' plans, MuJoCo checks and closed-loop runs, the robustness study, the
planner table), reused when nothing that makes it has changed.

A report entry is the report's folder as written (every file under ``out``) with a manifest of
each file's SHA-256, under ``<cache>/<key>``, the key a hash of everything the report
depends on: the parameters and flags of the run, the figure formats, rrps' source and the
versions of the numeric libraries. A rerun with the same key copies the files (each
through a temporary file renamed into place, as every file rrps writes) after checking
every hash; an entry with a missing or altered file is deleted and the report computed
again, never trusted. Entries are written to a temporary folder renamed into place, so a
killed run leaves no partial entry; the temporary folders of killed runs are removed by
the next write.

A stage entry (``<cache>/stages/<stage>-<key>.pickle``, the key a hash of the stage's
inputs, rrps' source and the libraries' versions) is the stage's result pickled behind
its SHA-256: a run whose report is not cached whole (other figure formats, ``--full``)
computes only the stages it has not met before and draws the figures from the rest. A file
whose digest does not match is deleted and the stage computed again. The digest detects
damage, not a hostile writer: like numba's and JAX's caches, the folder is the user's own
and is trusted as such.

The cache keeps the KEEP_REPORTS reports and KEEP_STAGES stage files used last, the others
removed whenever it writes.

The cache folder is ``$RRPS_REPORT_CACHE`` (``off`` for none), by default
``~/.cache/rrps/reports``; ``rrps reproduce --no-cache`` computes every stage afresh (and
refreshes the entries; ``$RRPS_CACHE_REFRESH=1`` tells the run's processes).
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import shutil
from collections.abc import Callable
from importlib import metadata
from pathlib import Path
from typing import TypeVar

from rrps.atomic import clear_abandoned, write_now

__all__ = ["cache_dir", "cache_key", "load", "stage", "store"]

T = TypeVar("T")

#: the libraries whose versions enter the key (their arithmetic makes the numbers)
LIBRARIES = (
    "numpy",
    "scipy",
    "jax",
    "jaxlib",
    "numba",
    "mujoco",
    "clarabel",
    "matplotlib",
    "plotly",
    "imageio-ffmpeg",
)
MANIFEST = "MANIFEST.json"
#: the stage entries' folder under the cache folder
STAGES = "stages"
#: the most recently used entries kept: whole reports (tens of MB each: figures, videos,
#: interactive views) and stage files (a few MB each)
KEEP_REPORTS = 4
KEEP_STAGES = 48


def cache_dir() -> Path | None:
    """The cache folder.

    Returns
    -------
    Path or None
        ``$RRPS_REPORT_CACHE`` (None when it is ``off``), else ~/.cache/rrps/reports.
    """
    from rrps.runtime import user_cache

    where = user_cache("RRPS_REPORT_CACHE", "reports")
    return None if where is None else Path(where)


def _version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "-"


def cache_key(inputs: dict) -> str:
    """The entry's name.

    Parameters
    ----------
    inputs : dict
        What the run was asked (JSON-ready: parameters, flags, figure formats).

    Returns
    -------
    str
        32 hex digits of a SHA-256 of ``inputs``, rrps' source and :data:`LIBRARIES`'
        versions.
    """
    from rrps.runtime import source_digest

    payload = {
        "inputs": inputs,
        "source": source_digest(),
        "libraries": {n: _version(n) for n in LIBRARIES},
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:32]


def _sha(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _verified(entry: Path) -> dict | None:
    """The entry's manifest where every file is there with its hash, else None."""
    try:
        manifest = json.loads((entry / MANIFEST).read_text())
        ok = all((entry / rel).is_file() and _sha(entry / rel) == h for rel, h in manifest.items())
    except (OSError, ValueError, AttributeError):
        return None
    return manifest if ok and manifest else None


def load(entry: Path, out: Path) -> bool:
    """Copy a verified entry's files into a report's folder.

    Parameters
    ----------
    entry : Path
        ``<cache>/<key>``.
    out : Path
        The report's folder.

    Returns
    -------
    bool
        True when copied (each file through :func:`rrps.atomic.atomic_path`); False when
        there is no entry, or a damaged one (a file missing or its hash changed), which is
        deleted, and nothing is written.
    """
    from rrps.atomic import atomic_path

    if not entry.is_dir():
        return False
    manifest = _verified(entry)
    if manifest is None:
        shutil.rmtree(entry, ignore_errors=True)
        return False
    for rel in sorted(manifest):
        with atomic_path(out / rel) as tmp:
            shutil.copyfile(entry / rel, tmp)
    _touch(entry)
    return True


def store(entry: Path, files: list[tuple[Path, str]]) -> None:
    """Keep a report as the entry.

    Parameters
    ----------
    entry : Path
        ``<cache>/<key>``.
    files : list of (Path, str)
        Where each file's bytes are now (its temporary file, before the run commits) and
        its path in the report's folder.

    Returns
    -------
    None
        Best effort: a cache that cannot be written does not fail the run.
    """
    parent = entry.parent
    if not files:
        return
    try:
        parent.mkdir(parents=True, exist_ok=True)
        clear_abandoned(parent)
        tmp = parent / f".{entry.name}.tmp-{os.getpid()}"
        shutil.rmtree(tmp, ignore_errors=True)
        manifest = {}
        for src, rel in files:
            (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, tmp / rel)
            manifest[rel] = _sha(tmp / rel)
        (tmp / MANIFEST).write_text(json.dumps(manifest, sort_keys=True))
        shutil.rmtree(entry, ignore_errors=True)
        os.replace(tmp, entry)
        _prune([p for p in parent.iterdir() if (p / MANIFEST).is_file()], KEEP_REPORTS)
    except OSError:
        shutil.rmtree(parent / f".{entry.name}.tmp-{os.getpid()}", ignore_errors=True)


def stage(name: str, inputs: dict, compute: Callable[[], T]) -> T:
    """A computed stage from the cache, or computed and kept there.

    Parameters
    ----------
    name : str
        The stage (part of the file's name).
    inputs : dict
        Everything the stage's result depends on besides rrps' source and the libraries
        (JSON-ready: parameters, case, flags).
    compute : callable
        Computes the result (picklable) when the cache has none.

    Returns
    -------
    object
        ``compute()``'s result, or the kept one: where the cache is off, the entry is
        missing or damaged (deleted), or ``$RRPS_CACHE_REFRESH`` is 1, computed (and kept,
        best effort: a cache that cannot be written does not fail the run).
    """
    where = cache_dir()
    if where is None:
        return compute()
    path = where / STAGES / f"{name}-{cache_key({'stage': name, **inputs})}.pickle"
    if os.environ.get("RRPS_CACHE_REFRESH") != "1":
        kept = _sealed_load(path)
        if kept is not None:
            return kept[0]
    result = compute()
    _sealed_store(path, result)
    return result


def _sealed_load(path: Path) -> tuple | None:
    """(the object,) from a stage file whose SHA-256 matches its body, else None (a
    damaged file is deleted)."""
    try:
        data = path.read_bytes()
    except OSError:
        return None
    digest, body = data[:32], data[32:]
    if hashlib.sha256(body).digest() != digest:
        path.unlink(missing_ok=True)
        return None
    try:
        kept = (pickle.loads(body),)
    except Exception:  # a class that changed shape since (the source digest guards it)
        path.unlink(missing_ok=True)
        return None
    _touch(path)
    return kept


def _sealed_store(path: Path, result) -> None:
    """Pickle ``result`` behind its SHA-256 into ``path`` (:func:`rrps.atomic.write_now`);
    prune the stage files."""
    try:
        body = pickle.dumps(result, protocol=pickle.HIGHEST_PROTOCOL)
        write_now(path, hashlib.sha256(body).digest() + body)
        _prune(list(path.parent.glob("*.pickle")), KEEP_STAGES)
    except (OSError, pickle.PicklingError, TypeError, AttributeError):
        pass


def _touch(path: Path) -> None:
    """Mark an entry used now (its modification time orders :func:`_prune`)."""
    try:
        os.utime(path)
    except OSError:
        pass


def _prune(entries: list[Path], keep: int) -> None:
    """Remove all but the ``keep`` most recently used of ``entries`` (files or folders)."""

    def used(p: Path) -> float:
        try:
            return p.stat().st_mtime
        except OSError:
            return 0.0

    for p in sorted(entries, key=used, reverse=True)[keep:]:
        if p.is_dir():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)
