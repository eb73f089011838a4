"""The reproduction's results cache: a finished report kept whole, reused when nothing
that makes it has changed.

An entry is the report's folder as written (every file under ``out``) with a manifest of
each file's SHA-256, under ``<cache>/<key>``, the key a hash of everything the report
depends on: the parameters and flags of the run, the figure formats, rrps' source and the
versions of the numeric libraries. A rerun with the same key copies the files (each
through a temporary file renamed into place, as every file rrps writes) after checking
every hash; an entry with a missing or altered file is deleted and the report computed
again, never trusted. Entries are written to a temporary folder renamed into place, so a
killed run leaves no partial entry; the temporary folders of killed runs are removed by
the next write.

The cache folder is ``$RRPS_REPORT_CACHE`` (``off`` for none), by default
``~/.cache/rrps/reports``; ``rrps reproduce --no-cache`` computes afresh (and refreshes
the entry).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from importlib import metadata
from pathlib import Path

__all__ = ["cache_dir", "cache_key", "load", "store"]

#: the libraries whose versions enter the key (their arithmetic makes the numbers)
LIBRARIES = ("numpy", "scipy", "jax", "jaxlib", "numba", "mujoco", "clarabel", "matplotlib",
             "plotly", "imageio-ffmpeg")
MANIFEST = "MANIFEST.json"


def cache_dir() -> Path | None:
    """The cache folder.

    Returns
    -------
    Path or None
        ``$RRPS_REPORT_CACHE`` (None when it is ``off``), else ~/.cache/rrps/reports.
    """
    from rrps.config import user_cache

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
    from rrps.config import source_digest

    payload = {"inputs": inputs, "source": source_digest(),
               "libraries": {n: _version(n) for n in LIBRARIES}}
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
        ok = all((entry / rel).is_file() and _sha(entry / rel) == h
                 for rel, h in manifest.items())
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
        True when copied (each file through :func:`rrps.io.atomic_path`); False when
        there is no entry, or a damaged one (a file missing or its hash changed), which is
        deleted, and nothing is written.
    """
    from rrps.io import atomic_path

    if not entry.is_dir():
        return False
    manifest = _verified(entry)
    if manifest is None:
        shutil.rmtree(entry, ignore_errors=True)
        return False
    for rel in sorted(manifest):
        with atomic_path(out / rel) as tmp:
            shutil.copyfile(entry / rel, tmp)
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
        for stale in parent.glob(".*.tmp-*"):   # left by killed runs
            shutil.rmtree(stale, ignore_errors=True)
        tmp = parent / f".{entry.name}.tmp-{os.getpid()}"
        manifest = {}
        for src, rel in files:
            (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, tmp / rel)
            manifest[rel] = _sha(tmp / rel)
        (tmp / MANIFEST).write_text(json.dumps(manifest, sort_keys=True))
        shutil.rmtree(entry, ignore_errors=True)
        os.replace(tmp, entry)
    except OSError:
        shutil.rmtree(parent / f".{entry.name}.tmp-{os.getpid()}", ignore_errors=True)
