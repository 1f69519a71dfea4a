"""Receding-horizon plan updates (heeltoe_planner.online, issue #14), ROS-free: short plans with
the three-mass trunk (whole_body_iterations 0) to keep the tests fast."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from heeltoe_model.footstep import LEFT, RIGHT
from heeltoe_model.kinematics import RobotKinematics
from heeltoe_model.robot import load_robot
from heeltoe_model.walk_params import PlanningError, WalkParams
from heeltoe_planner.continuation import committed_footsteps, feet_after
from heeltoe_planner.online import Intent, RecedingHorizon, is_zero, straight_continuation
from heeltoe_planner.turning import plan_footsteps, straight_footsteps

ROBOT = load_robot()
KIN = RobotKinematics(ROBOT)
P = WalkParams(n_steps=6)
RH = RecedingHorizon(ROBOT, kinematics=KIN, horizon_steps=2, plan_kw={"whole_body_iterations": 0})


@pytest.fixture(scope="module")
def fixed():
    return plan_footsteps(straight_footsteps(P), P, ROBOT, kinematics=KIN, whole_body_iterations=0)


def test_zero_command_from_rest_plans_nothing_and_a_turn_starts_a_walk():
    assert RH.from_rest((0.0, 0.0, 0.0), P) is None
    plan = RH.from_rest((0.0, 0.0, 0.4), P)
    steps = committed_footsteps(plan)
    assert len(steps) == 2 + 2  # the horizon, then the steps to rest
    assert steps[-1].yaw == pytest.approx(steps[-2].yaw) and steps[-1].yaw > 0.3  # side by side, turned
    assert np.allclose(plan.trunk_pos[0, :2], plan.trunk_pos[1, :2])  # from rest


def test_a_step_length_change_continues_the_fixed_walk(fixed):
    p2 = replace(P, step_length=0.45)
    steps = straight_continuation(fixed, 2, p2)
    assert [f.side for f in steps] == [RIGHT, LEFT, RIGHT, LEFT]  # n_steps = 6 in all
    xs = [f.x for f in steps]
    assert np.allclose(np.diff([2 * P.step_length] + xs[:3]), 0.45) and xs[3] == pytest.approx(xs[2])
    assert all(abs(abs(f.y) - 0.5 * P.step_width) < 1e-12 for f in steps)
    u = RH.update(fixed, 1.5, Intent("params", None, p2))
    assert u.summary["splice_step"] == 2  # DS_1 starts at 1.6 s: less than lead_time = 0.5 s ahead
    assert u.sole["l_"][-1, 0] == pytest.approx(xs[3])


def test_a_zero_command_brings_the_walk_to_rest_once(fixed):
    stop = Intent("cmd", (0.0, 0.0, 0.0), P)
    u = RH.update(fixed, 1.0, stop)
    steps = committed_footsteps(u)
    k = u.summary["splice_step"]
    assert k == 1 and len(steps) == k + 2  # the two steps to rest: feet side by side
    feet, _ = feet_after(u, len(steps))
    assert feet[LEFT].x == pytest.approx(feet[RIGHT].x)
    assert RH.update(u, 1.0, stop) is None  # it comes to rest there already
    assert RH.update(fixed, 20.0, stop) is None  # no step boundary left


def test_due():
    cmd = Intent("cmd", (0.3, 0.0, 0.0), P)
    assert not RH.due(None, None, cmd, None, None)
    plan = object()
    assert RH.due(plan, Intent("cmd", (0.2, 0.0, 0.0), P), cmd, 1.0, 2.6)  # command changed
    assert not RH.due(plan, Intent("cmd", (0.3005, 0.0, 0.0), P), cmd, 1.0, 2.6)  # within tolerance
    assert RH.due(plan, cmd, cmd, 2.6, 2.6)  # the walk reached the last splice: recede by a step
    assert not RH.due(plan, cmd, cmd, 2.0, 2.6)
    assert RH.due(plan, cmd, Intent("cmd", (0.3, 0.0, 0.0), replace(P, step_length=0.5)), 2.0, 2.6)  # parameters
    stop = Intent("cmd", (0.0, 0.0, 0.0), P)
    assert not RH.due(plan, stop, stop, 5.0, 2.6)  # a stop is planned once
    assert is_zero((0.0, 5e-4, 0.0)) and not is_zero((0.0, 0.0, 0.01))


@pytest.mark.parametrize("kw, word", [({"horizon_steps": 0}, "horizon_steps"), ({"horizon_steps": True}, "horizon_steps"),
                                      ({"lead_time": float("nan")}, "lead_time"), ({"lead_time": -1.0}, "lead_time")])
def test_bad_options_are_refused(kw, word):
    with pytest.raises(PlanningError, match=word):
        RecedingHorizon(ROBOT, **kw)


def test_bad_intent_is_refused(fixed):
    with pytest.raises(PlanningError, match="intent kind"):
        RH.update(fixed, 1.0, Intent("dance", None, P))


def test_a_goal_while_walking_replaces_the_walk_from_the_next_step(fixed):
    goal = (1.2, 0.3, 0.4)
    u = RH.update(fixed, 1.0, Intent("goal", goal, P))
    k = u.summary["splice_step"]
    assert k == 1
    steps = committed_footsteps(u)
    assert steps[:k] == committed_footsteps(fixed)[:k]
    feet, _ = feet_after(u, len(steps))
    mid = (0.5 * (feet[LEFT].x + feet[RIGHT].x), 0.5 * (feet[LEFT].y + feet[RIGHT].y))
    assert np.hypot(mid[0] - goal[0], mid[1] - goal[1]) < 1e-6  # the body reaches the goal exactly
    assert feet[LEFT].yaw == pytest.approx(goal[2]) and feet[RIGHT].yaw == pytest.approx(goal[2])


def test_an_update_planned_too_slowly_is_not_in_time(fixed):
    """in_time: the splice must still be SPLICE_MARGIN ahead of the walk when planning ends."""
    from heeltoe_planner.online import SPLICE_MARGIN

    u = RH.update(fixed, 1.5, Intent("params", None, replace(P, step_length=0.45)))
    splice = float(u.summary["splice_time_s"])
    assert RH.in_time(u, 1.5) and RH.in_time(u, splice - SPLICE_MARGIN)
    assert not RH.in_time(u, splice - SPLICE_MARGIN + 1e-3) and not RH.in_time(u, splice + 0.1)
    assert RH.in_time(fixed, 100.0)  # a plan from rest has no splice: always in time
