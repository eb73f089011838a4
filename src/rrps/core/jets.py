"""Time derivatives of a function along a motion, by JAX's forward mode: what every
mechanism's kernels (the 3-(rR)PS's and the described ones) take their rates from."""

from __future__ import annotations

from rrps.core.lazy import lazy_module

__all__ = ["second_order"]

jax = lazy_module("jax")


def second_order(f, x, xd, xdd):
    """f, its first and second time derivatives along x(t) (forward mode)."""

    def first(y):
        return jax.jvp(f, (y,), (xd,))[1]

    c, cd = jax.jvp(f, (x,), (xd,))
    cdd = jax.jvp(first, (x,), (xd,))[1] + jax.jvp(f, (x,), (xdd,))[1]
    return c, cd, cdd
