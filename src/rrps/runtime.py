"""Process-wide set-up, done once and only when asked for (nothing happens at import): JAX's
float64 and its compilation cache (:func:`configure`), kernels compiled once across
processes (:func:`jit`, :class:`SharedJit`), the user's cache folders and BLAS threads.

:func:`configure` turns on JAX's float64 (rrps' kernels need it) and its persistent
compilation cache. The command line calls it first; in Python the first rrps kernel that
is compiled calls it with the defaults, unless the user has called it already.
"""

from __future__ import annotations

import os
import threading
from contextlib import contextmanager

from rrps import defaults
from rrps.atomic import file_lock, write_now

__all__ = [
    "configure",
    "configured",
    "default_cache_dir",
    "jit",
    "one_blas_thread",
    "SharedJit",
    "source_digest",
    "user_cache",
]


_DONE = False


def default_cache_dir() -> str | None:
    """Where compiled JAX kernels are kept by default.

    Returns
    -------
    str or None
        ``$RRPS_CACHE_DIR`` (None if it is ``off``), else ~/.cache/rrps/jax.
    """
    return user_cache("RRPS_CACHE_DIR", "jax")


def user_cache(variable: str, name: str) -> str | None:
    """A cache folder of rrps': ``$variable``, else ~/.cache/rrps/``name``.

    Parameters
    ----------
    variable : str
        The environment variable that sets it.
    name : str
        The folder's name under ~/.cache/rrps.

    Returns
    -------
    str or None
        None where the variable says ``off``, ``0``, ``none`` or is empty.
    """
    where = os.environ.get(variable, os.path.join(os.path.expanduser("~"), ".cache", "rrps", name))
    return None if where.lower() in ("off", "0", "none", "") else where


def configure(cache_dir: str | None | bool = True) -> None:
    """Set JAX to float64 and keep its compiled code between runs.

    Parameters
    ----------
    cache_dir : str, bool or None
        Where compiled XLA code is kept: True for :func:`default_cache_dir`; None or
        False for no persistent cache. Only compiled code is stored, never results.

    Returns
    -------
    None

    Notes
    -----
    Safe to call more than once; later calls change the cache folder only.
    """
    global _DONE
    import jax

    jax.config.update("jax_enable_x64", True)
    where = default_cache_dir() if cache_dir is True else (cache_dir or None)
    if where is not None:
        try:
            os.makedirs(where, exist_ok=True)
        except OSError:
            where = None
    if where is not None:
        jax.config.update("jax_compilation_cache_dir", where)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.2)
    _DONE = True


def configured() -> bool:
    """Whether :func:`configure` has run in this process.

    Returns
    -------
    bool
    """
    return _DONE


def jit(fn, options: dict | bool | None = True, key: str | None = None):
    """``jax.jit(fn)``, after :func:`configure` (with its defaults) if nobody called it,
    compiled once across processes (:class:`SharedJit`).

    Parameters
    ----------
    fn : callable
        A JAX-traceable function.
    options : dict, bool or None
        XLA's ``compiler_options``: True for :data:`rrps.defaults.XLA_OPTIONS`, None or
        False for XLA's defaults.
    key : str, optional
        A name that, with rrps' source, fixes what ``fn`` computes (the kernel and the
        values its closure holds): its traced form is then kept between processes
        (:class:`SharedJit`). None for functions of user input.

    Returns
    -------
    SharedJit
        The compiled function.
    """
    if not _DONE:
        configure()
    return SharedJit(fn, options, key)


_HOLDING = threading.local()


class SharedJit:
    """``jax.jit(fn)`` (with :data:`rrps.defaults.XLA_OPTIONS`) whose first call at each argument
    signature (tree, shapes, dtypes) holds a file lock in the persistent cache's folder,
    so that processes sharing the cache compile a kernel once: the first compiles and
    writes it to the cache, the others wait and then load it. Without the lock, kernels
    that two of the reproduction's three processes reached at once were compiled twice
    (measured from empty caches: 30 compilations, against 24 in one process; 25 to 26
    with the lock).

    With a ``key``, the traced and lowered kernel is kept too (``jax.export``, in
    ``<cache>/exported``, named by the key, the signature, rrps' source, JAX's version
    and the options): a process that finds it skips JAX's trace, which XLA's cache does
    not spare (``python benchmarks/bench_first_call.py`` measures the first call traced
    and loaded; the values are the same bits).
    Where exporting fails, the kernel is traced as before.

    Calls with tracers (inside another kernel's trace) and calls while this thread holds
    such a lock go straight to ``jax.jit(fn)``; with no persistent cache or no POSIX
    locks nothing is locked or kept. Other attributes (``lower``, ...) are jax.jit's.

    Parameters
    ----------
    fn : callable
        A JAX-traceable function.
    options : dict, bool or None
        XLA's ``compiler_options``: True for :data:`rrps.defaults.XLA_OPTIONS`, None or
        False for XLA's defaults.
    key : str, optional
        See :func:`jit`.
    """

    def __init__(self, fn, options: dict | bool | None = True, key: str | None = None):
        import jax

        options = defaults.XLA_OPTIONS if options is True else options
        self._fn, self._options, self._key = fn, options or None, key
        self._jit = jax.jit(fn, compiler_options=self._options)
        self._name = f"{getattr(fn, '__module__', '')}.{getattr(fn, '__qualname__', '')}"
        self._seen: set = set()
        self._loaded: dict = {}  # signature -> the exported kernel, jitted

    def __call__(self, *args):
        import jax

        leaves, tree = jax.tree_util.tree_flatten(args)
        sig = (tree, tuple((getattr(v, "shape", ()), getattr(v, "dtype", type(v))) for v in leaves))
        f = self._loaded.get(sig)
        if f is not None:
            return f(*leaves)
        if sig in self._seen:
            return self._jit(*args)
        if getattr(_HOLDING, "on", False) or any(isinstance(v, jax.core.Tracer) for v in leaves):
            return self._jit(*args)
        with _compile_lock(self._name, sig) as where:
            f = _exported(self, tree, leaves, sig, where)
            out = self._jit(*args) if f is None else f(*leaves)
        if f is None:
            self._seen.add(sig)
        else:
            self._loaded[sig] = f
        return out

    def __getattr__(self, name):
        return getattr(self._jit, name)


def _exported(sj: SharedJit, tree, leaves, sig, where: str | None):
    """``sj``'s kernel at ``sig`` from ``jax.export``: loaded from ``where``/exported, or
    traced, exported and written there (replacing the file of an older rrps or JAX);
    None without a key, a cache or array leaves, or where exporting fails (the caller
    then traces it as usual)."""
    import glob
    import hashlib

    if where is None or sj._key is None or not all(hasattr(v, "dtype") for v in leaves):
        return None
    import jax

    def digest(*parts) -> str:
        return hashlib.sha1(repr(parts).encode()).hexdigest()[:20]

    # (jax.config's flags are set at run time: its type stubs do not list them)
    stem = os.path.join(
        where,
        "exported",
        digest(sj._key, sig, sj._options, jax.config.jax_enable_x64),  # type: ignore[attr-defined]
    )
    path = f"{stem}-{digest(jax.__version__, source_digest())}.bin"
    try:
        from jax import export

        exp = _load_exported(path)
        if exp is None:

            def flat(*lv):
                return sj._fn(*jax.tree_util.tree_unflatten(tree, lv))

            exp = export.export(jax.jit(flat))(*leaves)
            write_now(path, _sealed(bytes(exp.serialize())))
            for old in set(glob.glob(f"{glob.escape(stem)}-*.bin")) - {path}:
                os.unlink(old)
        return jax.jit(exp.call, compiler_options=sj._options)
    except Exception:  # noqa: BLE001  (no flatbuffers, an unserialisable tree, ...)
        return None


#: the first bytes of an exported kernel's file: this tag, then the SHA-256 of the rest
SEAL = b"rrps-exported-1\n"


def _sealed(payload: bytes) -> bytes:
    """``payload`` behind SEAL and its SHA-256 (what :func:`_load_exported` checks)."""
    import hashlib

    return SEAL + hashlib.sha256(payload).digest() + bytes(payload)


def _load_exported(path: str):
    """The exported kernel in ``path``, or None where there is none or the file is not
    whole (a wrong tag or hash: cut short, altered, or of an older rrps), which is then
    removed so that the caller writes it again. Never trusted unchecked: a kernel that
    deserialised from a damaged file could compute wrong numbers."""
    import hashlib

    from jax import export

    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except FileNotFoundError:
        return None
    head, digest, payload = (
        data[: len(SEAL)],
        data[len(SEAL) : len(SEAL) + 32],
        data[len(SEAL) + 32 :],
    )
    if head == SEAL and hashlib.sha256(payload).digest() == digest:
        try:
            return export.deserialize(bytearray(payload))
        except Exception:  # noqa: BLE001  (a whole file JAX cannot read: written again)
            pass
    os.unlink(path)
    return None


_DIGEST: list = []


def source_digest() -> str:
    """A hash of rrps' Python source (what the built-in kernels compute), taken once.

    Returns
    -------
    str
        SHA-1 of every ``*.py`` file of the package, in path order (hex).
    """
    import hashlib
    from pathlib import Path

    if not _DIGEST:
        h = hashlib.sha1()
        for f in sorted(Path(__file__).parent.rglob("*.py")):
            h.update(f.read_bytes())
        _DIGEST.append(h.hexdigest())
    return _DIGEST[0]


@contextmanager
def _compile_lock(name: str, sig):
    """:func:`file_lock` on ``<cache>/locks/<hash of name and sig>`` while the block runs
    (none without a persistent cache); yields the cache's folder, or None."""
    import hashlib

    import jax

    where = jax.config.jax_compilation_cache_dir  # type: ignore[attr-defined]  # a run-time flag
    if not where:
        yield None
        return
    key = hashlib.sha1(f"{name}|{sig}".encode()).hexdigest()[:20]
    os.makedirs(os.path.join(where, "locks"), exist_ok=True)
    _HOLDING.on = True
    try:
        with file_lock(os.path.join(where, "locks", key)):
            yield where
    finally:
        _HOLDING.on = False


@contextmanager
def one_blas_thread():
    """BLAS and LAPACK (numpy's and SciPy's) on one thread inside the block, as before
    after it.

    The planner runs in it: its matrices are small (threads gain nothing), and a thread
    count changes the rounding of LAPACK's sums, which moves a multi-start search's
    winner, so the same plan came out differently on machines with different core
    counts (CHANGELOG.md has the case). With one thread the plan no longer depends on the
    machine's cores. Beside other processes on few
    cores it also saves the CPU time that waiting BLAS threads spend spinning.

    Returns
    -------
    contextlib.AbstractContextManager
        Use as ``with one_blas_thread(): ...``.
    """
    import scipy.linalg  # noqa: F401  (SciPy's BLAS loaded, so that the limit reaches it)
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1, user_api="blas"):
        yield
