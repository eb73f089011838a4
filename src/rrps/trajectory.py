"""Motions x(t) for the dynamics: sampled motions and simple polynomial time laws.

A motion is a callable ``traj(t) -> (x, xd, xdd)`` for an array of times t (s), each of
shape (len(t), 3) (rad, or m for Config III's z).
"""

from __future__ import annotations

import numpy as np

__all__ = ["hermite_motion", "rest_to_rest"]


def hermite_motion(t, x, xd, xdd):
    """The C^2 motion through samples of position, velocity and acceleration: on each
    interval the quintic Hermite polynomial matching all six values. Exact at the samples.
    Times outside [t_0, t_N] are clamped. Returns ``traj``."""
    t = np.asarray(t, float)
    x, xd, xdd = (np.asarray(a, float) for a in (x, xd, xdd))

    def traj(tt):
        tt = np.clip(np.asarray(tt, float), t[0], t[-1])
        k = np.clip(np.searchsorted(t, tt, side="right") - 1, 0, len(t) - 2)
        h = (t[k + 1] - t[k])[:, None]
        s = ((tt - t[k])[:, None]) / h
        p0, v0, a0 = x[k], xd[k] * h, xdd[k] * h * h
        p1, v1, a1 = x[k + 1], xd[k + 1] * h, xdd[k + 1] * h * h
        # quintic Hermite basis on [0, 1]: value, first and second derivative in s
        s2, s3, s4, s5 = s * s, s ** 3, s ** 4, s ** 5
        H = [1 - 10 * s3 + 15 * s4 - 6 * s5, s - 6 * s3 + 8 * s4 - 3 * s5,
             0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5, 10 * s3 - 15 * s4 + 6 * s5,
             -4 * s3 + 7 * s4 - 3 * s5, 0.5 * s3 - s4 + 0.5 * s5]
        dH = [-30 * s2 + 60 * s3 - 30 * s4, 1 - 18 * s2 + 32 * s3 - 15 * s4,
              s - 4.5 * s2 + 6 * s3 - 2.5 * s4, 30 * s2 - 60 * s3 + 30 * s4,
              -12 * s2 + 28 * s3 - 15 * s4, 1.5 * s2 - 4 * s3 + 2.5 * s4]
        ddH = [-60 * s + 180 * s2 - 120 * s3, -36 * s + 96 * s2 - 60 * s3,
               1 - 9 * s + 18 * s2 - 10 * s3, 60 * s - 180 * s2 + 120 * s3,
               -24 * s + 84 * s2 - 60 * s3, 3 * s - 12 * s2 + 10 * s3]
        coef = (p0, v0, a0, p1, v1, a1)
        pos = sum(b * c for b, c in zip(H, coef))
        vel = sum(b * c for b, c in zip(dH, coef)) / h
        acc = sum(b * c for b, c in zip(ddH, coef)) / (h * h)
        return pos, vel, acc

    return traj


def rest_to_rest(x0, x1, t_f: float):
    """Quintic rest-to-rest motion from x0 to x1 in t_f s (zero velocity and acceleration
    at both ends): the time law rrps uses for the paper's paths before any crossing
    condition is imposed (Figs. 7, 8a-10a, 17a). Returns ``traj``."""
    x0, x1 = np.asarray(x0, float), np.asarray(x1, float)
    d = x1 - x0

    def traj(t):
        s = np.clip(np.asarray(t, float) / t_f, 0.0, 1.0)[:, None]
        pos = x0 + d * (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5)
        vel = d * (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / t_f
        acc = d * (60 * s - 180 * s ** 2 + 120 * s ** 3) / t_f ** 2
        return pos, vel, acc

    return traj
