"""The assembled plan (make_plan): table 7.1 and random feasible walks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from heeltoe_model.inverse_kinematics import make_ik
from heeltoe_model.kinematics import RobotKinematics
from heeltoe_model.robot import load_robot, stand_pose
from heeltoe_model.walk_params import InfeasibleGaitError, WalkParams
from heeltoe_msgs_py.contract import JOINT_NAMES
from heeltoe_planner.plan import Plan, make_plan
from heeltoe_planner.plan_joints import _sole_targets
from heeltoe_planner.swing import CONTACT_FLAT, CONTACT_HEEL, CONTACT_SWING, CONTACT_TOE, foot_trajectories

ROBOT = load_robot()
KIN = RobotKinematics(ROBOT)
IK = make_ik("analytic", ROBOT)
MM = 1e-3


@pytest.fixture(scope="module")
def plan() -> Plan:
    return make_plan(WalkParams(), ROBOT, kinematics=KIN)


@pytest.fixture(scope="module")
def flat_plan() -> Plan:
    return make_plan(WalkParams(heel_toe=False, step_length=0.5), ROBOT, kinematics=KIN, whole_body=False)


def _edge_heights(p: Plan, side: str) -> tuple[np.ndarray, np.ndarray]:
    s = p.sole[side]
    heel = s[:, 2] - ROBOT.heel_offset * np.sin(s[:, 3])
    toe = s[:, 2] - ROBOT.toe_offset * np.sin(s[:, 3])
    return heel, toe


def _check_contacts(p: Plan) -> None:
    for side in ("l_", "r_"):
        heel, toe = _edge_heights(p, side)
        c = p.contact[side]
        assert np.abs(heel[c == CONTACT_HEEL]).max(initial=0.0) < 1e-6
        assert np.abs(toe[c == CONTACT_TOE]).max(initial=0.0) < 1e-6
        flat = c == CONTACT_FLAT
        assert np.abs(heel[flat]).max() < 1e-6 and np.abs(toe[flat]).max() < 1e-6
        assert min(heel.min(), toe.min()) > -1e-9  # no point of the sole below the ground


def _check_fk(p: Plan, stride: int = 1) -> None:
    """FK of the planned joints (closed-form leg chain) puts each sole where the plan says."""
    for j, side in enumerate(("l_", "r_")):
        R, pos = KIN.leg_fk_many(side, p.q[::stride, 6 * j : 6 * j + 6])
        Rt, pt = _sole_targets(p.sole[side][::stride], p.trunk_pos[::stride])
        assert np.abs(pos - pt).max() < 1e-9 and np.abs(R - Rt).max() < 1e-9


def test_plan_shapes_and_summary(plan: Plan):
    """The plan has the documented arrays (N samples at sample_time) and summary figures."""
    n = plan.t.size
    assert n == round(plan.params.duration / plan.params.sample_time) + 1
    assert np.allclose(np.diff(plan.t), plan.params.sample_time)
    for a, shape in ((plan.zmp, (n, 2)), (plan.trunk_pos, (n, 3)), (plan.trunk_vel, (n, 3)), (plan.trunk_acc, (n, 3)),
                     (plan.trunk_quat, (n, 4)), (plan.q, (n, 12)), (plan.dq, (n, 12))):
        assert a.shape == shape and np.all(np.isfinite(a))
    for side in ("l_", "r_"):
        assert plan.sole[side].shape == (n, 4) and plan.contact[side].shape == (n,)
    assert np.allclose(plan.trunk_quat, [0, 0, 0, 1])
    for key in ("duration_s", "samples", "min_zmp_margin_m", "max_transition_residual_m", "whole_body_zmp_error_rms_m",
                "whole_body_zmp_error_max_m", "planning_time_ms", "three_mass_zmp_error_max_m"):
        assert key in plan.summary and math.isfinite(plan.summary[key])
    assert "heel-toe plan" in plan.summary_line()


def test_first_and_last_samples_are_the_stand_pose():
    """Without the whole-body correction (the thesis' plan) the first and last samples are the stand
    pose at trunk_height, at rest."""
    plan = make_plan(WalkParams(), ROBOT, kinematics=KIN, whole_body_iterations=0)
    stand = stand_pose(ROBOT, plan.params.trunk_height)
    assert np.abs(plan.q[0] - stand).max() < 1e-9 and np.abs(plan.q[-1] - stand).max() < 1e-9
    assert np.abs(plan.dq[[0, -1]]).max() < 1e-6
    assert abs(plan.trunk_pos[0, 2] - 0.55) < 1e-12 and abs(plan.trunk_pos[-1, 0] - 11 * 0.6) < 1e-9


def test_whole_body_plan_starts_and_ends_balanced_at_rest(plan: Plan):
    """With the whole-body correction the plan starts and ends at rest (< 0.01 rad/s) with the real
    (URDF) ZMP on the stand point."""
    assert np.abs(plan.dq[[0, -1]]).max() < 1e-2
    assert plan.whole_body_zmp is not None
    np.testing.assert_allclose(plan.whole_body_zmp[0], plan.zmp[0], atol=2 * MM)
    np.testing.assert_allclose(plan.whole_body_zmp[-1], plan.zmp[-1], atol=2 * MM)
    # the feet are flat under the hips' stand footprints; the trunk sits behind them (legs' mass ahead)
    for side in ("l_", "r_"):
        assert abs(plan.sole[side][0, 3]) < 1e-12 and abs(plan.sole[side][-1, 3]) < 1e-12
    assert -0.08 < plan.trunk_pos[0, 0] < 0.0


def test_whole_body_correction_makes_the_real_zmp_track_the_reference(plan: Plan):
    """The whole-body ZMP of the planned joint motion tracks the reference far better than the thesis' three-mass trunk."""
    s = plan.summary
    assert s["whole_body_zmp_error_rms_m"] < 0.2 * s["three_mass_whole_body_zmp_error_rms_m"]
    assert s["whole_body_zmp_error_rms_m"] < 10 * MM


def test_three_mass_zmp_equals_reference(plan: Plan):
    """The three-mass ZMP of the planned masses equals the plan's reference ZMP within 1 mm at every sample."""
    assert np.abs(plan.three_mass_zmp - plan.zmp).max() < 1 * MM


def test_the_three_mass_zmp_of_the_published_trunk_is_reported(plan: Plan):
    """The summary reports eq. (2.3) of the trunk the plan publishes (moved by the whole-body
    correction, so centimetres off the reference) apart from that of the pre-correction trunk (on it);
    without the correction the two are the same."""
    s = plan.summary
    assert plan.three_mass_zmp_published is not None
    assert s["published_three_mass_zmp_error_max_m"] == pytest.approx(
        float(np.max(np.abs(plan.three_mass_zmp_published - plan.zmp)))
    )
    assert s["published_three_mass_zmp_error_max_m"] > 20 * MM > 1 * MM > s["three_mass_zmp_error_max_m"]
    p0 = make_plan(WalkParams(n_steps=2), ROBOT, kinematics=KIN, whole_body_iterations=0)
    np.testing.assert_array_equal(p0.three_mass_zmp_published, p0.three_mass_zmp)


def test_transition_residuals(plan: Plan):
    """The plan's transition solution meets eq. (4.1)-(4.2) to < 1e-6 m."""
    assert plan.transition is not None and plan.transition.max_residual < 1e-6
    assert plan.summary["max_transition_residual_m"] < 1e-6


def test_contact_edges_on_the_ground(plan: Plan):
    """Heel and toe edges in contact are on the ground (z = 0 ± 1e-6 m); no part of a foot goes below it."""
    _check_contacts(plan)
    kinds = set(plan.contact["l_"]) | set(plan.contact["r_"])
    assert kinds == {CONTACT_SWING, CONTACT_FLAT, CONTACT_HEEL, CONTACT_TOE}


def test_joints_reproduce_the_planned_soles(plan: Plan):
    """Forward kinematics of q puts both soles at their planned poses (1e-9)."""
    _check_fk(plan)


def test_pinocchio_fk_of_the_plan(plan: Plan):
    """Pinocchio's FK of the full robot (base pose + q) reproduces heel/toe heights of the contact edges."""
    for k in range(0, plan.t.size, 97):
        poses = KIN.frame_poses(plan.trunk_pos[k], plan.trunk_quat[k], plan.q[k], ("l_heel", "l_toe", "r_heel", "r_toe"))
        for side in ("l_", "r_"):
            c = plan.contact[side][k]
            if c in (CONTACT_FLAT, CONTACT_HEEL):
                assert abs(poses[side + "heel"][1][2]) < 1e-6
            if c in (CONTACT_FLAT, CONTACT_TOE):
                assert abs(poses[side + "toe"][1][2]) < 1e-6


def test_joint_velocities_are_the_derivative_of_ik(plan: Plan):
    """Eq. (6.13) velocities equal d/dt of the IK of the planned motion (central difference with ε = 1e-6 s) within 1 %."""
    eps = 1e-6
    out = []
    shifts = [np.clip(plan.t + d, 0.0, plan.duration) - plan.t for d in (-eps, eps)]
    for t_shift in shifts:
        feet = foot_trajectories(plan.gait, plan.t + t_shift, plan.transition)
        trunk = plan.trunk_pos + t_shift[:, None] * plan.trunk_vel
        q = np.zeros_like(plan.q)
        for j, side in enumerate(("l_", "r_")):
            R, p = _sole_targets(feet[side].pose, trunk)
            q[:, 6 * j : 6 * j + 6] = IK.solve_many(side, R, p)
        out.append(q)
    fd = (out[1] - out[0]) / (shifts[1] - shifts[0])[:, None]
    # phase boundaries (where the shifted time changes phase) are excluded by the ε window itself
    err = np.abs(fd - plan.dq)
    assert err.max() < 0.01 * np.abs(plan.dq).max()
    assert np.median(err) < 1e-4


def test_joint_velocities_match_finite_differences_of_the_trajectory():
    """q̇ matches the central differences of the joint trajectory within 1 % of the peak joint speed (1 kHz plan)."""
    p = make_plan(WalkParams(sample_time=0.001, n_steps=4), ROBOT, kinematics=KIN, whole_body=False)
    fd = np.gradient(p.q, p.t, axis=0)
    err = np.abs(fd - p.dq)[1:-1]
    assert err.max() < 0.01 * np.abs(p.dq).max()


def test_flat_foot_baseline_has_zero_pitch(flat_plan: Plan):
    """heel_toe False: feet lift and land flat, pitch 0 everywhere, no heel/toe contacts, same checks as heel-toe."""
    for side in ("l_", "r_"):
        assert np.abs(flat_plan.sole[side][:, 3]).max() == 0.0
        assert not np.any(np.isin(flat_plan.contact[side], [CONTACT_HEEL, CONTACT_TOE]))
    assert flat_plan.transition is None
    _check_contacts(flat_plan)
    _check_fk(flat_plan)
    assert np.abs(flat_plan.three_mass_zmp - flat_plan.zmp).max() < 1 * MM


def test_zmp_margin_reported(plan: Plan):
    """The reference ZMP is inside the support polygon (margin >= 0 within rounding)."""
    assert plan.summary["min_zmp_margin_m"] > -1e-9


def test_joint_limits_respected(plan: Plan):
    """Every planned joint angle lies within the robot's limits."""
    lo, hi = ROBOT.joint_position_bounds()
    assert np.all(plan.q >= lo - 1e-9) and np.all(plan.q <= hi + 1e-9)


@pytest.mark.parametrize(
    ("changes", "words"),
    [
        ({"step_length": 1.2}, ["eq. (4.1)", "step_length = 1.2", "step too long"]),
        ({"trunk_height": 0.72}, ["trunk_height = 0.72", "must bend"]),
        ({"heel_toe": False}, ["inverse kinematics", "out of reach", "t = ", "phase of step"]),
        ({"step_width": 0.1}, ["step_width = 0.1", "foot width"]),
    ],
)
def test_infeasible_sets_raise_with_a_useful_message(changes: dict, words: list[str]):
    """Infeasible parameter sets raise InfeasibleGaitError naming the values, the limit and where it fails."""
    with pytest.raises(InfeasibleGaitError) as err:
        make_plan(WalkParams(**changes), ROBOT, kinematics=KIN, whole_body=False)
    for w in words:
        assert w in str(err.value)


def test_unlimited_thesis_pitch_is_refused_at_table_7_1():
    """Eq. (4.1)'s unlimited 61.9° toe-off pitch drives the swinging ankle past its joint limit (the
    reason for max_foot_pitch)."""
    with pytest.raises(InfeasibleGaitError, match="ankle_pitch"):
        make_plan(WalkParams(), ROBOT, kinematics=KIN, whole_body=False, max_foot_pitch=None)


def test_numerical_ik_plan_matches_analytic():
    """ik_method 'numerical' yields the same joint trajectory as 'analytic' (to its tolerance) on a short walk."""
    a = make_plan(WalkParams(n_steps=2, sample_time=0.02), ROBOT, kinematics=KIN, whole_body=False)
    b = make_plan(WalkParams(n_steps=2, sample_time=0.02, ik_method="numerical"), ROBOT, kinematics=KIN, whole_body=False)
    assert np.abs(a.q - b.q).max() < 1e-4


@pytest.mark.parametrize("method", ["analytic", "numerical", "sampling"])
def test_every_ik_method_yields_the_table_7_1_plan(plan: Plan, method: str):
    """Each ik_method, as a user calls it (make_plan with WalkParams(ik_method=...)), plans table 7.1:
    FK(q) matches every sole target within 1 mm / 0.01 rad (reported and checked by the planner)
    and the joints are the analytic plan's (the sampling database seeds a numerical refinement)."""
    p = plan if method == "analytic" else make_plan(WalkParams(ik_method=method), ROBOT, kinematics=KIN)
    s = p.summary
    assert s["ik_method"] == method
    assert s["ik_fk_position_error_max_m"] < 1 * MM and s["ik_fk_orientation_error_max_rad"] < 0.01
    for j, side in enumerate(("l_", "r_")):  # independently of the summary
        R, pos = KIN.leg_fk_many(side, p.q[:, 6 * j : 6 * j + 6])
        Rt, pt = _sole_targets(p.sole[side], p.trunk_pos)
        assert np.linalg.norm(pos - pt, axis=1).max() < 1 * MM
        assert np.abs(R - Rt).max() < 0.01
    np.testing.assert_allclose(p.q, plan.q, atol=1e-6)


def test_a_plan_whose_ik_misses_the_feet_is_refused():
    """An IK whose FK(q) misses the targets by 2 mm (here: the analytic answer with the knee off)
    is refused by the planner's FK check, naming the miss and the tolerance."""

    class Off:
        method = "analytic"

        def solve_many(self, side, R, p, q_seed=None):  # noqa: ANN001, ANN202
            q = IK.solve_many(side, R, p)
            q[:, 3] += 0.004  # ~2 mm at the ankle
            return q

    with pytest.raises(InfeasibleGaitError, match=r"FK\(q\) misses the l_sole target by .* mm .*tolerance 1 mm / 0.01 rad"):
        make_plan(WalkParams(n_steps=2), ROBOT, kinematics=KIN, whole_body=False, ik=Off())


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(
    step_length=st.floats(0.2, 0.7),
    trunk_height=st.floats(0.45, 0.65),
    step_time=st.floats(0.7, 1.5),
    dsr=st.floats(0.08, 0.4),
    n_steps=st.sampled_from([2, 4]),
    heel_toe=st.booleans(),
    step_width=st.floats(0.17, 0.3),
)
def test_random_feasible_plans(step_length, trunk_height, step_time, dsr, n_steps, heel_toe, step_width):
    """Random feasible walks (full plan with IK): three-mass ZMP = reference within 1 mm, transition residual
    < 1e-6 m, contacts on the ground and nothing below, FK(q) = planned soles, joints within limits,
    stand pose at both ends when the feet are under the hips."""
    try:
        params = WalkParams(
            n_steps=n_steps, step_length=step_length, trunk_height=trunk_height, step_time=step_time,
            double_support_ratio=dsr, step_width=step_width, heel_toe=heel_toe,
        )
        p = make_plan(params, ROBOT, kinematics=KIN, ik=IK, whole_body=False)
    except InfeasibleGaitError as err:
        assert "=" in str(err)  # names values
        assume(False)
        return
    assert np.abs(p.three_mass_zmp - p.zmp).max() < 1 * MM
    if p.transition is not None:
        assert p.transition.max_residual < 1e-6
    else:
        assert all(np.abs(s[:, 3]).max() == 0.0 for s in p.sole.values())
    _check_contacts(p)
    _check_fk(p, stride=7)
    lo, hi = ROBOT.joint_position_bounds()
    assert np.all(p.q >= lo - 1e-9) and np.all(p.q <= hi + 1e-9)
    assert np.abs(p.dq[[0, -1]]).max() < 1e-6
    if abs(step_width - ROBOT.hip_width) < 1e-12:
        assert np.abs(p.q[0] - stand_pose(ROBOT, trunk_height)).max() < 1e-9


def test_joint_names_order(plan: Plan):
    """q columns follow JOINT_NAMES: the left knee (column 3) and right knee (column 9) are bent in the stand pose."""
    assert JOINT_NAMES[3] == "l_knee" and JOINT_NAMES[9] == "r_knee"
    assert plan.q[0, 3] > 0.0 and plan.q[0, 9] > 0.0
