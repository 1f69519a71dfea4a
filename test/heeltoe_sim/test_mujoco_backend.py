"""The MuJoCo backend (issue #16), no ROS: the same robot and sensor conventions as PyBullet's
(standing: the feet carry M g, the ZMP / ankle moments agree with PyBullet's within 1 N m, four
corner contacts per foot, the trunk stays put, the contacts sink like Bullet's per-point spring:
the impedance's closed form), pushes move the trunk, bad engines are refused."""

from __future__ import annotations

import dataclasses
import math
import os

import numpy as np
import pytest

pytest.importorskip("mujoco")

import heeltoe_sim.mujoco_backend as MB  # noqa: E402
from heeltoe_model.robot import GRAVITY, load_robot  # noqa: E402
from heeltoe_msgs_py.contract import JOINT_NAMES  # noqa: E402
from heeltoe_msgs_py.types import JointCommand  # noqa: E402
from heeltoe_sim.backend import PyBulletBackend, SimError  # noqa: E402
from heeltoe_sim.backend_base import CONTACT_STIFFNESS  # noqa: E402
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


def test_contact_impedance_gives_bullets_static_stiffness(robot):
    """The solimp d of the contact: (1 - d) (ω timeconst dampratio)² = 1 with Bullet's per-point
    ω = sqrt(k_c / m_c) -- 0.9 at the defaults (ζ = 3.16); an under-damped mapping takes the floor."""
    with MuJoCoBackend(robot) as sim:
        m_c = robot.total_mass / 8
        wtd = math.sqrt(sim.contact_stiffness / m_c) * sim.solref[0] * sim.solref[1]
        assert sim.solimp[0] == sim.solimp[1] == pytest.approx(1.0 - 1.0 / wtd**2, rel=1e-12)
        assert sim.solimp[0] == pytest.approx(0.9, abs=1e-3)
    with MuJoCoBackend(robot, contact_stiffness=1e5, contact_damping=1e3) as soft:  # ζ = 0.5
        assert soft.solimp[0] == MB.SOLIMP_D_MIN


def test_standing_contacts_sink_as_bullets(robot):
    """Standing, the mean penetration of the 8 corner contacts is the per-point spring's
    M g / (8 k_c) within 25 % on both engines (MuJoCo 0.083, Bullet 0.108, closed form 0.098 mm;
    the earlier impedance (0.95, 0.99) sank 0.045 mm)."""
    import pybullet as p

    closed = robot.total_mass * GRAVITY / (8 * CONTACT_STIFFNESS)
    with MuJoCoBackend(robot) as sim:
        sim.reset()
        for _ in range(STAND_TICKS):
            sim.step(None)
        d = sim._data
        pen_mj = np.mean([-d.contact[i].dist for i in range(d.ncon)])
    with PyBulletBackend(robot) as sim:
        sim.reset()
        for _ in range(STAND_TICKS):
            sim.step(None)
        pen_pb = np.mean([-c[8] for c in p.getContactPoints(sim._body, sim._ground, physicsClientId=sim._cid)])
    assert pen_mj == pytest.approx(closed, rel=0.25), pen_mj
    assert pen_pb == pytest.approx(closed, rel=0.25), pen_pb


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


# ---- the effort-bounded servo (module docstring, "Servo") ---------------------------------------
KNEE = JOINT_NAMES.index("l_knee")


def _weak_knees(robot, effort: float):
    """``robot`` with both knees' effort limit set to ``effort`` [N m] (standing needs ~60)."""
    limits = dict(robot.joint_limits)
    limits["knee"] = dataclasses.replace(limits["knee"], effort=effort)
    return dataclasses.replace(robot, joint_limits=limits)


def _stand(robot, ticks: int = 40):
    with MuJoCoBackend(robot) as sim:
        obs = [sim.reset()] + [sim.step(None) for _ in range(ticks)]
        return obs, sim._effort.copy(), sim.stand_q.copy()


def test_effort_bound_holds_against_an_overload_and_the_joint_yields(robot, monkeypatch):
    """Knees of 30 N m under the ~60 N m standing load: every servo torque stays within its
    effort and the knees give way (they flex, the trunk sinks); an unbounded servo (the
    equality constraint alone) holds them at twice the limit."""
    weak = _weak_knees(robot, 30.0)
    obs, effort, stand_q = _stand(weak)
    tau = np.array([o.tau for o in obs])
    assert np.all(np.abs(tau) <= effort * (1.0 + 1e-9))
    assert np.max(np.abs(tau[:, KNEE])) == pytest.approx(30.0, rel=1e-9)  # saturated at the bound
    assert obs[-1].q[KNEE] - stand_q[KNEE] > 0.1  # the knee yields
    assert obs[-1].base_position[2] < obs[0].base_position[2] - 0.02

    monkeypatch.setattr(MB, "EFFORT_BOUND", False)
    obs_u, _, _ = _stand(weak)
    assert np.max(np.abs([o.tau[KNEE] for o in obs_u])) > 1.5 * 30.0
    assert abs(obs_u[-1].q[KNEE] - stand_q[KNEE]) < 0.01


def test_effort_bound_saturates_on_a_bad_command_and_recovers(robot):
    """A 0.3 rad knee step: the demand is far above 400 N m; the knee moves at the bound
    (no tick over it) and then tracks the command again (the constraint re-engages)."""
    with MuJoCoBackend(robot) as sim:
        sim.reset()
        q = sim.stand_command().position.copy()
        q[KNEE] += 0.3
        obs = [sim.step(JointCommand(q.copy(), np.zeros(12))) for _ in range(40)]
        effort = sim._effort
    tau = np.array([o.tau for o in obs])
    assert np.all(np.abs(tau) <= effort * (1.0 + 1e-9))
    assert abs(tau[0, KNEE]) == pytest.approx(effort[KNEE], rel=1e-9)
    assert obs[0].q[KNEE] - q[KNEE] < -0.25  # it yields: one tick at 400 N m
    assert np.all(np.abs(tau[-10:]) < effort)  # out of saturation
    assert abs(obs[-1].q[KNEE] - q[KNEE]) < 1e-3


def test_effort_bound_leaves_standing_bit_identical(robot, monkeypatch):
    """Below the bound the servo is today's equality constraint, bit for bit."""
    obs_b, _, _ = _stand(robot, 100)
    monkeypatch.setattr(MB, "EFFORT_BOUND", False)
    obs_u, _, _ = _stand(robot, 100)
    for a, b in zip(obs_b, obs_u, strict=True):
        np.testing.assert_array_equal(a.q, b.q)
        np.testing.assert_array_equal(a.tau, b.tau)
        np.testing.assert_array_equal(a.wrench_l.force, b.wrench_l.force)


@pytest.mark.slow
@pytest.mark.skipif(os.environ.get("HEELTOE_TEST_FAST") == "1", reason="a 12-step walk (~10 s): make test only")
def test_effort_bound_barely_touches_the_table_7_1_walk(monkeypatch):
    """The 12-step table 7.1 walk in process (bench_realism's MuJoCo nominal-noise cell): the
    bound clamps only a handful of the 17,300 physics steps (the hips, where the command jumps:
    the unbounded servo reached 2.5x effort there; 7 steps at CONTACT_DAMPRATIO 1.5, 9 at the
    shipped 2.25), |tau| <= effort on every physics step, and the figures are the shipped
    contact's (15.3 / 9.5 mm, 1.03 cm; 15.5 / 10.2 mm, 1.05 cm at dampratio 1.5) within
    0.3 mm / 0.1 cm."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
    import bench_realism as BR

    ratios: list[np.ndarray] = []
    orig = MB.MuJoCoBackend._physics_step

    def spy(self):
        orig(self)
        ratios.append(np.abs(self._tau) / self._effort)

    monkeypatch.setattr(MB.MuJoCoBackend, "_physics_step", spy)
    res = BR.walk_cell(BR.Cell(engine="mujoco"))
    r = np.array(ratios)
    assert res["walked"] == 1
    assert r.max() <= 1.0 + 1e-9
    assert 0 < int((r >= 1.0 - 1e-12).any(axis=1).sum()) < 0.001 * len(r)
    assert res["zmp_rms_x_mm"] == pytest.approx(15.3, abs=0.3)
    assert res["zmp_rms_y_mm"] == pytest.approx(9.5, abs=0.3)
    assert res["final_error_cm"] == pytest.approx(1.03, abs=0.1)
