"""The small parts of the controller tick, against closed forms: the trunk pose of step 2 (odometry,
or kinematics + IMU: the planned support sole at its planned pose), the fall check, the command
check, the held and tick outputs, and the ankle poses of step 3."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from heeltoe_controller.controller_output import TrunkCommand, held_output, tick_output
from heeltoe_controller.observation_check import command_is_finite, fall_reason
from heeltoe_controller.trunk_pose import trunk_pose
from heeltoe_controller.zmp_measurement import ankle_poses
from heeltoe_model.rotations import rotation_matrix_from_quat
from heeltoe_msgs_py.types import JointCommand


def _obs(q: np.ndarray) -> SimpleNamespace:
    half = math.sin(0.1)
    return SimpleNamespace(
        q=q,
        base_orientation=np.array([0.0, 0.0, half, math.cos(0.1)]),
        base_position=np.array([0.3, -0.1, 0.52]),
        imu_orientation=np.array([half, 0.0, 0.0, math.cos(0.1)]),
    )


def _fk(side: str, q6: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A stand-in leg FK: the sole 0.5 m below the hip, offset sideways by the side and by q6[0]."""
    y = 0.05 if side == "l_" else -0.05
    return np.eye(3), np.array([q6[0], y, -0.5])


def test_trunk_pose_from_odometry_is_the_ground_truth() -> None:
    """'odom': R from the base quaternion, p the base position."""
    obs = _obs(np.zeros(12))
    R, p = trunk_pose(obs, "odom", _fk, None, 0, 0.1)
    np.testing.assert_array_equal(R, rotation_matrix_from_quat(obs.base_orientation))
    np.testing.assert_array_equal(p, obs.base_position)


def test_trunk_pose_from_kinematics_puts_the_support_sole_at_its_planned_pose() -> None:
    """'kinematics': R from the IMU, p = p_sole,plan - R leg_fk(q)_p for the planned support foot."""
    q = np.zeros(12)
    q[6] = 0.02  # the right leg
    grid = SimpleNamespace(size=3, support=np.array([0, 1, 1]), sole_p=np.arange(18.0).reshape(3, 2, 3) * 0.01)
    obs = _obs(q)
    R, p = trunk_pose(obs, "kinematics", _fk, grid, 7, 0.1)
    R_imu = rotation_matrix_from_quat(obs.imu_orientation)
    np.testing.assert_array_equal(R, R_imu)
    np.testing.assert_allclose(R @ _fk("r_", q[6:])[1] + p, grid.sole_p[2, 1], atol=1e-15)
    _, p0 = trunk_pose(obs, "kinematics", _fk, None, 0, 0.1)
    np.testing.assert_allclose(R @ _fk("l_", q[:6])[1] + p0, [0.0, 0.05, 0.0], atol=1e-15)


def test_fall_reason_names_tilt_or_height_against_the_limit() -> None:
    """Tilt acos(R_zz) beyond fall_tilt or height below fall_height is a fall, with the numbers."""
    upright = np.eye(3)
    assert fall_reason(upright, np.array([0.0, 0.0, 0.5]), 0.5, 0.3) is None
    c, s = math.cos(0.6), math.sin(0.6)
    tilted = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    why = fall_reason(tilted, np.array([0.0, 0.0, 0.5]), 0.5, 0.3)
    assert why is not None and "tilt 34.4 deg > 28.6 deg" in why
    low = fall_reason(upright, np.array([0.0, 0.0, 0.2]), 0.5, 0.3)
    assert low == "trunk height 0.200 m < 0.3 m"


def test_command_is_finite() -> None:
    """Any NaN or ±inf in positions or velocities makes a command not finite."""
    ok = JointCommand(np.zeros(12), np.ones(12))
    assert command_is_finite(ok)
    for bad in (np.nan, np.inf, -np.inf):
        pos = np.zeros(12)
        pos[3] = bad
        assert not command_is_finite(JointCommand(pos, np.zeros(12)))
        assert not command_is_finite(JointCommand(np.zeros(12), np.full(12, bad)))
    with np.errstate(over="ignore"):  # a sum that overflows, yet every element finite
        assert command_is_finite(JointCommand(np.full(12, 1e308), np.zeros(12)))


def test_held_and_tick_outputs() -> None:
    """A held output keeps the last reference, trunk command and tick (before any: the first
    sample's ZMP, tick -1); a tick output's ZMP error is measured - reference."""
    cmd = JointCommand(np.zeros(12), np.zeros(12))
    first = held_output(cmd, None, np.array([0.1, 0.2]), "FAULT", "stale")
    assert first.tick == -1 and first.note == "stale" and first.zmp_measured is None
    np.testing.assert_array_equal(first.zmp_reference, [0.1, 0.2])
    trunk = TrunkCommand(np.ones(3), np.zeros(3), np.zeros(2))
    out = tick_output(cmd, np.array([0.3, 0.1]), np.array([0.25, 0.0]), np.zeros(2), "WALKING", trunk, 4, np.ones(3))
    np.testing.assert_allclose(out.zmp_error, [0.05, 0.1])
    assert tick_output(cmd, None, np.zeros(2), np.zeros(2), "IDLE", trunk, -1, np.ones(3)).zmp_error is None
    held = held_output(cmd, out, np.zeros(2), "FALLEN", "fell")
    assert held.tick == 4 and held.trunk_command is trunk and held.state == "FALLEN"


def test_ankle_poses_lift_the_sole_by_the_ankle_height_along_its_z() -> None:
    """p_ankle = R_base p_sole + p_base + h R_sole z; R_ankle = R_base R_sole."""
    c, s = math.cos(0.3), math.sin(0.3)
    R_base = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    poses = ankle_poses(_fk, np.zeros(12), R_base, np.array([1.0, 2.0, 0.6]), 0.08)
    for side, y in (("l_", 0.05), ("r_", -0.05)):
        R, p = poses[side]
        np.testing.assert_array_equal(R, R_base)
        np.testing.assert_allclose(p, R_base @ [0.0, y, -0.5] + [1.0, 2.0, 0.6] + [0.0, 0.0, 0.08], atol=1e-15)
    flat = ankle_poses(_fk, np.zeros(12), np.eye(3), np.zeros(3), 0.0)
    assert flat["l_"][1] == pytest.approx([0.0, 0.05, -0.5])
