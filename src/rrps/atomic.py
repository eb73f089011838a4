"""Atomic writes, transactions and locks: every file rrps writes.

Outputs are checked before any work (:func:`check_output`); every file is written to a
temporary file beside its target and renamed into place, at the end of the open
:func:`transaction` when there is one (the command line opens one per run and commits it
only on exit 0), so a failed or killed run leaves the file system as it was. Files that
must land at once whatever the run does (compiled-kernel caches, the results cache, a
sweep's parts) go through :func:`immediate_path` and :func:`write_now`;
:func:`file_lock` lets one process at a time do a piece of work.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from rrps._doc import shared
from rrps.errors import Unwritable

__all__ = [
    "Transaction",
    "abandoned",
    "adopt",
    "atomic_path",
    "check_output",
    "clear_abandoned",
    "file_lock",
    "finite_json",
    "immediate_path",
    "json_text",
    "make_dirs",
    "transaction",
    "write_json",
    "write_now",
    "write_text",
]


class Transaction:
    """Files of one run, held back until the run succeeds.

    While a transaction is open, :func:`atomic_path` writes each file to a temporary name
    beside its target and the rename waits for :meth:`commit`; :meth:`rollback` deletes
    the temporary files and the folders the run created, so that a failed run leaves the
    file system as it was. ``pending`` (temporary, target) pairs can be handed from a
    worker process to its parent with :meth:`adopt`.
    """

    def __init__(self) -> None:
        self.pending: list[tuple[str, str]] = []
        self.created: list[str] = []

    def adopt(self, pending, created=()) -> None:
        self.pending += [tuple(p) for p in pending]
        self.created += list(created)

    def commit(self) -> None:
        for tmp, target in self.pending:
            os.replace(tmp, target)
        self.pending, self.created = [], []

    def rollback(self) -> None:
        for tmp, _ in self.pending:
            Path(tmp).unlink(missing_ok=True)
        for d in reversed(self.created):
            try:
                os.rmdir(d)
            except OSError:
                pass
        self.pending, self.created = [], []


_ACTIVE: list[Transaction] = []


@contextmanager
def transaction(commit: bool = True) -> Iterator[Transaction]:
    """Open a :class:`Transaction` of files written together.

    Parameters
    ----------
    commit : bool
        Commit when the block ends normally; False: the caller hands ``pending`` on.

    Returns
    -------
    contextmanager of Transaction
        Rolled back on an exception; nested calls join the outer transaction.
    """
    if _ACTIVE:
        yield _ACTIVE[-1]
        return
    tx = Transaction()
    _ACTIVE.append(tx)
    try:
        yield tx
        if commit:
            tx.commit()
    except BaseException:
        tx.rollback()
        raise
    finally:
        _ACTIVE.remove(tx)


def adopt(pending, created=()) -> None:
    """Take over a worker process's uncommitted files.

    Parameters
    ----------
    pending : sequence
        Its :attr:`Transaction.pending` (temporary path, target) pairs.
    created : sequence
        The folders it created.

    Returns
    -------
    None
        Into the open transaction, or renamed into place now if none is open.
    """
    if _ACTIVE:
        _ACTIVE[-1].adopt(pending, created)
    else:
        tx = Transaction()
        tx.adopt(pending, created)
        tx.commit()


def _file_mode() -> int:
    """0666 less the process's umask: the mode ``open`` would give a new file."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _resolved(target: str | os.PathLike, field: str) -> Path:
    """The real path to write for ``target`` (through a symlink), refusing the empty path."""
    if not str(target).strip():
        raise Unwritable(field, target, "an empty path")
    return Path(os.path.realpath(target)) if os.path.islink(target) else Path(target)


@shared
def make_dirs(folder: str | os.PathLike, field: str = "out") -> None:
    """Create a folder and its missing parents, recorded in the open transaction.

    Parameters
    ----------
    folder : str or os.PathLike
    @field

    Returns
    -------
    None
    """
    missing = []
    folder = Path(folder)
    d = folder
    while not d.exists():
        if os.path.lexists(d):
            raise Unwritable(field, folder, f"{d} is a broken link")
        missing.append(d)
        d = d.parent
    if not d.is_dir():
        raise Unwritable(field, folder, f"{d} is a file, not a folder")
    for m in reversed(missing):
        try:
            m.mkdir()
        except OSError as exc:
            raise Unwritable(field, folder, exc.strerror or str(exc)) from None
        if _ACTIVE:
            _ACTIVE[-1].created.append(str(m))


@shared
def check_output(target: str | os.PathLike, field: str = "out", folder: bool = False) -> Path:
    """Refuse an output path before any work starts.

    Parameters
    ----------
    target : str or os.PathLike
    @field
    folder : bool
        A folder is wanted (else a file).

    Returns
    -------
    Path
        The path to write (a symlink's target). Nothing on disk changes.

    Raises
    ------
    rrps.errors.Unwritable
        Empty; an existing folder where a file is wanted (or the reverse); a FIFO or
        device; a parent that is a file; a place where no file can be created (tested by
        creating and deleting one).
    """
    p = _resolved(target, field)
    if p.exists():
        if folder and not p.is_dir():
            raise Unwritable(field, target, "it exists and is not a folder")
        if not folder and not p.is_file():
            raise Unwritable(
                field, target, "it exists and is not a regular file (a folder, FIFO or device)"
            )
    d = p if folder else p.parent
    while not d.exists():
        if os.path.lexists(d):
            raise Unwritable(field, target, f"{d} is a broken link")
        d = d.parent
    if not d.is_dir():
        raise Unwritable(field, target, f"{d} is a file, not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".rrps-probe.", dir=d)
    except OSError as exc:
        raise Unwritable(field, target, exc.strerror or str(exc)) from None
    os.close(fd)
    os.unlink(probe)
    return p


@contextmanager
def atomic_path(target: str | os.PathLike, field: str = "out") -> Iterator[Path]:
    """A temporary path beside ``target``, renamed onto it on success.

    Parameters
    ----------
    target : str or os.PathLike
    field : str
        The option the path came from, named in errors.

    Returns
    -------
    contextmanager of Path
        Renamed onto ``target`` at the end of the block (or of the open
        :func:`transaction`, if any), deleted on error.

    Raises
    ------
    rrps.errors.Unwritable
        A target that is not a regular file.

    Notes
    -----
    The file gets the umask's mode; a symlink is written through to its target.
    """
    target = _resolved(target, field)
    if target.exists() and not target.is_file():
        raise Unwritable(field, target, "it exists and is not a regular file")
    make_dirs(target.parent, field)
    try:
        fd, tmp = tempfile.mkstemp(
            prefix=f".{target.name}.", suffix=target.suffix or ".tmp", dir=target.parent
        )
    except OSError as exc:
        raise Unwritable(field, target, exc.strerror or str(exc)) from None
    os.close(fd)
    tmp_path = Path(tmp)
    os.chmod(tmp_path, _file_mode())
    try:
        yield tmp_path
        if _ACTIVE:
            _ACTIVE[-1].pending.append((str(tmp_path), str(target)))
        else:
            os.replace(tmp_path, target)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


def write_text(target: str | os.PathLike, text: str) -> Path:
    """Write text atomically (:func:`atomic_path`).

    Parameters
    ----------
    target : str or os.PathLike
    text : str

    Returns
    -------
    Path
    """
    with atomic_path(target) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(target)


def finite_json(obj):
    """An object as RFC 8259 JSON can hold it.

    Parameters
    ----------
    obj : object

    Returns
    -------
    object
        Every non-finite float as None (JSON null), numpy scalars and arrays as plain
        numbers and lists.
    """
    if isinstance(obj, dict):
        return {k: finite_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_json(v) for v in obj]
    if hasattr(obj, "tolist") and not isinstance(obj, (str, bytes)):
        return finite_json(obj.tolist())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def json_text(obj) -> str:
    """Valid JSON text.

    Parameters
    ----------
    obj : object

    Returns
    -------
    str
        No NaN or Infinity: non-finite numbers are written as null.
    """
    return json.dumps(finite_json(obj), indent=2, allow_nan=False)


def write_json(target: str | os.PathLike, obj) -> Path:
    """Write JSON atomically (:func:`atomic_path`).

    Parameters
    ----------
    target : str or os.PathLike
    obj : object
        Written as :func:`json_text` writes it.

    Returns
    -------
    Path
    """
    return write_text(target, json_text(obj) + "\n")


@contextmanager
def file_lock(path: str):
    """An exclusive POSIX lock on the file ``path`` (created if missing) while the block
    runs, so that one process at a time does the work inside; no lock where the platform
    has none (the work is then done without waiting).

    Parameters
    ----------
    path : str

    Returns
    -------
    contextlib.AbstractContextManager
        Use as ``with file_lock(path): ...``.
    """
    try:
        import fcntl
    except ImportError:
        yield
        return
    with open(path, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def abandoned(tmp: Path) -> bool:
    """Whether a temporary file or folder ``.<name>.tmp-<pid>`` (:func:`immediate_path`'s
    names) was left by a process that is gone: a killed run's (a running one's is kept).

    Parameters
    ----------
    tmp : Path

    Returns
    -------
    bool
        False for a name without a pid, or a process of another user's (alive).
    """
    try:
        pid = int(tmp.name.rsplit("-", 1)[1])
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except (ValueError, IndexError, OSError):
        return False
    return False


def clear_abandoned(folder: Path) -> None:
    """Remove the temporary files and folders killed processes left in ``folder``
    (:func:`abandoned`).

    Parameters
    ----------
    folder : Path

    Returns
    -------
    None
    """
    import shutil

    for stale in filter(abandoned, Path(folder).glob(".*.tmp-*")):
        if stale.is_dir():
            shutil.rmtree(stale, ignore_errors=True)
        else:
            stale.unlink(missing_ok=True)


@contextmanager
def immediate_path(target: str | os.PathLike) -> Iterator[Path]:
    """A temporary path beside ``target``, ``.<name>.tmp-<pid>``, renamed onto it at the end
    of the block at once, outside any open :func:`transaction`; deleted on error. The
    temporary files killed runs left in the folder are removed first.

    Not :func:`atomic_path`: that one joins an open transaction, so inside the
    reproduction's workers a cache file would become report output and be renamed by the
    parent, and a sweep's parts must survive an interrupted run (``--resume`` reads them).

    Parameters
    ----------
    target : str or os.PathLike

    Returns
    -------
    contextmanager of Path
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    clear_abandoned(target.parent)
    tmp = target.with_name(f".{target.name}.tmp-{os.getpid()}")
    try:
        yield tmp
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_now(path: str | os.PathLike, data: bytes) -> None:
    """``data`` into ``path`` at once, whole or not at all (:func:`immediate_path`).

    Parameters
    ----------
    path : str or os.PathLike
    data : bytes

    Returns
    -------
    None
    """
    with immediate_path(path) as tmp:
        tmp.write_bytes(data)
