"""Footstep plans with yaw (turning.py, issue #14): plan-level checks in process, no ROS.

One plan per case, shared by the assertions (module fixtures): a 90° turn in place, a curved
walk (constant v_x, ω_z), a 0.5 m side step, the table 7.1 footsteps through plan_footsteps and
the table 7.1 plan of make_plan itself.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from heeltoe_model.footstep import LEFT, RIGHT, Footstep
from heeltoe_model.inverse_kinematics import make_ik
from heeltoe_model.kinematics import RobotKinematics
from heeltoe_model.robot import load_robot
from heeltoe_model.walk_params import InfeasibleGaitError, PlanningError, WalkParams
from heeltoe_planner.commands import goal_footsteps, velocity_footsteps
from heeltoe_planner.plan import Plan, make_plan
from heeltoe_planner.support_polygon import signed_distances
from heeltoe_planner.turning import (
    YawedFootTrajectory,
    check_footsteps,
    plan_footsteps,
    stand_feet,
    straight_footsteps,
)

ROBOT = load_robot()
KIN = RobotKinematics(ROBOT)
IK = make_ik("analytic", ROBOT)
P = WalkParams()
CASES = ("turn90", "curve", "side", "straight_list", "table71")


def _steps(case: str) -> list[Footstep]:
    feet = stand_feet(P)
    if case == "turn90":
        return goal_footsteps(feet, LEFT, (0.0, 0.0, 0.5 * math.pi), P)
    if case == "curve":
        return velocity_footsteps(feet, RIGHT, (0.4, 0.0, 0.2), P, 6, then_rest=True, robot=ROBOT)
    if case == "side":  # 0.1 m/s x 1 s x 5 steps = 0.5 m to the left
        return velocity_footsteps(feet, LEFT, (0.0, 0.1, 0.0), P, 5, then_rest=True, robot=ROBOT)
    return straight_footsteps(WalkParams(n_steps=4))


@pytest.fixture(scope="module", params=CASES)
def case_plan(request: pytest.FixtureRequest) -> tuple[str, Plan]:
    case = request.param
    if case == "table71":
        return case, make_plan(P, ROBOT, kinematics=KIN, ik=IK, whole_body=False)
    params = WalkParams(n_steps=4) if case == "straight_list" else P
    return case, plan_footsteps(_steps(case), params, ROBOT, kinematics=KIN, ik=IK)


def _foot_yaw(plan: Plan, side: str) -> np.ndarray:
    f = plan.feet[side]
    return f.yaw if isinstance(f, YawedFootTrajectory) else np.zeros(plan.t.size)


def _base_yaw(plan: Plan) -> np.ndarray:
    qz, qw = plan.trunk_quat[:, 2], plan.trunk_quat[:, 3]
    return 2.0 * np.arctan2(qz, qw)


def test_zmp_inside_rotated_support_polygons(case_plan: tuple[str, Plan]) -> None:
    _, plan = case_plan
    mode = "thesis" if plan.params.heel_toe else "hull"
    d = signed_distances(plan.gait, plan.t, plan.zmp, mode=mode)
    assert d.min() > -1e-9
    for side in (LEFT, RIGHT):  # the polygons are the feet's own (yawed) rectangles
        for f in plan.gait.footsteps[side]:
            c = f.corners(ROBOT)
            heading = c[1] - c[0]  # heel-right -> toe-right corner: along the foot
            assert math.atan2(heading[1], heading[0]) == pytest.approx(math.atan2(math.sin(f.yaw), math.cos(f.yaw)))


def test_fk_reproduces_planned_foot_poses(case_plan: tuple[str, Plan]) -> None:
    """FK(q) of the planned joints puts each sole at the planned position (1 mm) and yaw / pitch (0.01 rad)."""
    _check_fk(case_plan[1])


def _check_fk(plan: Plan) -> None:
    psi_b = _base_yaw(plan)
    cb, sb = np.cos(psi_b), np.sin(psi_b)
    for j, side in enumerate((LEFT, RIGHT)):
        R, p = KIN.leg_fk_many(side, plan.q[:, 6 * j : 6 * j + 6])
        world = plan.trunk_pos + np.column_stack([cb * p[:, 0] - sb * p[:, 1], sb * p[:, 0] + cb * p[:, 1], p[:, 2]])
        assert np.abs(world - plan.sole[side][:, :3]).max() < 1e-3
        yaw = psi_b + np.arctan2(R[:, 1, 0], R[:, 0, 0])
        pitch = np.arctan2(-R[:, 2, 0], R[:, 2, 2])
        d_yaw = np.angle(np.exp(1j * (yaw - _foot_yaw(plan, side))))
        assert np.abs(d_yaw).max() < 0.01
        assert np.abs(pitch - plan.sole[side][:, 3]).max() < 0.01


def test_joint_limits_and_velocities(case_plan: tuple[str, Plan]) -> None:
    _, plan = case_plan
    for j, side in enumerate((LEFT, RIGHT)):
        lo, hi = KIN.leg_joint_limits(side)
        q = plan.q[:, 6 * j : 6 * j + 6]
        assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)
    # the analytic joint velocities (eq. 6.13 with the yawed trunk) match the joints' finite differences
    fd = np.gradient(plan.q, plan.t, axis=0)[2:-2]
    err = np.abs(fd - plan.dq[2:-2])
    assert np.median(err) < 1e-3 and err.max() < 0.2


def test_trunk_follows_the_footsteps(case_plan: tuple[str, Plan]) -> None:
    case, plan = case_plan
    lf, rf = plan.sole[LEFT], plan.sole[RIGHT]
    mid = 0.5 * (lf[:, :2] + rf[:, :2])
    gap = np.linalg.norm(plan.trunk_pos[:, :2] - mid, axis=1)
    assert gap.max() < 0.3  # never further than half a step from the feet
    last = plan.gait.phases[-1].feet
    end = 0.5 * np.array([last[LEFT].x + last[RIGHT].x, last[LEFT].y + last[RIGHT].y])
    assert np.abs(plan.trunk_pos[-1, :2] - end).max() < 1e-9  # ends at rest over the final feet
    assert np.abs(plan.trunk_vel[-1]).max() < 1e-9 and np.abs(plan.trunk_vel[0]).max() < 1e-9
    psi_b = _base_yaw(plan)
    mean = 0.5 * (_foot_yaw(plan, LEFT) + _foot_yaw(plan, RIGHT))
    assert np.abs(np.angle(np.exp(1j * (psi_b - mean)))).max() < 1e-9
    # hip yaw: half the angle between the feet (at most max_step_yaw / 2 per leg)
    assert np.abs(plan.q[:, [0, 6]]).max() <= 0.5 * P.max_step_yaw + 0.1


def test_case_specific_figures(case_plan: tuple[str, Plan]) -> None:
    case, plan = case_plan
    last = plan.gait.phases[-1].feet
    if case == "turn90":
        assert last[LEFT].yaw == pytest.approx(0.5 * math.pi) and last[RIGHT].yaw == pytest.approx(0.5 * math.pi)
        assert math.hypot(0.5 * (last[LEFT].x + last[RIGHT].x), 0.5 * (last[LEFT].y + last[RIGHT].y)) < 1e-9
        assert plan.summary["rolling_steps"] == 0  # in place: feet flat
    elif case == "side":
        assert 0.5 * (last[LEFT].y + last[RIGHT].y) == pytest.approx(0.5)
        assert abs(last[LEFT].x) < 1e-9 and abs(last[RIGHT].yaw) < 1e-9
    elif case == "curve":
        assert last[LEFT].yaw == pytest.approx(last[RIGHT].yaw)  # at rest: parallel feet
        assert last[LEFT].yaw == pytest.approx(6 * 0.2 * P.step_time)
        assert plan.summary["rolling_steps"] >= 3  # heel-toe on the curve
    elif case == "straight_list":
        ref = make_plan(WalkParams(n_steps=4), ROBOT, kinematics=KIN, ik=IK, whole_body=False)
        for side in (LEFT, RIGHT):
            assert [(f.x, f.y, f.yaw) for f in plan.gait.footsteps[side]] == [
                (f.x, f.y, f.yaw) for f in ref.gait.footsteps[side]
            ]
            # the same heel-toe foot motion (the ZMP reference differs: no thesis lateral quadratic)
            assert np.abs(plan.sole[side] - ref.sole[side]).max() < 1e-9


def _refused(steps: list[Footstep], match: str, params: WalkParams = P) -> None:
    with pytest.raises(PlanningError, match=match):
        check_footsteps(steps, stand_feet(params), params, ROBOT)


def test_refuses_what_the_legs_cannot_do() -> None:
    w = P.step_width
    _refused([Footstep(0.0, w / 2, 0.5, LEFT)], "max_step_yaw")
    _refused([Footstep(0.7, -w / 2, 0.0, RIGHT)], "step_length")
    _refused([Footstep(0.0, -0.2, 0.0, LEFT)], "cross")
    _refused([Footstep(0.0, w / 2 + 0.3, 0.0, LEFT)], "max_lateral_step")
    _refused([Footstep(0.0, -w / 2 + 0.1, 0.0, RIGHT)], "collide")  # 0.13 m apart: soles overlap
    _refused([Footstep(0.3, -w / 2, 0.0, RIGHT), Footstep(0.6, -w / 2, 0.0, RIGHT)], "twice")
    _refused([Footstep(math.nan, -w / 2, 0.0, RIGHT)], "finite")
    # a toe-in turn of the trailing foot with a narrow stance hits the stance foot
    _refused([Footstep(0.0, -0.16 + w / 2, -0.4, RIGHT)], "collide")
    with pytest.raises(InfeasibleGaitError, match="max_step_yaw"):
        plan_footsteps([Footstep(0.0, w / 2, 0.5, LEFT)], P, ROBOT, kinematics=KIN, ik=IK)


def test_new_limits_are_validated() -> None:
    with pytest.raises(PlanningError, match="max_step_yaw"):
        WalkParams(max_step_yaw=1.5)
    with pytest.raises(PlanningError, match="max_lateral_step"):
        WalkParams(max_lateral_step=-0.1)
    with pytest.raises(PlanningError, match="max_step_yaw"):
        WalkParams(max_step_yaw=math.nan)


def test_whole_body_correction_of_a_curved_plan() -> None:
    """The yawed whole-body correction converges and keeps the feet where they were planned."""
    steps = velocity_footsteps(stand_feet(P), RIGHT, (0.4, 0.0, 0.2), P, 2, then_rest=True, robot=ROBOT)
    plan = plan_footsteps(steps, P, ROBOT, kinematics=KIN, ik=IK, whole_body_iterations=2)
    hist = plan.summary["whole_body_correction_rms_m"]
    assert hist[-1] < 0.1 * hist[0] and hist[-1] < 0.005
    _check_fk(plan)
    assert plan.whole_body_zmp is not None


@pytest.mark.parametrize("cmd", [(1.0, 0.0, 1.0), (0.0, 1.0, -1.0), (-1.0, 0.0, 0.0), (1.0, -1.0, 1.0)])
def test_clipped_commands_give_plannable_footsteps(cmd: tuple[float, float, float]) -> None:
    """The generators' extreme (clipped) commands stay within the legs' reach and joint limits."""
    steps = velocity_footsteps(stand_feet(P), LEFT, cmd, P, 3, then_rest=True, robot=ROBOT)
    plan = plan_footsteps(steps, P, ROBOT, kinematics=KIN, ik=IK)
    for j, side in enumerate((LEFT, RIGHT)):
        lo, hi = KIN.leg_joint_limits(side)
        assert np.all(plan.q[:, 6 * j : 6 * j + 6] >= lo - 1e-9) and np.all(plan.q[:, 6 * j : 6 * j + 6] <= hi + 1e-9)
    assert plan.summary["min_zmp_margin_m"] > -1e-9


def test_steps_out_of_the_legs_reach_are_refused_by_the_ik() -> None:
    """A step the limits allow but the legs can't reach at this trunk height: refused, with the reason."""
    long = WalkParams(step_length=1.2)
    with pytest.raises(InfeasibleGaitError, match="inverse kinematics|eq. \\(4.1\\)"):
        plan_footsteps([Footstep(1.2, -0.5 * long.step_width, 0.0, RIGHT)], long, ROBOT, kinematics=KIN, ik=IK)
