"""Plan continuation (continuation.py, three_mass.solve_trunk_continued; issue #14 receding
horizon): in process, no ROS.  The committed plans are short (4 steps) footstep plans, one
three-mass and one whole-body corrected, and the table 7.1 plan of make_plan."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from heeltoe_model.finite_difference import second_difference
from heeltoe_model.footstep import LEFT, RIGHT
from heeltoe_model.kinematics import RobotKinematics
from heeltoe_model.robot import load_robot
from heeltoe_model.walk_params import InfeasibleGaitError, PlanningError, WalkParams
from heeltoe_planner.continuation import (
    committed_footsteps,
    continuation_footsteps,
    continue_plan,
    feet_after,
    splice_step_at,
    splice_times,
)
from heeltoe_planner.plan import make_plan
from heeltoe_planner.three_mass import PointMass, continuation_bases, multi_mass_zmp, solve_trunk, solve_trunk_continued
from heeltoe_planner.turning import plan_footsteps, straight_footsteps

ROBOT = load_robot()
KIN = RobotKinematics(ROBOT)
P = WalkParams(n_steps=4)
K = 2  # splice at the start of DS_2


@pytest.fixture(scope="module")
def old3m():
    return plan_footsteps(straight_footsteps(P), P, ROBOT, kinematics=KIN, whole_body_iterations=0)


@pytest.fixture(scope="module")
def old_wb():
    return plan_footsteps(straight_footsteps(P), P, ROBOT, kinematics=KIN, whole_body_iterations=3)


@pytest.fixture(scope="module")
def table71():
    return make_plan(WalkParams(), ROBOT, kinematics=KIN)


def _jump(old, new, name, s):
    """Largest |Δ(new)[s] - Δ(old)[s]| of the tick-to-tick change at the splice sample."""
    a, b = np.asarray(getattr(old, name)), np.asarray(getattr(new, name))
    return float(np.max(np.abs((b[s + 1] - b[s]) - (a[s + 1] - a[s]))))


# ---- the continued BVP itself ------------------------------------------------------------------
def test_continued_bvp_keeps_position_and_velocity_and_the_equation():
    """Single mass (cart-table, x - (h/g) ẍ = p): a continuation of a rest-to-rest solution from
    sample s with a different reference after it keeps x_{s-1}, x_s and x_{s+1} (so the discrete
    velocity and acceleration at t_s) and satisfies the equation at every interior sample."""
    t = np.arange(0.0, 4.0 + 1e-9, 0.01)
    p = np.column_stack([0.3 * np.sin(t), 0.1 * np.cos(2 * t)])
    h, g = 0.6, 9.81
    full = solve_trunk(t, p, (), 1.0, h, (0.0, 0.1), (0.3 * np.sin(4.0), 0.1 * np.cos(8.0)), start_time=0.7, end_time=0.8)
    s = 150
    p2 = p.copy()
    p2[s + 1 :, 0] += 0.05 * (t[s + 1 :] - t[s])  # a different reference after the splice
    end = tuple(p2[-1])
    sub = solve_trunk_continued(
        t[s - 1 :], p2[s - 1 :], (), 1.0, h, tuple(full.pos[s - 1, :2]), tuple(full.pos[s, :2]), end,
        zmp_splice=tuple(full.zmp[s]), bump_time=1.0, end_time=0.8,
    )
    x = np.vstack([full.pos[: s - 1, :2], sub.pos[:, :2]])
    assert np.max(np.abs(x[: s + 2] - full.pos[: s + 2, :2])) < 1e-9  # x_{s-1}, x_s and x_{s+1}
    zmp = np.vstack([full.zmp[:s], sub.zmp[1:]])
    resid = x - (h / g) * second_difference(t, x) - zmp
    assert np.max(np.abs(resid[1:-1])) < 1e-9
    assert abs(x[-1, 0] - x[-2, 0]) < 1e-12 and np.allclose(x[-1], end)  # at rest at the end
    assert abs(sub.coefficients[0, 0]) > 1e-3  # the bump did something (the test can fail)


def test_continued_bvp_without_change_is_the_committed_solution():
    t = np.arange(0.0, 3.0 + 1e-9, 0.01)
    p = np.column_stack([0.2 * np.sin(2 * t), 0.05 * np.ones_like(t)])
    full = solve_trunk(t, p, (), 1.0, 0.55, (0.0, 0.05), tuple(p[-1]), start_time=0.5, end_time=0.5)
    s = 120
    sub = solve_trunk_continued(
        t[s - 1 :], full.zmp[s - 1 :] - full.correction[s - 1 :] * (t[s - 1 :, None] >= 2.5), (), 1.0, 0.55,
        tuple(full.pos[s - 1, :2]), tuple(full.pos[s, :2]), tuple(p[-1]), zmp_splice=tuple(full.zmp[s]),
        bump_time=0.5, end_time=0.5,
    )
    assert np.max(np.abs(sub.pos[:, :2] - full.pos[s - 1 :, :2])) < 1e-8
    assert np.max(np.abs(sub.coefficients[:, 0])) < 1e-8


def test_continuation_bases_are_c1_at_the_splice():
    t = np.linspace(0.0, 3.0, 3001)
    beta, rho = continuation_bases(t, 1.0, 1.0)
    assert np.all(beta[t < 1.0] == 0.0) and np.all(beta[t > 2.0] == 0.0) and beta.max() == pytest.approx(1.0)
    assert np.all(rho[t < 1.0] == 0.0) and rho[1000] == pytest.approx(1.0) and np.all(rho[t >= 2.0] == 0.0)
    assert np.max(np.abs(np.diff(beta))) < 5e-3  # no step anywhere


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"bump_time": 0.0}, "bump_time"),
        ({"bump_time": float("nan")}, "bump_time"),
        ({"end_time": 5.0}, "must fit"),
    ],
)
def test_continued_bvp_refuses_bad_input(kw, match):
    t = np.arange(0.0, 2.0 + 1e-9, 0.01)
    p = np.zeros((t.size, 2))
    args = {"bump_time": 0.5, "end_time": 0.5} | kw
    with pytest.raises(PlanningError, match=match):
        solve_trunk_continued(t, p, (), 1.0, 0.55, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), **args)
    with pytest.raises(PlanningError, match="x_splice"):
        solve_trunk_continued(t, p, (), 1.0, 0.55, (0.0, 0.0), (float("nan"), 0.0), (0.0, 0.0), bump_time=0.5)


# ---- continue_plan -----------------------------------------------------------------------------
def test_splice_points(old3m):
    bounds = splice_times(old3m)
    assert [k for k, _ in bounds] == [1, 2, 3]  # DS_4 closes the walk
    assert bounds[1][1] == pytest.approx(P.start_time + P.t_ss + P.step_time)
    assert splice_step_at(old3m, 1.0) == bounds[0]
    assert splice_step_at(old3m, 1.0, lead=1.0) == bounds[1]
    assert splice_step_at(old3m, 10.0) is None
    feet, nxt = feet_after(old3m, 2)
    assert nxt == RIGHT and feet[LEFT].x == pytest.approx(2 * P.step_length)


@pytest.mark.parametrize("model", ["three_mass", "whole_body"])
def test_unchanged_footsteps_reproduce_the_committed_plan(model, old3m, old_wb):
    old = old3m if model == "three_mass" else old_wb
    new = continue_plan(old, K, committed_footsteps(old)[K:], kinematics=KIN)
    assert new.summary["trunk_model"] == model
    assert new.t.size == old.t.size
    tol = 1e-6 if model == "three_mass" else 0.01  # the whole-body passes run again on the suffix
    assert np.max(np.abs(new.trunk_pos - old.trunk_pos)) < tol
    assert np.max(np.abs(new.q - old.q)) < (1e-6 if model == "three_mass" else 0.03)
    assert np.max(np.abs(new.zmp - old.zmp)) < 1e-6  # the same reference: no bump needed
    assert np.max(np.abs(new.summary["continuation_bump_m"])) < 1e-6


@pytest.fixture(scope="module")
def shorter(old_wb):
    p2 = replace(P, step_length=0.45)
    steps = continuation_footsteps(old_wb, K, p2, cmd=(0.45, 0.0, 0.0), n_steps=2, robot=ROBOT)
    return continue_plan(old_wb, K, steps, p2, kinematics=KIN)


@pytest.fixture(scope="module")
def turning(old_wb):
    steps = continuation_footsteps(old_wb, K, P, cmd=(0.3, 0.0, 0.3), n_steps=2, robot=ROBOT)
    return continue_plan(old_wb, K, steps, kinematics=KIN)


@pytest.mark.parametrize("case", ["shorter", "turning"])
def test_continuation_is_continuous_at_the_splice(case, old_wb, request):
    new = request.getfixturevalue(case)
    s = new.summary["splice_index"]
    assert new.t[s] == pytest.approx(new.summary["splice_time_s"])
    for name in ("trunk_pos", "trunk_vel", "trunk_acc", "q", "dq", "zmp"):
        a, b = np.asarray(getattr(old_wb, name)), np.asarray(getattr(new, name))
        assert np.array_equal(a[: s + 1], b[: s + 1]), name  # the committed samples, exactly
    for side in ("l_", "r_"):
        assert np.array_equal(np.asarray(old_wb.sole[side])[: s + 1], np.asarray(new.sole[side])[: s + 1])
    # position and velocity continuous: the first step after the splice is the committed one's
    assert _jump(old_wb, new, "trunk_pos", s) < 1e-9
    assert _jump(old_wb, new, "q", s) < 1e-9
    assert _jump(old_wb, new, "trunk_vel", s) < 1e-3  # [m/s] per sample (the plan's own: ~1.8e-2)
    assert _jump(old_wb, new, "dq", s) < 1e-2  # [rad/s] per sample (the plan's own: ~2.3)
    # ... and the walk after it differs (the test can fail)
    n = min(old_wb.t.size, new.t.size)
    assert np.max(np.abs(new.trunk_pos[:n] - old_wb.trunk_pos[:n])) > 0.02


@pytest.mark.parametrize("case", ["shorter", "turning"])
def test_zmp_equation_holds_after_the_splice(case, request):
    """Eq. (2.3) of the three-mass trunk and the new feet equals the (corrected) reference at
    every interior sample, the committed ones and the new ones alike; the reference stays in the
    support polygon within a millimetre and the published trunk tracks it (whole-body passes)."""
    new = request.getfixturevalue(case)
    pos3 = new.trunk_pos_three_mass
    acc3 = np.column_stack([second_difference(new.t, pos3[:, :2]), np.zeros(new.t.size)])
    masses = []
    for f in new.feet.values():
        p, _, a = f.point(0.0, ROBOT.ankle_height)
        masses.append(PointMass(ROBOT.leg_mass, p, a))
    z = multi_mass_zmp(masses + [PointMass(ROBOT.trunk_mass, pos3, acc3)])
    assert np.max(np.abs(z - new.zmp)[1:-1]) < 1e-6
    assert new.summary["min_zmp_margin_m"] > -2e-3
    assert new.summary["whole_body_correction_rms_m"][-1] < 5e-3
    assert np.max(np.abs(pos3[-1] - pos3[-2])) < 1e-9  # the three-mass trunk at rest at the end


def test_turning_continuation_turns(turning):
    yaw = 2.0 * np.arctan2(turning.trunk_quat[:, 2], turning.trunk_quat[:, 3])
    assert yaw[-1] > 0.3  # ~0.3 rad/s for two steps and the closing ones


def test_continuation_of_the_table71_plan(table71):
    """The make_plan walk (the thesis' ZMP design) continued with footstep planning: the ZMP at
    the splice is blended from the committed one (the designs differ by ~2.5 cm in y there)."""
    p2 = replace(table71.params, step_length=0.45)
    steps = continuation_footsteps(table71, 2, p2, cmd=(0.45, 0.0, 0.0), n_steps=2, robot=ROBOT)
    new = continue_plan(table71, 2, steps, p2, kinematics=KIN)
    s = new.summary["splice_index"]
    assert np.array_equal(new.q[: s + 1], table71.q[: s + 1])
    assert _jump(table71, new, "q", s) < 1e-9
    assert _jump(table71, new, "dq", s) < 1e-2
    # the reference has no step (its rate may change: the designs' DS profiles differ)
    assert np.max(np.abs(new.zmp[s + 1] - new.zmp[s])) < 5e-3  # [m] per sample (the plan's own: 2.3 mm)
    # the new plan ends long before the committed one: its whole-body correction still ends at the
    # standing offset (not the walking one of the committed plan at that time: a 50 m/s² spike)
    assert new.t[-1] < table71.t[-1] - 2.0
    assert new.summary["max_trunk_acc_m_s2"] < 1.2 * table71.summary["max_trunk_acc_m_s2"]
    def stand_offset(plan):  # the trunk at the end relative to the feet's midpoint
        return plan.trunk_pos[-1, :2] - 0.5 * (plan.sole["l_"][-1, :2] + plan.sole["r_"][-1, :2])

    assert np.max(np.abs(stand_offset(new) - stand_offset(table71))) < 5e-3


def test_continuation_refuses_what_it_cannot_do(old3m):
    steps = committed_footsteps(old3m)[K:]
    with pytest.raises(PlanningError, match="step_time"):
        continue_plan(old3m, K, steps, replace(P, step_time=1.2), kinematics=KIN)
    with pytest.raises(PlanningError, match="splice_step = 4"):
        continue_plan(old3m, 4, steps, kinematics=KIN)
    with pytest.raises(PlanningError, match="at least one"):
        continue_plan(old3m, K, [], kinematics=KIN)
    with pytest.raises(InfeasibleGaitError, match="alternate"):
        continue_plan(old3m, K, committed_footsteps(old3m)[K - 1 :], kinematics=KIN)
    with pytest.raises(PlanningError, match="trunk model"):
        continue_plan(old3m, K, steps, kinematics=KIN, whole_body_iterations=3)
    far = [replace(steps[0], x=steps[0].x + 0.5)] + steps[1:]
    with pytest.raises(InfeasibleGaitError, match="step_length"):
        continue_plan(old3m, K, far, kinematics=KIN)
