"""Leg inverse kinematics (thesis 6.4): analytic, numerical and sampling-based solvers.

Every solver maps a desired pose ``(R, p)`` of the ``<side>sole`` frame relative to
``base_link`` (R: 3x3 rotation, p: position [m]) to the six joints of that leg
``[hip_yaw, hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll]`` [rad] and raises
:class:`IKError` (naming the target and why) when the pose is unreachable:

* :class:`AnalyticLegIK` (6.4.2) -- closed form, the robot's three hip axes meet at the hip
  point and its two ankle axes at the ankle point (a Pieper-type 6R chain).  Fast (pure
  ``math``), exact to rounding; the controller calls it for both legs every tick.
* :class:`NumericalLegIK` (6.4.1) -- Pinocchio damped least squares on the SE(3) error with
  random restarts (the role TRAC-IK has in the thesis).
* :class:`SamplingLegIK` (6.4.3, Algorithm 1) -- a database of seeded joint-space samples
  binned into fixed-resolution position cells, with a 6-D kD-tree (position + modified
  Rodrigues parameters, eq. 6.10-6.11, weighted per eq. 6.7) inside each cell.

:func:`make_ik` builds one by name (``analytic | numerical | sampling``, the planner's
``ik_method`` parameter); :func:`walking_like_targets` draws seeded walk-like sole targets.

The orientation distances of 6.4.3 are module functions: :func:`quaternion_log_distance`
(eq. 6.8), :func:`quaternion_inner_distance` (eq. 6.9) and :func:`se3_distance` (eq. 6.7).

This module is the entry point and re-exports one module per concept: ``ik_common`` (the
:class:`LegIK` interface, :class:`IKError`, target checks and mirroring), ``ik_orientation``
(eq. 6.7-6.11), ``ik_analytic`` (6.4.2), ``ik_numerical`` (6.4.1) and ``ik_sampling`` (6.4.3).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from heeltoe_model.ik_analytic import AnalyticLegIK
from heeltoe_model.ik_common import IK_METHODS, IKError, LegIK, _check_side
from heeltoe_model.ik_numerical import NumericalLegIK
from heeltoe_model.ik_orientation import (
    mrp_from_quat,
    quat_from_mrp,
    quaternion_chordal_distance,
    quaternion_inner_distance,
    quaternion_log_distance,
    se3_distance,
)
from heeltoe_model.ik_sampling import SamplingLegIK, SamplingSettings, clear_memory_cache
from heeltoe_model.robot import RobotParams
from heeltoe_model.rotations import rot_y_many


def make_ik(method: str, robot: RobotParams, **options: Any) -> LegIK:
    """The leg IK solver named ``method`` (``analytic`` | ``numerical`` | ``sampling``).

    ``options`` go to the solver's constructor (e.g. ``saturate=True`` for analytic,
    ``refine=False`` or ``settings=SamplingSettings(...)`` for sampling).  Sampling refines by
    default (``refine=True``): the thesis (6.4.3) uses the database answer as the initial guess
    of a numerical solve; the raw answer is up to a cell diagonal (35 mm) and ~0.3 rad off.
    """
    if method == "analytic":
        return AnalyticLegIK(robot, **options)
    if method == "numerical":
        return NumericalLegIK(robot, **options)
    if method == "sampling":
        options.setdefault("refine", True)  # the thesis: the database answer is the initial guess
        return SamplingLegIK(robot, **options)
    raise IKError(f"ik method {method!r} must be one of {IK_METHODS}")


def walking_like_targets(
    robot: RobotParams, side: str, n: int, seed: int = 0, lateral: float = 0.02
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` seeded sole targets (R (n,3,3), p (n,3)) in base_link like those of a walk.

    Hip (base_link) height h ∈ [0.5, 0.65] m above the ground; foot under, ahead of or behind
    the hip (x ∈ [-0.3, 0.3] m), ``lateral`` [m] of sideways offset at most; foot pitch
    ∈ [-40°, 40°] (toe up / heel up) resting on its heel or toe edge (so the ankle rises by
    ``-heel_offset sin|θ|`` or ``toe_offset sin θ``), plus a swing lift ∈ [0, 0.05] m.  Only
    poses the analytic IK reaches with the knee bent by at least 0.05 rad are kept.
    """
    _check_side(side)
    rng = np.random.default_rng(seed)
    ik = AnalyticLegIK(robot)
    hip = robot.hip_offsets[side]
    Rs: list[np.ndarray] = []
    ps: list[np.ndarray] = []
    while sum(len(x) for x in ps) < n:
        m = 2 * n
        h = rng.uniform(0.5, 0.65, m)
        x = rng.uniform(-0.3, 0.3, m)
        y = rng.uniform(-lateral, lateral, m)
        pitch = rng.uniform(-math.radians(40.0), math.radians(40.0), m)
        edge = np.where(pitch < 0.0, robot.heel_offset, robot.toe_offset)
        lift = np.sin(pitch) * edge + rng.uniform(0.0, 0.05, m)
        R = rot_y_many(pitch)
        p = np.stack([hip[0] + x, hip[1] + y, -h + lift], axis=1)
        ok = np.zeros(m, dtype=bool)
        for k in range(m):
            try:
                q = ik.solve(side, R[k], p[k])
                ok[k] = q[3] > 0.05
            except IKError:
                pass
        Rs.append(R[ok])
        ps.append(p[ok])
    return np.concatenate(Rs)[:n], np.concatenate(ps)[:n]


__all__ = [
    "IK_METHODS",
    "IKError",
    "LegIK",
    "AnalyticLegIK",
    "NumericalLegIK",
    "SamplingLegIK",
    "SamplingSettings",
    "make_ik",
    "clear_memory_cache",
    "mrp_from_quat",
    "quat_from_mrp",
    "quaternion_log_distance",
    "quaternion_inner_distance",
    "quaternion_chordal_distance",
    "se3_distance",
    "walking_like_targets",
]
