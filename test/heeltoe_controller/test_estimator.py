"""The trunk state estimator (issue #16), ROS-free, against the PyBullet world's ground truth:
it starts where the sim's odom starts, and over a known standing period with the nominal sensor
noise its drift stays within the bounds stated below; quaternion helpers round-trip."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heeltoe_controller.estimator import TrunkEstimator, quat_from_rotation, so3_exp, so3_log
from heeltoe_msgs_py.conversions import rotation_matrix_from_quat
from heeltoe_msgs_py.robot import load_robot
from heeltoe_planner.kinematics import RobotKinematics
from heeltoe_sim.backend import PyBulletBackend
from heeltoe_sim.realism import SensorModel, SensorPipeline

STAND_S = 3.0
DRIFT_STANDING_M = 1e-3  # bound: 1 mm over 3 s of standing, nominal noise
ORIENTATION_STANDING_DEG = 0.1


def test_rotation_helpers_round_trip():
    rng = np.random.default_rng(0)
    for _ in range(50):
        rv = rng.normal(size=3) * 0.8
        R = so3_exp(rv)
        np.testing.assert_allclose(so3_log(R), rv, atol=1e-9)
        np.testing.assert_allclose(rotation_matrix_from_quat(quat_from_rotation(R)), R, atol=1e-9)


@pytest.mark.parametrize("noise", [0.0, 1.0])
def test_standing_drift_is_bounded(noise):
    robot = load_robot()
    fk = RobotKinematics(robot).geometry.fk
    with PyBulletBackend(robot) as sim:
        model = SensorModel.nominal(noise) if noise else SensorModel()
        pipe = SensorPipeline(model, sim.control_period)
        est = TrunkEstimator(robot, fk, sim.control_period)
        obs = pipe.reset(sim.reset())
        dp, dth = [], []
        for _ in range(int(round(STAND_S / sim.control_period))):
            R, p = est.update(obs)
            Rt = rotation_matrix_from_quat(obs.base_orientation)
            dp.append(np.linalg.norm(p - obs.base_position))
            dth.append(math.degrees(np.linalg.norm(so3_log(R.T @ Rt))))
            obs = pipe.apply(sim.step(None))
    # the estimator's odom starts where the sim's does (to the IMU orientation noise x 0.55 m)
    assert dp[0] < (2e-4 if noise == 0.0 else 1e-3), dp[0]
    assert max(dp) < DRIFT_STANDING_M, max(dp)
    assert max(dth) < ORIENTATION_STANDING_DEG, max(dth)


def test_reset_reinitialises():
    robot = load_robot()
    fk = RobotKinematics(robot).geometry.fk
    with PyBulletBackend(robot) as sim:
        est = TrunkEstimator(robot, fk, sim.control_period)
        obs = sim.reset()
        est.update(obs)
        est.p = est.p + 1.0  # corrupt the state
        est.reset()
        _, p = est.update(obs)
    assert np.linalg.norm(p - obs.base_position) < 2e-4


def test_bad_timing_is_refused():
    robot = load_robot()
    fk = RobotKinematics(robot).geometry.fk
    with pytest.raises(ValueError, match="dt"):
        TrunkEstimator(robot, fk, 0.0)
