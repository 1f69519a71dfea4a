"""The planner's shortcuts of stop 26 (issue #13 item 4) change no bit of a plan: every array of
make_plan / plan_footsteps / continue_plan made with them equals, with ``np.array_equal``, the
plan made without them -- the whole-body ZMP through ``RobotKinematics.whole_body_zmp`` on each
call instead of the prepared evaluator (heeltoe_model.whole_body_zmp), and the final IK solved
again instead of reusing the whole-body correction's last unsaturated pass."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from plan_fingerprint import plan_arrays  # noqa: E402

from heeltoe_model.footstep import LEFT  # noqa: E402
from heeltoe_model.inverse_kinematics import AnalyticLegIK  # noqa: E402
from heeltoe_model.walk_params import WalkParams  # noqa: E402


class PlainKinematics:
    """A RobotKinematics without the prepared evaluator: whole_body_zmp per call."""

    def __init__(self, kin):
        self._kin = kin

    def __getattr__(self, name):
        return getattr(self._kin, name)

    def whole_body_zmp(self, *args, **kw):
        return self._kin.whole_body_zmp(*args, **kw)


class OtherAnalyticIK(AnalyticLegIK):
    """The same analytic IK under another type: make_plan solves the final IK again."""


def _assert_identical(a, b):
    x, y = plan_arrays(a), plan_arrays(b)
    assert set(x) == set(y)
    diff = [k for k in x if x[k].shape != y[k].shape or not np.array_equal(x[k], y[k])]
    assert not diff, f"arrays differ: {diff}"
    skip = ("planning_time_ms", "timing_ms")
    assert {k: v for k, v in a.summary.items() if k not in skip} == {k: v for k, v in b.summary.items() if k not in skip}


@pytest.mark.parametrize(
    "params", [WalkParams(), WalkParams(step_length=0.5, step_time=1.2, double_support_ratio=0.2)], ids=["table71", "gait2"]
)
def test_make_plan_bit_identical_without_the_shortcuts(robot, kin, params):
    from heeltoe_planner.plan import make_plan

    fast = make_plan(params, robot, kinematics=kin)
    slow = make_plan(params, robot, kinematics=PlainKinematics(kin), ik=OtherAnalyticIK(robot))
    assert fast.summary["trunk_model"] == "whole_body"
    _assert_identical(fast, slow)


def test_turning_and_continued_plans_bit_identical_without_the_shortcuts(robot, kin):
    from heeltoe_planner.commands import velocity_footsteps
    from heeltoe_planner.continuation import continuation_footsteps, continue_plan
    from heeltoe_planner.plan import make_plan
    from heeltoe_planner.turning import plan_footsteps, stand_feet

    plain = PlainKinematics(kin)
    p4 = WalkParams(n_steps=4)
    steps = velocity_footsteps(stand_feet(p4), LEFT, (0.3, 0.0, 0.3), p4, 4, then_rest=True, robot=robot)
    _assert_identical(
        plan_footsteps(steps, p4, robot, kinematics=kin, whole_body_iterations=3),
        plan_footsteps(steps, p4, robot, kinematics=plain, whole_body_iterations=3),
    )
    base = make_plan(WalkParams(), robot, kinematics=kin)
    steps = continuation_footsteps(base, 3, base.params, cmd=(0.4, 0.0, 0.1), n_steps=3, robot=robot)
    _assert_identical(
        continue_plan(base, 3, steps, kinematics=kin),
        continue_plan(base, 3, steps, kinematics=plain, ik=OtherAnalyticIK(robot)),
    )


def test_saturated_flag_and_same_model(robot):
    ik, sat = AnalyticLegIK(robot), AnalyticLegIK(robot, saturate=True)
    assert sat.same_model(ik) and ik.same_model(sat) and not sat.same_model(OtherAnalyticIK(robot))
    n = 50
    R = np.tile(np.eye(3), (n, 1, 1))
    hip = ik.geometry.hip_point("l_")
    p = hip + np.column_stack([np.linspace(-0.05, 0.05, n), np.zeros(n), np.full(n, -0.55)])
    q_sat, flag = sat.solve_many_flagged("l_", R, p)
    assert not flag and np.array_equal(q_sat, ik.solve_many("l_", R, p))
    p[7, 2] = hip[2] - 2.0  # out of reach: pulled onto the sphere
    assert sat.solve_many_flagged("l_", R, p)[1]


def test_zmp_evaluate_memo_returns_fresh_copies(robot):
    """ZmpTrajectory.evaluate keeps its last answer: the same numbers as evaluating anew, and
    the caller's array is its own (writing into it changes no later answer)."""
    from heeltoe_planner.gait import plan_gait
    from heeltoe_planner.zmp_interpolation import interpolate_zmp

    traj = interpolate_zmp(plan_gait(WalkParams(), robot), robot)
    t = traj.gait.sample_times()
    a = traj.evaluate(t)
    b = traj.evaluate(t.copy())
    assert np.array_equal(a, b) and a is not b
    a[:] = 0.0
    assert np.array_equal(traj.evaluate(t), b)
    assert np.array_equal(traj.evaluate(t[::2]), b[::2])  # another grid: evaluated anew
    assert np.array_equal(traj.evaluate(t), traj._eval(t, 0, True))
