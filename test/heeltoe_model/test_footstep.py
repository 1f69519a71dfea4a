"""Tests of heeltoe_model.footstep: the sole rectangle and edges of a footstep in odom."""

from __future__ import annotations

import math

import numpy as np

from heeltoe_model.footstep import LEFT, Footstep
from heeltoe_model.robot import load_robot

ROBOT = load_robot()


def test_straight_footstep_corners_and_edges() -> None:
    """yaw = 0: heel at x + heel_offset = x - η l_f, toe at x + (1 - η) l_f, y ± u/2, CCW."""
    f = Footstep(0.4, 0.115, 0.0, LEFT)
    h, t, hw = 0.4 + ROBOT.heel_offset, 0.4 + ROBOT.toe_offset, 0.5 * ROBOT.foot_width
    np.testing.assert_allclose(f.corners(ROBOT), [[h, 0.115 - hw], [t, 0.115 - hw], [t, 0.115 + hw], [h, 0.115 + hw]])
    np.testing.assert_allclose(f.heel_edge(ROBOT), [[h, 0.115 - hw], [h, 0.115 + hw]])
    np.testing.assert_allclose(f.toe_edge(ROBOT), [[t, 0.115 - hw], [t, 0.115 + hw]])
    assert f.heel_x(ROBOT) == h and f.toe_x(ROBOT) == t
    assert math.isclose(t - h, ROBOT.foot_length)


def test_turned_footstep_rotates_about_the_sole_frame() -> None:
    """yaw = 90°: the foot points along +y; its toe centre is toe_offset ahead of (x, y) in y."""
    f = Footstep(1.0, 2.0, math.pi / 2, LEFT)
    np.testing.assert_allclose(f.to_world(np.array([[ROBOT.toe_offset, 0.0]])), [[1.0, 2.0 + ROBOT.toe_offset]], atol=1e-15)
    c = f.corners(ROBOT)
    area = 0.5 * np.sum(c[:, 0] * np.roll(c[:, 1], -1) - np.roll(c[:, 0], -1) * c[:, 1])
    assert math.isclose(area, ROBOT.foot_length * ROBOT.foot_width)  # CCW: positive area
