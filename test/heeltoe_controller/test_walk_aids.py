"""Controller core, beyond the thesis: the IDLE approach, the plan's whole-body ZMP model, foot
force difference control and swing foot feedback (the parts that made the PyBullet walk track)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from heeltoe_controller.controller import PreviewController
from heeltoe_controller.controller_config import ControllerConfig, ControllerError
from heeltoe_controller.ideal_model import IdealThreeMassWorld
from heeltoe_controller.reference import ReferenceTrajectory
from heeltoe_model.robot import stand_pose
from heeltoe_model.rotations import rotation_matrix_from_quat
from heeltoe_msgs_py.types import Wrench

DT = 0.005


@pytest.fixture(scope="module")
def kin(robot):
    from heeltoe_model.kinematics import RobotKinematics

    return RobotKinematics(robot)


@pytest.fixture(scope="module")
def plan(robot, kin):
    from heeltoe_model.walk_params import WalkParams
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
        n = c.prepared.grid.n_plan
        rms[model] = np.sqrt(np.mean(c.prepared.eps[:n] ** 2, axis=0))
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
        dz0 = c.aids.force_difference.dz
        out = c.update(obs2, obs2.t)
        g = c.prepared.grid
        k1 = out.tick + 1
        q = out.command.position
        results[load] = (c.aids.force_difference.dz - dz0 * (1.0 - DT / 10.0),
                         _sole_z_in_base(kin, sw, q) - g.sole_p_in_base[k1, sw][2],
                         _sole_z_in_base(kin, st, q) - g.sole_p_in_base[k1, st][2])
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
    g = PreviewController(robot, ref, _cfg(), kin).prepared.grid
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
    from heeltoe_controller.stabilizer import SWING_TOLERANCE, edge_margin

    M = 0.02
    c = PreviewController(robot, ref, ControllerConfig(zmp_edge_margin=M))
    g, zc = c.prepared.grid, c.prepared.zmp_ctrl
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
    assert np.array_equal(c0.prepared.zmp_ctrl, c0.prepared.grid.zmp)


# ---- load split, touchdown adaptation, ankle damping ----------------------------------------------
def test_the_desired_split_is_realisable_and_asks_nothing_of_a_foot_the_reference_is_not_on(robot, ref):
    """In every double-support tick (feet not both flat) the desired right-foot share α_r of the
    force control is in [0, 1] and realisable: some CoPs c_l, c_r on the segments where the
    planned feet can put them (the edge of a pitched foot, heel..toe of a flat one) give
    α_r c_r + (1 - α_r) c_l = p_ref along the line between the feet; where p_ref lies on a
    flat foot's segment that foot carries everything (the heel touching down ahead of a flat
    stance foot, the toe about to lift behind a flat new stance foot)."""
    from heeltoe_controller.stabilizer.contact_geometry import load_share_right

    c = PreviewController(robot, ref, _cfg(force_control_gain=4e-5))
    geo = c.prepared.contact
    assert geo is not None
    g = geo.grid
    seg_all, flat_both, shares = geo.segments, geo.both_flat, geo.share_right
    n_ds = n_on_flat = 0
    for k in range(g.n_plan):
        if not (g.contact[k, 0] and g.contact[k, 1]) or flat_both[k]:
            continue
        n_ds += 1
        a_r = float(shares[k])
        assert 0.0 <= a_r <= 1.0
        seg = seg_all[k]
        mid = seg.mean(axis=1)
        d = mid[1] - mid[0]
        def s_of(p, m0=mid[0], d=d):
            return float((p - m0) @ d / (d @ d))

        lo = [min(s_of(seg[i, 0]), s_of(seg[i, 1])) for i in range(2)]
        hi = [max(s_of(seg[i, 0]), s_of(seg[i, 1])) for i in range(2)]
        s_ref = s_of(g.zmp[k])
        # the reachable range of α_r c_r + (1 - α_r) c_l for this α_r
        reach_lo = a_r * lo[1] + (1 - a_r) * lo[0]
        reach_hi = a_r * hi[1] + (1 - a_r) * hi[0]
        assert reach_lo - 1e-9 <= s_ref <= reach_hi + 1e-9 or s_ref < lo[0] or s_ref > hi[1], (k, a_r)
        for i in range(2):
            if hi[i] - lo[i] > 0.05:  # foot i flat: a reference anywhere on its sole is all its own
                n_on_flat += 1
                for p in (seg[i, 0], 0.5 * (seg[i, 0] + seg[i, 1]), seg[i, 1]):  # the reference moved onto foot i
                    share = float(load_share_right(seg_all[k : k + 1], p[None, :])[0])
                    assert (share if i == 1 else 1.0 - share) == pytest.approx(1.0), (k, i, share)
    assert n_ds > 20 and n_on_flat > 10


def _touchdown_tick(c) -> tuple[int, int]:
    """(a tick at which a foot that was in the air is planned 0.05..0.5 mm above the ground, that foot)."""
    low = c.prepared.contact.lowest_edge
    for i in range(2):
        up = False
        for k in range(c.prepared.grid.n_plan):
            up = up or low[k, i] > 2e-3
            if up and 5e-5 < low[k, i] < 5e-4:
                return k, i
    raise AssertionError("no touchdown")


def test_touchdown_adaptation_lands_the_rest_higher_by_the_height_the_foot_met_the_ground_at(robot, kin, ref):
    """A foot loaded (100 N) while still planned h_c above the ground is held at that height:
    the next command is h_c - h_plan(k+1) higher than the plan (to 1 %; no step: the rise grows
    as the plan descends, towards h_c), the other foot unchanged; unloaded, or with the
    adaptation off, nothing changes."""
    from heeltoe_controller.stabilizer import TOUCHDOWN_LEAK

    assert TOUCHDOWN_LEAK == 1.0
    c0 = PreviewController(robot, ref, _cfg(), kin)
    k_td, sw = _touchdown_tick(c0)
    h_c = float(c0.prepared.contact.lowest_edge[k_td, sw])
    z = {}
    for on, load in ((True, 0.0), (True, 100.0), (False, 100.0)):
        c = PreviewController(robot, ref, _cfg(touchdown_adaptation=on), kin)
        world, obs = _world_obs(robot, ref)
        c.start(0.0)

        def swing_load(o, f):  # the ideal world loads a foot within 2 mm of the ground: not before k_td
            w = [o.wrench_l, o.wrench_r]
            w[sw] = Wrench(force=np.array([0.0, 0.0, f]), torque=np.zeros(3))
            return replace(o, wrench_l=w[0], wrench_r=w[1])

        for _ in range(k_td):
            obs = world.step(c.update(swing_load(obs, 0.0), obs.t).command)
        out = c.update(swing_load(obs, load), obs.t)
        assert out.tick == k_td
        q = out.command.position
        z[(on, load)] = (_sole_z_in_base(kin, sw, q), _sole_z_in_base(kin, 1 - sw, q))
    up = z[(True, 100.0)][0] - z[(True, 0.0)][0]
    h_next = float(c0.prepared.contact.lowest_edge[k_td + 1, sw])
    assert 0.0 < h_next < h_c
    assert up == pytest.approx(h_c * (1.0 - DT / TOUCHDOWN_LEAK) - h_next, rel=0.01)
    assert abs(z[(True, 100.0)][1] - z[(True, 0.0)][1]) < 1e-9
    assert abs(z[(False, 100.0)][0] - z[(True, 0.0)][0]) < 1e-9


def _walk_to(robot, kin, ref, cfg: ControllerConfig, k: int):
    """(controller, observation at plan tick k) after walking the ideal world from the start."""
    c = PreviewController(robot, ref, cfg, kin)
    world, obs = _world_obs(robot, ref)
    c.start(0.0)
    for _ in range(k):
        obs = world.step(c.update(obs, obs.t).command)
    return c, obs


def test_ankle_damping_turns_a_foot_toe_up_about_its_cop_target_when_its_cop_is_ahead(robot, kin, ref):
    """With ankle_damping D a stance foot whose measured CoP is Δ = 3 cm ahead of its target
    gets θ = -Δt F_z Δ / D (1 - Δt / T_a) more pitch (toe up) than one whose CoP is on the
    target, and the commanded sole is turned by it about the CoP target point (which stays);
    off (the default) nothing turns."""
    D, T_a, delta = 1500.0, 0.5, 0.03
    k_ss, sw = _swing_tick(ref)
    st = 1 - sw
    fz = robot.total_mass * 9.81
    res = {}
    for d_cop in (0.0, delta):
        c, obs = _walk_to(robot, kin, ref, _cfg(ankle_damping=D, ankle_damping_time=T_a), k_ss)
        th_before = float(c.aids.ankle_damping.pitch[st])
        s_d = float(c.prepared.contact.cop_s[k_ss, st])
        w = [obs.wrench_l, obs.wrench_r]
        w[st] = Wrench(force=np.array([0.0, 0.0, fz]), torque=np.array([0.0, -fz * (s_d + d_cop), 0.0]))
        w[sw] = Wrench(force=np.zeros(3), torque=np.zeros(3))
        out = c.update(replace(obs, wrench_l=w[0], wrench_r=w[1]), obs.t)
        res[d_cop] = (float(c.aids.ankle_damping.pitch[st]) - th_before * (1 - DT / T_a), out, c)
    dth = res[delta][0] - res[0.0][0]
    assert dth == pytest.approx(-DT * fz * delta / D * (1 - DT / T_a), rel=0.02)
    assert dth < 0.0  # toe up
    # the commanded stance sole is turned by θ about its CoP target
    th, out, c = res[delta]
    th_total = float(c.aids.ankle_damping.pitch[st])
    k1 = out.tick + 1
    g = c.prepared.grid
    side = ("l_", "r_")[st]
    Rs, ps = kin.geometry.fk(side, out.command.position[6 * st : 6 * st + 6])
    R_plan = g.sole_R_in_base[k1, st]
    dR = R_plan.T @ Rs
    assert math.atan2(dR[0, 2], dR[0, 0]) == pytest.approx(th_total, abs=2e-5)
    s_d1 = float(c.prepared.contact.cop_s[k1, st])
    p_cop_cmd = ps + Rs @ np.array([s_d1, 0.0, 0.0])
    p_cop_plan = g.sole_p_in_base[k1, st] + R_plan @ np.array([s_d1, 0.0, 0.0])
    # the preview correction shifts the sole against the trunk by δ (same in both runs)
    shift = res[0.0][1].trunk_command.correction
    assert np.linalg.norm((p_cop_cmd - p_cop_plan)[2]) < 1e-5
    assert np.linalg.norm((p_cop_cmd - p_cop_plan)[:2] + g.trunk_R[k1][:2, :2].T @ shift) < 2e-4
    assert ControllerConfig().ankle_damping == 0.0 and ControllerConfig().touchdown_adaptation is False


def test_ankle_roll_damping_raises_the_edge_a_foot_carries_too_much_on(robot, kin, ref):
    """With ankle_roll_damping D_r a flat stance foot whose measured CoP is 2 cm to the left of
    its lateral target gets φ = Δt F_z 0.02 / D_r (1 - Δt / T_a) more roll than one on target
    (its left edge rises), and the commanded sole is rolled by it; the pitch offset is
    untouched when ankle_damping is 0."""
    D_r, T_a, delta = 500.0, 1.0, 0.02
    k_ss, sw = _swing_tick(ref)
    st = 1 - sw
    fz = robot.total_mass * 9.81
    res = {}
    for d_cop in (0.0, delta):
        c, obs = _walk_to(robot, kin, ref, _cfg(ankle_roll_damping=D_r, ankle_damping_time=T_a), k_ss)
        g = c.prepared.grid
        yf = g.sole_R[k_ss, st][:2, 1]
        zc = c.prepared.zmp_ctrl
        hw = 0.5 * robot.foot_width - 0.01
        t_d = min(hw, max(-hw, float((zc[k_ss] - g.sole_p[k_ss, st, :2]) @ yf)))
        ph_before = float(c.aids.ankle_damping.roll[st])
        s_d = float(c.prepared.contact.cop_s[k_ss, st])
        # CoP (s_d, t_d + d_cop) in the ankle frame: τ_x = F_z t, τ_y = -F_z s
        w = [obs.wrench_l, obs.wrench_r]
        w[st] = Wrench(force=np.array([0.0, 0.0, fz]), torque=np.array([fz * (t_d + d_cop), -fz * s_d, 0.0]))
        w[sw] = Wrench(force=np.zeros(3), torque=np.zeros(3))
        out = c.update(replace(obs, wrench_l=w[0], wrench_r=w[1]), obs.t)
        res[d_cop] = (float(c.aids.ankle_damping.roll[st]) - ph_before * (1 - DT / T_a), out, c)
        assert float(c.aids.ankle_damping.pitch[st]) == 0.0
    dph = res[delta][0] - res[0.0][0]
    assert dph == pytest.approx(DT * fz * delta / D_r * (1 - DT / T_a), rel=0.05)
    _, out, c = res[delta]
    k1 = out.tick + 1
    side = ("l_", "r_")[st]
    Rs, _ = kin.geometry.fk(side, out.command.position[6 * st : 6 * st + 6])
    dR = c.prepared.grid.sole_R_in_base[k1, st].T @ Rs
    assert math.atan2(dR[2, 1], dR[1, 1]) == pytest.approx(float(c.aids.ankle_damping.roll[st]), abs=2e-5)


def test_prepare_builds_the_contact_tables_off_the_tick_and_apply_hands_them_to_every_aid(robot, kin, ref, plan):
    """prepare() (pure, callable from another thread) computes the plan's ContactGeometry on its
    grid; apply() gives that very object to each aid, and a parameter change keeps the aids'
    state (Δz) while their configs follow."""
    from heeltoe_controller.stabilizer import ContactGeometry

    c = PreviewController(robot, ref, _cfg(force_control_gain=4e-5), kin)
    p = c.prepare(_cfg(force_control_gain=2e-5, zmp_edge_margin=0.01), ref)
    assert isinstance(p.contact, ContactGeometry) and p.contact.grid is p.grid
    assert p.contact.cop_s.shape == (p.grid.size, 2) and p.contact is not c.prepared.contact
    c.aids.force_difference.dz = 1e-3
    c.apply(p)
    aids = (c.aids.force_difference, c.aids.touchdown, c.aids.ankle_damping, c.aids.swing_feedback)
    assert all(a.geometry is p.contact for a in aids)
    assert c.aids.force_difference.config.gain == 2e-5 and c.aids.force_difference.dz == 1e-3
    assert c.prepare(ControllerConfig(), None).contact is None
