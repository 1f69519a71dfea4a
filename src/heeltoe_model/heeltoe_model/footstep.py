"""Footsteps: the planar pose of a sole frame in ``odom`` and the sole's corners and edges.

A :class:`Footstep` (x, y [m], yaw [rad], side ``LEFT`` = ``"l_"`` or ``RIGHT`` = ``"r_"``) is the
sole frame ``<side>sole``, i.e. the ankle point on the ground; the heel edge lies at
``heel_offset = -η l_f`` and the toe edge at ``toe_offset = (1 - η) l_f`` along the foot
(thesis table 6.1; :class:`heeltoe_model.robot.RobotParams`), the sole is ``u`` wide.  The
planner's gait (:mod:`heeltoe_planner.gait`, eq. 3.1-3.3) and the controller's step adjustment
both place feet with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from heeltoe_model.robot import RobotParams

LEFT = "l_"
RIGHT = "r_"


@dataclass(frozen=True)
class Footstep:
    """Planar pose of a sole frame (``<side>sole``) in ``odom``.

    x, y [m]; yaw [rad] about +z (0 for straight walking, kept so turning can come later);
    side 'l_' or 'r_'.
    """

    x: float
    y: float
    yaw: float
    side: str

    def to_world(self, local_xy: np.ndarray) -> np.ndarray:
        """Points given in the sole frame (x forward along the foot, y left) -> odom, shape (K, 2)."""
        pts = np.atleast_2d(np.asarray(local_xy, dtype=float))
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.column_stack((self.x + c * pts[:, 0] - s * pts[:, 1], self.y + s * pts[:, 0] + c * pts[:, 1]))

    def corners(self, robot: RobotParams) -> np.ndarray:
        """The sole rectangle l_f x u in odom, CCW from the heel-right corner, shape (4, 2) [m]."""
        h, t, hw = robot.heel_offset, robot.toe_offset, 0.5 * robot.foot_width
        return self.to_world(np.array([[h, -hw], [t, -hw], [t, hw], [h, hw]]))

    def heel_edge(self, robot: RobotParams) -> np.ndarray:
        """The heel edge segment (right end, left end), shape (2, 2) [m]."""
        hw = 0.5 * robot.foot_width
        return self.to_world(np.array([[robot.heel_offset, -hw], [robot.heel_offset, hw]]))

    def toe_edge(self, robot: RobotParams) -> np.ndarray:
        """The toe edge segment (right end, left end), shape (2, 2) [m]."""
        hw = 0.5 * robot.foot_width
        return self.to_world(np.array([[robot.toe_offset, -hw], [robot.toe_offset, hw]]))

    def heel_x(self, robot: RobotParams) -> float:
        """x of the heel edge centre [m] (straight walking: x - η l_f)."""
        return self.x + math.cos(self.yaw) * robot.heel_offset

    def toe_x(self, robot: RobotParams) -> float:
        """x of the toe edge centre [m] (straight walking: x + (1 - η) l_f)."""
        return self.x + math.cos(self.yaw) * robot.toe_offset
