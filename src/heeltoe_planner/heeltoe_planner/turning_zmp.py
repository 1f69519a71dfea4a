"""The reference ZMP of a footstep list with yaw (eq. 3.14's via points in each foot's frame).

In SS the ZMP rolls from the support foot's heel to its toe (or its centre when the next DS does
not roll) on a line ``ZMP_INSET`` inside the foot's inner edge; in DS it crosses from the rear
foot's last via point to the front foot's heel.  Every segment is the half-cosine of eq.
(3.15)-(3.17) with zero end slopes, applied to the 2-D point, so the ZMP is C¹ and stays inside
the convex support polygons (eq. 3.4-3.13) that hold the via points.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from heeltoe_model.footstep import LEFT, RIGHT, Footstep
from heeltoe_model.robot import RobotParams
from heeltoe_planner.gait import Gait
from heeltoe_planner.transition import TransitionSolution
from heeltoe_planner.turning_gait import _sigma

ZMP_INSET = 0.03  # [m] via points this far inside the foot's inner edge (eq. 3.14's m)


def via_point(foot: Footstep, robot: RobotParams, where: str, inset: float = ZMP_INSET) -> np.ndarray:
    """Eq. (3.14)'s via point on ``foot`` in odom (2,): at its heel edge, toe edge or under the
    ankle ('heel' | 'toe' | 'centre'), ``inset`` inside the inner edge (toward the other foot)."""
    xi = {"heel": robot.heel_offset, "toe": robot.toe_offset, "centre": 0.0}[where]
    lat = -_sigma(foot.side) * (0.5 * robot.foot_width - inset)
    return foot.to_world(np.array([[xi, lat]]))[0]


@dataclass(frozen=True, eq=False)
class FootstepZmp:
    """Piecewise half-cosine reference ZMP (eq. 3.15-3.17 with ẋ_a = 0, in 2-D) of a footstep gait.

    ends (P, 2, 2): per phase its start and end point [m]; evaluate / derivative /
    second_derivative like :class:`heeltoe_planner.zmp_trajectory.ZmpTrajectory`."""

    gait: Gait
    ends: np.ndarray
    corrected_segments: tuple[int, ...] = ()

    def _eval(self, t: np.ndarray | float, order: int) -> np.ndarray:
        t_arr = np.atleast_1d(np.asarray(t, dtype=float))
        idx = np.atleast_1d(np.asarray(self.gait.phase_index(t_arr)))
        t0, t1 = self.gait.boundaries[idx], self.gait.boundaries[idx + 1]
        T = t1 - t0
        w = math.pi / T
        arg = np.clip(t_arr - t0, 0.0, T) * w
        a, b = self.ends[idx, 0], self.ends[idx, 1]
        if order == 0:
            f = 0.5 * (1.0 - np.cos(arg))
        elif order == 1:
            f = 0.5 * w * np.sin(arg)
        else:
            f = 0.5 * w * w * np.cos(arg)
        out: np.ndarray = (a if order == 0 else 0.0) + (b - a) * f[:, None]
        return out

    def evaluate(self, t: np.ndarray | float) -> np.ndarray:
        return self._eval(t, 0)

    def derivative(self, t: np.ndarray | float) -> np.ndarray:
        return self._eval(t, 1)

    def second_derivative(self, t: np.ndarray | float) -> np.ndarray:
        return self._eval(t, 2)


def footstep_zmp(gait: Gait, rolling: Mapping[int, TransitionSolution]) -> FootstepZmp:
    """The reference ZMP of a footstep gait (module docstring)."""
    robot = gait.robot
    phases = gait.phases
    ends = np.zeros((len(phases), 2, 2))
    first, last = phases[0].feet, phases[-1].feet
    mid0 = 0.5 * np.array([first[LEFT].x + first[RIGHT].x, first[LEFT].y + first[RIGHT].y])
    mid1 = 0.5 * np.array([last[LEFT].x + last[RIGHT].x, last[LEFT].y + last[RIGHT].y])
    # SS via points first
    ss_pts: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for ph in phases:
        if ph.kind != "ss":
            continue
        foot = ph.support_foot
        assert foot is not None
        nxt = ph.index + 1
        p1 = via_point(foot, robot, "toe" if nxt in rolling else "centre")
        ss_pts[ph.index] = (via_point(foot, robot, "heel"), p1)
    for ph in phases:
        i = ph.index
        if ph.kind == "start":
            ends[i] = (mid0, ss_pts[i + 1][0])
        elif ph.kind == "ss":
            ends[i] = ss_pts[i]
        elif ph.kind == "ds":
            assert ph.front is not None
            b = ss_pts[i + 1][0] if i + 1 in ss_pts else via_point(ph.front, robot, "heel")
            ends[i] = (ss_pts[i - 1][1], b)
        else:
            ends[i] = (ends[i - 1, 1], mid1)
    return FootstepZmp(gait, ends)
