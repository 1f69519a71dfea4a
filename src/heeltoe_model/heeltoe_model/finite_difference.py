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


class GridGradient:
    """``np.gradient(f, t, axis=..., edge_order=2)`` on a fixed grid ``t`` (N,), N >= 3, with the
    coefficients computed once: the same floating-point operations element for element as
    NumPy's (its uniform-spacing branch too), so the results are bit-identical; for the
    whole-body ZMP, which differentiates many motions on one grid.

    :meth:`rows` differentiates (K, N) arrays along their last axis (structure of arrays:
    contiguous rows), :meth:`columns` (N, K) or (N,) arrays along the first."""

    def __init__(self, t: np.ndarray) -> None:
        t = np.asarray(t, dtype=float)
        if t.ndim != 1 or t.size < 3:
            raise ValueError(f"t has shape {t.shape}; need (N,) with N >= 3")
        ax_dx = np.diff(t)
        self.n = t.size
        self.uniform = bool((ax_dx == ax_dx[0]).all())
        if self.uniform:
            dx = ax_dx[0]
            self._twice = 2.0 * dx
            self._head = (-1.5 / dx, 2.0 / dx, -0.5 / dx)
            self._tail = (0.5 / dx, -2.0 / dx, 1.5 / dx)
            return
        dx1, dx2 = ax_dx[0:-1], ax_dx[1:]
        self._abc = (-(dx2) / (dx1 * (dx1 + dx2)), (dx2 - dx1) / (dx1 * dx2), dx1 / (dx2 * (dx1 + dx2)))
        dx1, dx2 = ax_dx[0], ax_dx[1]
        self._head = (-(2.0 * dx1 + dx2) / (dx1 * (dx1 + dx2)), (dx1 + dx2) / (dx1 * dx2), -dx1 / (dx2 * (dx1 + dx2)))
        dx1, dx2 = ax_dx[-2], ax_dx[-1]
        self._tail = ((dx2) / (dx1 * (dx1 + dx2)), -(dx2 + dx1) / (dx1 * dx2), (2.0 * dx2 + dx1) / (dx2 * (dx1 + dx2)))

    def rows(self, f: np.ndarray) -> np.ndarray:
        """d f / d t of ``f`` (K, N) along its last axis."""
        if f.shape[-1] != self.n:
            raise ValueError(f"f has {f.shape[-1]} samples, the grid {self.n}")
        out = np.empty_like(f)
        if self.uniform:
            out[:, 1:-1] = (f[:, 2:] - f[:, :-2]) / self._twice
        else:
            a, b, c = self._abc
            out[:, 1:-1] = a * f[:, :-2] + b * f[:, 1:-1] + c * f[:, 2:]
        a0, b0, c0 = self._head
        out[:, 0] = a0 * f[:, 0] + b0 * f[:, 1] + c0 * f[:, 2]
        a1, b1, c1 = self._tail
        out[:, -1] = a1 * f[:, -3] + b1 * f[:, -2] + c1 * f[:, -1]
        return out

    def columns(self, f: np.ndarray) -> np.ndarray:
        """d f / d t of ``f`` (N,) or (N, K) along its first axis."""
        if f.shape[0] != self.n:
            raise ValueError(f"f has {f.shape[0]} samples, the grid {self.n}")
        out = np.empty_like(f)
        if self.uniform:
            out[1:-1] = (f[2:] - f[:-2]) / self._twice
        else:
            shape = (-1,) + (1,) * (f.ndim - 1)
            a, b, c = (x.reshape(shape) for x in self._abc)
            out[1:-1] = a * f[:-2] + b * f[1:-1] + c * f[2:]
        a0, b0, c0 = self._head
        out[0] = a0 * f[0] + b0 * f[1] + c0 * f[2]
        a1, b1, c1 = self._tail
        out[-1] = a1 * f[-3] + b1 * f[-2] + c1 * f[-1]
        return out
