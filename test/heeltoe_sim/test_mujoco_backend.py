"""The MuJoCo backend (issue #16), no ROS: the same robot and sensor conventions as PyBullet's
(standing: the feet carry M g, the ZMP / ankle moments agree with PyBullet's within 1 N m, four
corner contacts per foot, the trunk stays put), pushes move the trunk, bad engines are refused."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

from heeltoe_msgs_py.robot import GRAVITY, load_robot  # noqa: E402
from heeltoe_sim.backend import PyBulletBackend, SimError  # noqa: E402
from heeltoe_sim.engines import check_engine, make_backend  # noqa: E402
from heeltoe_sim.mujoco_backend import MuJoCoBackend  # noqa: E402

STAND_TICKS = 200  # 1 s


@pytest.fixture(scope="module")
def robot():
    return load_robot()


@pytest.fixture(scope="module")
def standing(robot):
    with MuJoCoBackend(robot) as sim:
        obs = [sim.reset()]
        for _ in range(STAND_TICKS):
            obs.append(sim.step(None))
    return obs


def test_standing_feet_carry_the_weight(standing, robot):
    for o in standing[100:]:
        fz = o.wrench_l.force[2] + o.wrench_r.force[2]
        assert fz == pytest.approx(robot.total_mass * GRAVITY, rel=0.01)
        assert o.wrench_l.force[2] == pytest.approx(o.wrench_r.force[2], rel=0.02)


def test_standing_trunk_stays_put_and_imu_reads_g(standing):
    p0 = standing[0].base_position
    assert np.max(np.abs(standing[-1].base_position - p0)) < 1e-4
    np.testing.assert_allclose(standing[-1].imu_linear_acceleration, [0.0, 0.0, GRAVITY], atol=0.05)


def test_standing_four_corner_contacts_per_foot(standing):
    for side in ("l_", "r_"):
        assert len(standing[-1].contact_points[side]) == 4


def test_ankle_moments_agree_with_pybullet(standing, robot):
    with PyBulletBackend(robot) as sim:
        sim.reset()
        for _ in range(STAND_TICKS):
            ob = sim.step(None)
    om = standing[-1]
    np.testing.assert_allclose(om.wrench_l.torque, ob.wrench_l.torque, atol=1.0)
    # the normal load agrees; the lateral (internal, closed-chain) friction forces differ: Bullet's
    # friction anchors hold ~10-16 N between the feet, MuJoCo's soft friction relaxes them
    assert om.wrench_r.force[2] == pytest.approx(ob.wrench_r.force[2], abs=2.0)


def test_push_moves_trunk_forward(robot):
    with MuJoCoBackend(robot) as sim:
        o0 = sim.reset()
        sim.push([150.0, 0.0, 0.0], 0.1)
        for _ in range(20):
            o = sim.step(None)
    assert o.base_position[0] - o0.base_position[0] > 1e-3


def test_two_runs_are_identical(robot):
    def run():
        with MuJoCoBackend(robot) as sim:
            sim.reset()
            cmd = sim.stand_command()
            q = cmd.position.copy()
            out = []
            for k in range(40):
                q[3] = cmd.position[3] + 0.05 * np.sin(0.1 * k)
                out.append(sim.step(type(cmd)(q.copy(), np.zeros(12))).q)
            return np.array(out)

    np.testing.assert_array_equal(run(), run())


def test_factory_and_bad_engine(robot):
    assert isinstance(make_backend("mujoco", robot), MuJoCoBackend)
    assert isinstance(make_backend("pybullet", robot), PyBulletBackend)
    with pytest.raises(SimError, match="physics_engine"):
        check_engine("ode")
