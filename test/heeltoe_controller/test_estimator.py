"""The trunk state estimator (issue #16), ROS-free, against the PyBullet world's ground truth:
it starts where the sim's odom starts, and over a known standing period with the nominal sensor
noise its drift stays within the bounds stated below; quaternion helpers round-trip; the ground
correction (``GROUND_TIME``) pulls a z error of a level, loaded stance back with the closed-form
decay ``(1 - dt / GROUND_TIME)^n`` and leaves a tilted stance alone."""

from __future__ import annotations

import math

import numpy as np
import pytest

import heeltoe_controller.estimator as estimator_module
from heeltoe_controller.estimator import TrunkEstimator, quat_from_rotation, so3_exp, so3_log
from heeltoe_model.kinematics import RobotKinematics
from heeltoe_model.robot import GRAVITY, load_robot, stand_pose
from heeltoe_model.rotations import rotation_matrix_from_quat
from heeltoe_msgs_py.types import Observation, Wrench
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


def _still_observation(robot, pitch: float = 0.0) -> Observation:
    """The stand pose, both feet loaded with M g / 2, nothing moving, the whole robot pitched by
    ``pitch`` (IMU orientation; gyro 0): a synthetic tick the estimator sees again and again."""
    q = stand_pose(robot, 0.55)
    half = Wrench(force=np.array([0.0, 0.0, 0.5 * robot.total_mass * GRAVITY]), torque=np.zeros(3))
    orn = np.array([0.0, math.sin(0.5 * pitch), 0.0, math.cos(0.5 * pitch)])
    z3 = np.zeros(3)
    return Observation(t=0.0, q=q, dq=np.zeros(12), tau=np.zeros(12), wrench_l=half, wrench_r=half,
                       imu_orientation=orn, imu_angular_velocity=z3, imu_linear_acceleration=np.array([0.0, 0.0, GRAVITY]),
                       base_position=z3, base_orientation=orn, base_linear_velocity=z3, base_angular_velocity=z3)


def _z_after(robot, obs: Observation, n: int, dz: float) -> tuple[float, float]:
    """(z at the start, z after n more ticks of ``obs``) with ``dz`` added to the estimate's z."""
    fk = RobotKinematics(robot).geometry.fk
    est = TrunkEstimator(robot, fk, 0.005)
    z0 = float(est.update(obs)[1][2])
    est._p3 = (est._p3[0], est._p3[1], est._p3[2] + dz)  # a z error, as a soft contact's sinking leaves one
    z = z0 + dz
    for k in range(n):
        obs = Observation(**{**obs.__dict__, "t": 0.005 * (k + 1)})
        z = float(est.update(obs)[1][2])
    return z0, z


def test_ground_correction_decays_a_z_error_in_closed_form():
    """Level soles, both loaded, nothing moves: the odometry alone keeps a 2 mm z error; the
    ground correction removes it as (1 - dt / GROUND_TIME)^n (to 1e-12 m)."""
    robot = load_robot()
    obs = _still_observation(robot)
    n, dz = 40, 2e-3
    z0, z = _z_after(robot, obs, n, dz)
    g = 0.005 / estimator_module.GROUND_TIME
    assert z - z0 == pytest.approx(dz * (1.0 - g) ** n, abs=1e-12)


def test_ground_correction_off_and_on_a_tilted_stance(monkeypatch):
    """GROUND_TIME None: the z error stays; a stance pitched beyond FLAT_PITCH is not corrected."""
    robot = load_robot()
    dz = 2e-3
    tilted = _still_observation(robot, pitch=2.0 * estimator_module.FLAT_PITCH)
    z0, z = _z_after(robot, tilted, 40, dz)
    assert z - z0 == pytest.approx(dz, abs=1e-12)
    monkeypatch.setattr(estimator_module, "GROUND_TIME", None)
    z0, z = _z_after(robot, _still_observation(robot), 40, dz)
    assert z - z0 == pytest.approx(dz, abs=1e-12)
