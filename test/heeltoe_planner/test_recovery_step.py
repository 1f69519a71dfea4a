"""Recovery steps as plan updates (issue #15, heeltoe_planner.step_adjust): the moved footstep
within the legs' limits, the continuation that carries it, the rest of the walk unchanged."""

from __future__ import annotations

import numpy as np
import pytest

from heeltoe_model.footstep import LEFT, RIGHT, Footstep
from heeltoe_model.walk_params import PlanningError, WalkParams
from heeltoe_planner import step_adjust as sa
from heeltoe_planner.continuation import committed_footsteps
from heeltoe_planner.plan import make_plan

P = WalkParams(n_steps=4)


@pytest.fixture(scope="module")
def plan(robot, kin):
    return make_plan(P, robot, kinematics=kin)


STANCE = Footstep(1.2, 0.115, 0.0, LEFT)
PLANNED = Footstep(1.8, -0.115, 0.0, RIGHT)


def test_moved_footstep_is_the_planned_one_plus_d_within_the_limits(robot):
    f = sa.moved_footstep(STANCE, PLANNED, (-0.1, -0.05), P, robot)
    assert (f.x, f.y, f.yaw, f.side) == (pytest.approx(1.7), pytest.approx(-0.165), 0.0, RIGHT)
    assert isinstance(f.x, float)
    # lateral: never narrower than step_width (nor the planned width), never wider than w + max_lateral_step
    inner = sa.moved_footstep(STANCE, PLANNED, (0.0, 0.5), P, robot)
    assert STANCE.y - inner.y == pytest.approx(P.step_width)
    narrow = Footstep(1.8, 0.115 - 0.18, 0.0, RIGHT)  # planned 0.18 m beside the stance: kept, not narrowed
    assert STANCE.y - sa.moved_footstep(STANCE, narrow, (0.0, 0.5), P, robot).y == pytest.approx(0.18)
    tight = Footstep(1.8, 0.115 - 0.1, 0.0, RIGHT)  # planned closer than the soles allow: pushed out to them
    assert STANCE.y - sa.moved_footstep(STANCE, tight, (0.0, 0.0), P, robot).y == pytest.approx(
        robot.foot_width + sa.FOOT_CLEARANCE)
    outer = sa.moved_footstep(STANCE, PLANNED, (0.0, -0.5), P, robot)
    assert STANCE.y - outer.y == pytest.approx(P.step_width + P.max_lateral_step)
    # forward: at most the reach
    far = sa.moved_footstep(STANCE, PLANNED, (0.5, 0.0), P, robot, reach=0.7)
    assert far.x - STANCE.x == pytest.approx(0.7)
    back = sa.moved_footstep(STANCE, PLANNED, (-2.0, 0.0), P, robot, reach=0.7)
    assert back.x - STANCE.x == pytest.approx(-0.7)
    # in the stance frame: a turned stance foot
    turned = Footstep(0.0, 0.0, np.pi / 2, LEFT)
    f2 = sa.moved_footstep(turned, Footstep(0.23, 0.6, np.pi / 2, RIGHT), (0.0, 0.0), P, robot)
    assert (f2.x, f2.y) == (pytest.approx(0.23), pytest.approx(0.6))  # 0.6 ahead, 0.23 to the right: kept
    f3 = sa.moved_footstep(turned, Footstep(0.23, 0.6, np.pi / 2, RIGHT), (0.2, 0.0), P, robot)
    assert (f3.x, f3.y) == (pytest.approx(0.43), pytest.approx(0.6))  # outwards: up to w + max_lateral_step


def test_moved_footstep_refuses_bad_input(robot):
    with pytest.raises(PlanningError, match="step displacement"):
        sa.moved_footstep(STANCE, PLANNED, (float("nan"), 0.0), P, robot)
    with pytest.raises(PlanningError, match="must be the two feet"):
        sa.moved_footstep(STANCE, Footstep(1.8, 0.1, 0.0, LEFT), (0.0, 0.0), P, robot)
    with pytest.raises(PlanningError, match="reach"):
        sa.moved_footstep(STANCE, PLANNED, (0.0, 0.0), P, robot, reach=0.0)


def test_recovery_footsteps_raise_step_length_only_when_needed(plan, robot):
    steps, checked = sa.recovery_footsteps(plan, 2, (0.0, -0.05), P, robot)  # outwards
    assert checked == P and steps[1:] == committed_footsteps(plan)[3:]
    steps, checked = sa.recovery_footsteps(plan, 2, (0.05, 0.0), P, robot)
    # footstep 3 lands 0.65 m ahead of footstep 2 (x = 1.2)
    assert checked.step_length == pytest.approx(0.65, abs=1e-6)
    assert checked.step_time == P.step_time
    with pytest.raises(PlanningError, match="walk is closing"):
        sa.recovery_footsteps(plan, 4, (0.0, 0.0), P, robot)
    with pytest.raises(PlanningError, match="footstep 4 is the walk's last"):
        sa.recovery_footsteps(plan, 3, (0.0, -0.1), P, robot)


def test_recovery_update_moves_the_next_free_footstep_and_keeps_the_rest(plan, robot, kin):
    """Pushed at 2.15 s (mid SS_2): the update splices at DS_2 (2.6 s), footstep 3 moves, 4 stays."""
    up = sa.recovery_update(plan, 2.15, (0.0, -0.1), robot, kinematics=kin)  # footstep 3 (right) outwards
    assert up.summary["splice_time_s"] == pytest.approx(2.6)
    assert up.summary["recovery_step"] == 3
    old, new = committed_footsteps(plan), committed_footsteps(up)
    assert new[:2] == old[:2] and new[3:] == old[3:]
    assert (new[2].x, new[2].y) == (pytest.approx(old[2].x), pytest.approx(old[2].y - 0.1))
    assert up.summary["recovery_footstep"][:2] == (pytest.approx(new[2].x), pytest.approx(new[2].y))
    n = int(round(2.6 / P.sample_time))
    assert np.array_equal(up.q[: n + 1], plan.q[: n + 1])  # the running plan up to the splice, bit for bit
    assert up.t[-1] == pytest.approx(plan.t[-1])  # the same timeline: no timing change


def test_recovery_update_halves_an_infeasible_move(plan, robot, kin):
    """0.2 m forward (a 0.8 m step at 0.55 m trunk height) is not plannable: 0.1, then 0.05 m is."""
    up = sa.recovery_update(plan, 2.15, (0.2, 0.0), robot, kinematics=kin)
    moved = committed_footsteps(up)[2].x - committed_footsteps(plan)[2].x
    assert 0.0 < moved < 0.2 - 1e-9 and moved in (pytest.approx(0.1), pytest.approx(0.05))


def test_recovery_update_needs_a_step_boundary_ahead(plan, robot, kin):
    with pytest.raises(PlanningError, match="walk is closing"):
        sa.recovery_update(plan, 4.5, (0.0, 0.0), robot, kinematics=kin)
    with pytest.raises(PlanningError, match="walk's last"):
        sa.recovery_update(plan, 3.15, (0.0, 0.1), robot, kinematics=kin)  # SS_3: footstep 4 closes the walk
    with pytest.raises(PlanningError, match="tau"):
        sa.recovery_update(plan, float("nan"), (0.0, 0.0), robot, kinematics=kin)
