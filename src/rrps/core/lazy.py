"""JAX, imported when a kernel first needs it, and configured first (float64, the
compilation cache: :func:`rrps.runtime.configure`).

Importing JAX costs most of a second (half of it ``ml_dtypes``); the compiled numba kernel
answers a 3-(rR)PS pose (q, A, det A, the twist and chart Jacobians) without it. The
modules that trace JAX kernels name ``jax`` and ``jnp`` through :func:`lazy_module`, so a
command that never traces one never imports JAX, and no JAX array is made before float64
is on.
"""

from __future__ import annotations

import importlib
import types

__all__ = ["lazy_module"]


class _LazyModule(types.ModuleType):
    """A module imported on its first attribute, after :func:`rrps.runtime.configure`
    (unless it ran already)."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.__dict__["_target"] = None

    def __getattr__(self, attr: str):
        target = self.__dict__["_target"]
        if target is None:
            from rrps import runtime

            if not runtime.configured():
                runtime.configure()
            target = importlib.import_module(self.__name__)
            self.__dict__["_target"] = target
        return getattr(target, attr)


def lazy_module(name: str) -> types.ModuleType:
    """A stand-in for ``import name`` that imports it on first use.

    Parameters
    ----------
    name : str
        The module ('jax', 'jax.numpy').

    Returns
    -------
    types.ModuleType
        Its attributes are the module's, imported (and JAX configured) on the first.
    """
    return _LazyModule(name)
