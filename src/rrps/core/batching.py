"""Batching helpers shared by every mechanism's kernels."""

from __future__ import annotations

import numpy as np

__all__ = ["pad_rows"]


def pad_rows(a: np.ndarray, n: int) -> np.ndarray:
    """``a`` padded to ``n`` rows by repeating its last row.

    Parameters
    ----------
    a : ndarray, shape (m, ...)
        m >= 1 rows.
    n : int
        Rows wanted, n >= m (a kernel's batch size: one compiled shape serves any m).

    Returns
    -------
    ndarray, shape (n, ...)
    """
    if len(a) == n:
        return a
    return np.concatenate([a, np.repeat(a[-1:], n - len(a), axis=0)], axis=0)
