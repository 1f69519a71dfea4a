"""Malformed commands for the online-walking fuzz (issue #14, "bad input"): ROS-free values.

``walk.py --garbage-at T`` publishes each of these on ``/cmd_vel`` and ``/goal_pose`` at sim
time T while the robot walks; the planner must drop every one (counted in ``/diagnostics`` as
``cmd_vel_dropped`` and ``goals_refused``) and the walk must go on as if they never came.

A stale command is deliberately not in the set: one older than ``cmd_vel_timeout`` is a valid
message that counts as zero (the robot comes to rest), not a dropped one.
"""

from __future__ import annotations

import math

# (v_x, v_y, ω_z, stamp offset [s] from the sim time): each is dropped by
# heeltoe_planner.commands.command_velocity
BAD_CMD_VELS: tuple[tuple[float, float, float, float], ...] = (
    (math.nan, 0.0, 0.0, 0.0),  # not finite
    (0.0, 0.0, math.inf, 0.0),  # not finite
    (0.0, 1e3, 0.0, 0.0),  # beyond MAX_SPEED
    (-1e9, 0.0, 1e9, 0.0),  # beyond MAX_SPEED
    (0.1, 0.0, 0.0, 100.0),  # stamped 100 s in the future (it would never go stale)
)

# (frame_id, position (x, y, z), quaternion (x, y, z, w)): each is refused by
# heeltoe_planner.commands.goal_from_pose
BAD_GOALS: tuple[tuple[str, tuple[float, float, float], tuple[float, float, float, float]], ...] = (
    ("odom", (math.nan, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),  # not finite
    ("odom", (1.0, math.inf, 0.0), (0.0, 0.0, 0.0, 1.0)),  # not finite
    ("map", (1.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),  # another frame
    ("odom", (1.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)),  # not a unit quaternion
    ("odom", (1.0, 0.0, 0.0), (math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5))),  # tilted (roll 90°)
    ("odom", (1e9, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),  # out of reach
)

__all__ = ["BAD_CMD_VELS", "BAD_GOALS"]
