"""Process-wide set-up, done once and only when asked for (nothing happens at import).

:func:`configure` turns on JAX's float64 (rrps' kernels need it) and its persistent
compilation cache. The command line calls it first; in Python the first rrps kernel that
is compiled calls it with the defaults, unless the user has called it already.
"""

from __future__ import annotations

import os

__all__ = ["configure", "default_cache_dir", "jit"]

_DONE = False


def default_cache_dir() -> str | None:
    """Where compiled JAX kernels are kept: ``$RRPS_CACHE_DIR`` (``off`` for nowhere), else
    ~/.cache/rrps/jax."""
    where = os.environ.get("RRPS_CACHE_DIR", os.path.join(os.path.expanduser("~"), ".cache",
                                                          "rrps", "jax"))
    return None if where.lower() in ("off", "0", "none", "") else where


def configure(cache_dir: str | None | bool = True) -> None:
    """Set JAX to float64 and keep its compiled code in ``cache_dir`` (True: the
    :func:`default_cache_dir`; None or False: no persistent cache). Only XLA's compiled
    code is stored, never results. Safe to call more than once; later calls change the
    cache folder only."""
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


def jit(fn):
    """``jax.jit(fn)``, after :func:`configure` (with its defaults) if nobody called it."""
    import jax

    if not _DONE:
        configure()
    return jax.jit(fn)
