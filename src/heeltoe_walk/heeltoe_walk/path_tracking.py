r"""Path tracking of online walks (issue #14): pure functions on planar poses, no ROS.

A planar pose is ``(x, y, ψ)`` [m, m, rad] in ``odom``.

* :func:`pose_error` -- position and heading error of a final pose against a goal:
  ``e_p = ‖(x, y) - (x_g, y_g)‖``, ``e_ψ = |wrap(ψ - ψ_g)|``.
* :func:`fit_circle` -- the least-squares (Kåsa) circle through planar points: minimise
  ``Σ (x_i² + y_i² + D x_i + E y_i + F)²`` (linear in D, E, F), centre ``(-D/2, -E/2)``,
  radius ``√(D²/4 + E²/4 - F)``.  Exact for points on a circle; for a walked circle the trunk
  sways left and right of it by a few cm each step, which averages out.
* :func:`integrate_cmd_vel` -- the commanded path of a ``/cmd_vel`` schedule: the unicycle /
  holonomic model ``ẋ = v_x cos ψ - v_y sin ψ``, ``ẏ = v_x sin ψ + v_y cos ψ``, ``ψ̇ = ω_z``
  (commands in base_link), integrated exactly per piece (constant twist: an arc).
* :func:`swept_yaw` -- the heading swept along a path (unwrapped), to tell a full circle.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def wrap(a: float) -> float:
    """Angle wrapped to (-π, π] [rad]."""
    return math.atan2(math.sin(a), math.cos(a))


def _pose(p: Sequence[float], what: str) -> tuple[float, float, float]:
    if len(p) != 3 or not all(math.isfinite(float(v)) for v in p):
        raise ValueError(f"{what} {tuple(p)} must be three finite numbers (x [m], y [m], yaw [rad])")
    return float(p[0]), float(p[1]), float(p[2])


def pose_error(final: Sequence[float], goal: Sequence[float]) -> tuple[float, float]:
    """(position error [m], |heading error| [rad]) of ``final`` against ``goal`` (module docstring)."""
    x, y, psi = _pose(final, "final pose")
    xg, yg, psig = _pose(goal, "goal pose")
    return math.hypot(x - xg, y - yg), abs(wrap(psi - psig))


def fit_circle(xy: np.ndarray | Sequence[Sequence[float]]) -> tuple[float, float, float, float]:
    """Least-squares circle (Kåsa fit, module docstring) through the rows of ``xy`` (N x 2, N ≥ 3):
    (centre x, centre y, radius, RMS radial residual) [m]."""
    p = np.asarray(xy, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3:
        raise ValueError(f"fit_circle needs N >= 3 points as an N x 2 array, got shape {p.shape}")
    if not np.isfinite(p).all():
        raise ValueError("fit_circle: the points must be finite")
    a = np.column_stack([p[:, 0], p[:, 1], np.ones(len(p))])
    b = -(p[:, 0] ** 2 + p[:, 1] ** 2)
    sol, _, rank, _ = np.linalg.lstsq(a, b, rcond=None)
    if rank < 3:
        raise ValueError("fit_circle: the points lie on no circle (collinear or coincident)")
    d, e, f = sol
    cx, cy = -0.5 * d, -0.5 * e
    r2 = cx * cx + cy * cy - f
    if not np.isfinite(r2) or r2 <= 0.0:
        raise ValueError("fit_circle: the points lie on no circle (collinear?)")
    r = math.sqrt(r2)
    resid = np.hypot(p[:, 0] - cx, p[:, 1] - cy) - r
    return float(cx), float(cy), r, float(np.sqrt(np.mean(resid**2)))


def swept_yaw(yaw: np.ndarray | Sequence[float]) -> float:
    """Heading swept from the first to the last sample, unwrapped [rad] (2π for a full left circle)."""
    y = np.unwrap(np.asarray(yaw, dtype=float))
    return float(y[-1] - y[0]) if len(y) else 0.0


def integrate_cmd_vel(
    schedule: Sequence[Sequence[float]], t_end: float, start: Sequence[float] = (0.0, 0.0, 0.0), dt: float = 0.05
) -> np.ndarray:
    """The commanded path of a ``/cmd_vel`` schedule ``[(t, v_x, v_y, ω_z), ...]`` (each command
    holds until the next; zero before the first), from ``start`` until ``t_end``: rows
    ``(t, x, y, ψ)`` every ``dt`` (and at each command time), the exact solution per constant
    piece (module docstring)."""
    if not (math.isfinite(t_end) and math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"integrate_cmd_vel: t_end {t_end} and dt {dt} must be finite, dt > 0")
    cmds = sorted((float(c[0]), float(c[1]), float(c[2]), float(c[3])) for c in schedule)
    for c in cmds:
        if not all(math.isfinite(v) for v in c):
            raise ValueError(f"integrate_cmd_vel: command {c} is not finite")
    x, y, psi = _pose(start, "start pose")
    t0 = min([0.0] + [c[0] for c in cmds])
    knots = sorted({t0, t_end, *[c[0] for c in cmds if c[0] < t_end], *np.arange(t0, t_end, dt).tolist()})
    out = [(t0, x, y, psi)]
    for ta, tb in zip(knots[:-1], knots[1:]):
        active = [c for c in cmds if c[0] <= ta + 1e-12]
        vx, vy, wz = active[-1][1:] if active else (0.0, 0.0, 0.0)
        h = tb - ta
        # the body-frame displacement of a constant twist over h, rotated into odom
        if abs(wz) < 1e-12:
            dx, dy = vx * h, vy * h
        else:
            s, c1 = math.sin(wz * h) / wz, (1.0 - math.cos(wz * h)) / wz
            dx, dy = s * vx - c1 * vy, c1 * vx + s * vy
        cs, sn = math.cos(psi), math.sin(psi)
        x, y, psi = x + cs * dx - sn * dy, y + sn * dx + cs * dy, psi + wz * h
        out.append((tb, x, y, psi))
    return np.asarray(out)


def goal_path(start: Sequence[float], goals: Sequence[Sequence[float]]) -> np.ndarray:
    """The commanded path of a goal sequence: the start, then each goal pose (rows x, y, ψ)."""
    rows = [_pose(start, "start pose")] + [_pose(g, "goal pose") for g in goals]
    return np.asarray(rows)
