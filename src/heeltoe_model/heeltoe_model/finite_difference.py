"""Finite-difference operators on a (possibly non-uniform) time grid, with resting ends.

The planner's three-mass BVP (:mod:`heeltoe_planner.three_mass`, thesis eq. 3.15-3.24) is
discretised with :func:`second_difference`; the planner and the controller differentiate the
planned trunk path with the same operators so that their velocities and accelerations agree.
Both assume the robot rests before and after the samples (zero-velocity ghost samples).
"""

from __future__ import annotations

import numpy as np


def _steps(t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """x as floats, the steps h_k = t_{k+1} - t_k (N-1,) and, for the interior samples, the steps
    to the left and right neighbours shaped (N-2, 1, ...) to broadcast over x's columns."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    h1 = np.diff(t)
    hl = h1[:-1].reshape((-1,) + (1,) * (x.ndim - 1))
    hr = h1[1:].reshape((-1,) + (1,) * (x.ndim - 1))
    return x, h1, hl, hr


def second_difference(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The exact discrete second derivative used by the BVP (interior samples), zero-velocity
    ghost samples at both ends (``x_{-1} = x_0``, ``x_N = x_{N-1}``) [unit/s²].  x: (N,) or (N, K)."""
    x, h1, hl, hr = _steps(t, x)
    out = np.empty_like(x)
    out[1:-1] = 2.0 * ((x[2:] - x[1:-1]) / hr - (x[1:-1] - x[:-2]) / hl) / (hl + hr)
    out[0] = (x[1] - x[0]) / h1[0] ** 2
    out[-1] = (x[-2] - x[-1]) / h1[-1] ** 2
    return out


def first_difference(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Second-order central first derivative on a (possibly non-uniform) grid; the end samples
    use the resting ghost samples (so they are ``(x_1 - x_0)/(2 h)``-like, zero at rest)."""
    x, h1, hl, hr = _steps(t, x)
    out = np.empty_like(x)
    out[1:-1] = (hl * hl * x[2:] + (hr * hr - hl * hl) * x[1:-1] - hr * hr * x[:-2]) / (hl * hr * (hl + hr))
    out[0] = (x[1] - x[0]) / (2.0 * h1[0])
    out[-1] = (x[-1] - x[-2]) / (2.0 * h1[-1])
    return out
