"""Controller core, beyond the thesis: the IDLE approach, the plan's whole-body ZMP model, foot
force difference control and swing foot feedback (the parts that made the PyBullet walk track)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from heeltoe_controller.controller import ControllerConfig, ControllerError, PreviewController
from heeltoe_controller.ideal_model import IdealThreeMassWorld
from heeltoe_controller.reference import ReferenceTrajectory
from heeltoe_msgs_py.conversions import rotation_matrix_from_quat
from heeltoe_msgs_py.robot import stand_pose
from heeltoe_msgs_py.types import Wrench

DT = 0.005


@pytest.fixture(scope="module")
def kin(robot):
    from heeltoe_planner.kinematics import RobotKinematics

    return RobotKinematics(robot)


@pytest.fixture(scope="module")
def plan(robot, kin):
    from heeltoe_planner.params import WalkParams
    from heeltoe_planner.plan import make_plan

    return make_plan(replace(WalkParams(), n_steps=2), robot, kinematics=kin)


@pytest.fixture(scope="module")
def ref(plan, robot, kin):
    return ReferenceTrajectory.from_plan(plan, robot, kin)


def _cfg(**kw) -> ControllerConfig:
    kw.setdefault("plan_zmp_model", "three_mass")  # the ideal world's true ZMP
    return ControllerConfig(zmp_delay_ticks=1, **kw)


def _world_obs(robot, ref, q=None):
    world = IdealThreeMassWorld(robot, ref, DT)
    obs = world.reset()
    if q is not None:
        obs = replace(obs, q=np.asarray(q, dtype=float))
    return world, obs


# ---- approach ------------------------------------------------------------------------------------
def test_idle_approaches_the_first_sample_along_a_minimum_jerk_path(robot, kin, ref):
    """IDLE moves from the measured pose q_0 to the plan's first sample q_1 as
    q_0 + (q_1 - q_0) s(τ), s = 10τ³ - 15τ⁴ + 6τ⁵, over approach_time, then holds q_1; no tick
    changes any joint by more than the path's peak rate allows."""
    T = 0.5
    q0 = stand_pose(robot, 0.55)
    q1 = ref.q[0]
    assert np.max(np.abs(q1 - q0)) > 0.02  # the plan's first pose differs from the stand pose
    c = PreviewController(robot, ref, _cfg(approach_time=T), kin)
    _, obs = _world_obs(robot, ref, q0)
    prev = q0
    n = int(round(T / DT))
    peak = 1.875 * np.max(np.abs(q1 - q0)) / T  # max of s' = 15/8
    for k in range(n + 20):
        t = k * DT
        out = c.update(replace(obs, t=t), t)
        tau = min(1.0, (t + DT) / T)
        s = tau**3 * (10 - 15 * tau + 6 * tau * tau)
        np.testing.assert_allclose(out.command.position, q0 + (q1 - q0) * s, atol=1e-12)
        assert np.max(np.abs(out.command.position - prev)) <= peak * DT + 1e-12
        prev = out.command.position
    np.testing.assert_allclose(prev, q1, atol=1e-12)
    assert c.approach_remaining(n * DT) == 0.0


def test_start_is_refused_during_the_approach_naming_the_time_left(robot, kin, ref):
    """A start before the approach is complete raises ControllerError naming the time left and
    approach_time; once it is complete the walk starts."""
    c = PreviewController(robot, ref, _cfg(approach_time=0.2), kin)
    _, obs = _world_obs(robot, ref, stand_pose(robot, 0.55))
    c.update(replace(obs, t=0.0), 0.0)
    with pytest.raises(ControllerError, match=r"approach.*0\.19.*approach_time = 0\.2"):
        c.start(0.01)
    for k in range(1, 41):
        c.update(replace(obs, t=k * DT), k * DT)
    c.start(0.2)
    assert c.state == "WALKING"


def test_a_reset_approaches_again_from_the_measured_pose(robot, kin, ref):
    """After reset() (a new episode) the first command is the measured pose, not the plan's
    first sample held from before -- a step there made the PyBullet feet slide 3 cm."""
    c = PreviewController(robot, ref, _cfg(approach_time=0.2), kin)
    _, obs = _world_obs(robot, ref, stand_pose(robot, 0.55))
    for k in range(60):
        c.update(replace(obs, t=k * DT), k * DT)
    np.testing.assert_allclose(c.update(replace(obs, t=0.3), 0.3).command.position, ref.q[0], atol=1e-12)
    c.reset()
    q_meas = stand_pose(robot, 0.55)
    out = c.update(replace(obs, t=0.0, q=q_meas), 0.0)
    s = (DT / 0.2) ** 3 * (10 - 15 * DT / 0.2 + 6 * (DT / 0.2) ** 2)
    np.testing.assert_allclose(out.command.position, q_meas + (ref.q[0] - q_meas) * s, atol=1e-12)


# ---- the plan's own ZMP ----------------------------------------------------------------------------
def test_the_whole_body_plan_model_leaves_only_the_planners_residual(robot, kin, ref, plan):
    """ε = p_ref - p_plan: with plan_zmp_model = whole_body it is the planner's whole-body
    residual (a few mm RMS); with three_mass it is the planner's whole-body correction itself
    (centimetres), which the controller would otherwise undo."""
    n = None
    rms = {}
    for model in ("whole_body", "three_mass"):
        c = PreviewController(robot, ref, ControllerConfig(plan_zmp_model=model), kin)
        n = c._grid.n_plan
        rms[model] = np.sqrt(np.mean(c._p.eps[:n] ** 2, axis=0))
    wb_plan = np.sqrt(np.mean((plan.whole_body_zmp - plan.zmp) ** 2, axis=0))
    assert np.all(rms["whole_body"] < wb_plan + 1e-3)
    assert np.all(rms["whole_body"] < 0.01)
    assert rms["three_mass"][0] > 3 * rms["whole_body"][0]


def test_a_bad_plan_zmp_model_is_refused():
    with pytest.raises(ValueError, match="plan_zmp_model = 'cart'"):
        ControllerConfig(plan_zmp_model="cart")


# ---- foot force difference control ------------------------------------------------------------------
def _swing_tick(ref) -> tuple[int, int]:
    """(plan tick in mid single support, index of the swing foot)."""
    g = ref.grid(DT)
    for k in range(g.n_plan):
        if g.contact[k].sum() == 1 and g.t[k] > 1.0:
            return k, int(np.flatnonzero(~g.contact[k])[0])
    raise AssertionError("no single support")


def _sole_z_in_base(kin, side_i, q):
    side = ("l_", "r_")[side_i]
    return kin.geometry.fk(side, q[6 * side_i : 6 * side_i + 6])[1][2]


def test_force_control_lifts_a_swing_foot_that_carries_load(robot, kin, ref):
    """In single support a swing foot that touches the ground early (200 N on it) is raised
    relative to the plan -- by K_f ΔF Δt per tick at first -- and the stance foot pushed down by
    the same; without load nothing changes."""
    k_ss, sw = _swing_tick(ref)
    K = 5e-5
    results = {}
    for load in (0.0, 200.0):
        c = PreviewController(robot, ref, _cfg(force_control_gain=K, force_control_time=10.0), kin)
        world, obs = _world_obs(robot, ref)
        c.start(0.0)
        for k in range(k_ss + 1):
            obs = world.step(c.update(obs, obs.t).command) if k < k_ss else obs
        w = [obs.wrench_l, obs.wrench_r]
        st = 1 - sw
        w[sw] = Wrench(force=np.array([0.0, 0.0, load]), torque=np.zeros(3))
        w[st] = Wrench(force=np.array([0.0, 0.0, robot.total_mass * 9.81 - load]), torque=np.zeros(3))
        obs2 = replace(obs, wrench_l=w[0], wrench_r=w[1])
        dz0 = c._dz
        out = c.update(obs2, obs2.t)
        g = c._grid
        k1 = out.tick + 1
        results[load] = (c._dz - dz0 * (1.0 - DT / 10.0), _sole_z_in_base(kin, sw, out.command.position) - g.sole_p_in_base[k1, sw][2],
                         _sole_z_in_base(kin, st, out.command.position) - g.sole_p_in_base[k1, st][2])
    assert abs(results[0.0][0]) < 1e-9
    dz, up_swing, up_stance = results[200.0]
    assert abs(abs(dz) - K * 2 * 200.0 * DT) < 0.02 * K * 2 * 200.0 * DT  # ΔF_d - ΔF = ∓2 F_swing
    base = results[0.0]
    assert up_swing - base[1] > 0.4 * abs(dz) and up_stance - base[2] < -0.4 * abs(dz)


def test_force_control_is_off_by_default_and_its_parameters_are_checked():
    assert ControllerConfig().force_control_gain == 0.0
    with pytest.raises(ValueError, match=r"force_control_time = 0\.0 s is outside"):
        ControllerConfig(force_control_time=0.0)


# ---- swing foot feedback ---------------------------------------------------------------------------
def test_swing_foot_feedback_puts_the_swing_sole_at_its_planned_pose_in_odom(robot, kin, ref):
    """With the measured trunk tilted (0.3 deg pitch, 0.2 deg roll) and 2 mm low, the commanded
    swing leg puts the sole at its planned odom pose through the MEASURED trunk pose (1e-6 m,
    1e-6 rad), while without the feedback it is off by millimetres; the stance leg is unchanged."""
    k_ss, sw = _swing_tick(ref)
    out_by = {}
    for fb in (False, True):
        c = PreviewController(robot, ref, _cfg(swing_foot_feedback=fb), kin)
        world, obs = _world_obs(robot, ref)
        c.start(0.0)
        for _ in range(k_ss):
            obs = world.step(c.update(obs, obs.t).command)
        pitch, roll = math.radians(0.3), math.radians(0.2)
        cy, sy = math.cos(pitch / 2), math.sin(pitch / 2)
        cx, sx = math.cos(roll / 2), math.sin(roll / 2)
        q_tilt = np.array([sx * cy, cx * sy, -sx * sy, cx * cy])  # roll then pitch, xyzw
        pos = np.asarray(obs.base_position) - np.array([0.0, 0.0, 0.002])
        obs2 = replace(obs, base_orientation=q_tilt, imu_orientation=q_tilt, base_position=pos,
                       base_linear_velocity=np.zeros(3))
        out = c.update(obs2, obs2.t)
        out_by[fb] = (out, rotation_matrix_from_quat(q_tilt), pos, out.tick + 1)
    g = PreviewController(robot, ref, _cfg(), kin)._grid
    side = ("l_", "r_")[sw]
    errs = {}
    for fb, (out, Rb, pb, k1) in out_by.items():
        Rs, ps = kin.geometry.fk(side, out.command.position[6 * sw : 6 * sw + 6])
        errs[fb] = (np.linalg.norm(Rb @ ps + pb - g.sole_p[k1, sw]), np.linalg.norm(Rb @ Rs - g.sole_R[k1, sw]))
    assert errs[True][0] < 1e-6 and errs[True][1] < 1e-6
    assert errs[False][0] > 1e-3
    st = 1 - sw
    q_t, q_f = out_by[True][0].command.position, out_by[False][0].command.position
    # the stance leg differs only through the (slightly different) history of the two walks
    # (the swing feedback acts until the heel is 0.3 mm from the ground): < 5e-4 rad, while
    # the swing leg moves by the tilt
    assert np.max(np.abs(q_t[6 * st : 6 * st + 6] - q_f[6 * st : 6 * st + 6])) < 5e-4
    assert np.max(np.abs(q_t[6 * sw : 6 * sw + 6] - q_f[6 * sw : 6 * sw + 6])) > 2e-3


# ---- ZMP edge margin -----------------------------------------------------------------------------
def test_edge_margin_keeps_the_control_zmp_inside_the_stance_heel_and_toe_edges(robot, ref):
    """With zmp_edge_margin M the ZMP the preview law aims at is, in single support, at least M
    inside the stance foot's heel and toe edges along the foot (and equal to the reference where
    the reference already is); in double support, start and end it is the reference itself; the
    reported reference stays the plan's."""
    from heeltoe_controller.controller import SWING_TOLERANCE, edge_margin

    M = 0.02
    c = PreviewController(robot, ref, ControllerConfig(zmp_edge_margin=M))
    g, zc = c._grid, c.prepared.zmp_ctrl
    assert zc is not None
    assert np.allclose(zc - g.zmp, edge_margin(robot, g, M))
    lowest = [np.minimum(g.sole_p[:, i, 2] + robot.heel_offset * g.sole_R[:, i, 2, 0],
                         g.sole_p[:, i, 2] + robot.toe_offset * g.sole_R[:, i, 2, 0]) for i in range(2)]
    n_single = 0
    for i in range(2):
        flat = np.abs(g.sole_R[:, i, 2, 0]) <= 1e-3
        single = flat & (lowest[i] < SWING_TOLERANCE) & (lowest[1 - i] > SWING_TOLERANCE)
        n_single += int(single.sum())
        xf = g.sole_R[:, i, :2, 0]
        s_ctrl = np.einsum("kj,kj->k", zc - g.sole_p[:, i, :2], xf)
        s_ref = np.einsum("kj,kj->k", g.zmp - g.sole_p[:, i, :2], xf)
        assert np.all(s_ctrl[single] >= robot.heel_offset + M - 1e-9)
        assert np.all(s_ctrl[single] <= robot.toe_offset - M + 1e-9)
        inside = single & (s_ref >= robot.heel_offset + M) & (s_ref <= robot.toe_offset - M)
        assert inside.sum() > 0 and np.allclose(zc[inside], g.zmp[inside])
    assert n_single > 0.8 * 2 * 0.9 / DT  # 2 steps of 0.9 s single support, less the lift-off / touchdown ticks
    both_down = (lowest[0] < SWING_TOLERANCE) & (lowest[1] < SWING_TOLERANCE)
    assert both_down.sum() > 0 and np.array_equal(zc[both_down], g.zmp[both_down])
    # the margin moved the reference somewhere (the thesis' ZMP reaches the edges) ...
    assert np.max(np.abs(zc - g.zmp)) > 0.9 * M
    # ... and off (the default) the law aims at the reference itself
    c0 = PreviewController(robot, ref, ControllerConfig())
    assert np.array_equal(c0.prepared.zmp_ctrl, c0._grid.zmp)
