"""Command -> footsteps generators (commands.py, issue #14): velocity commands and goal poses."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from heeltoe_model.footstep import LEFT, RIGHT, Footstep
from heeltoe_model.robot import load_robot
from heeltoe_model.walk_params import PlanningError, WalkParams
from heeltoe_planner.commands import (
    body_pose,
    clip_displacement,
    goal_footsteps,
    velocity_footsteps,
)
from heeltoe_planner.turning import check_footsteps, relative_pose, stand_feet

ROBOT = load_robot()
P = WalkParams()


def _walk(feet: dict[str, Footstep], steps: list[Footstep]) -> dict[str, Footstep]:
    cur = dict(feet)
    for f in steps:
        cur[f.side] = f
    return cur


def _side_by_side(feet: dict[str, Footstep]) -> bool:
    fwd, lat, dyaw = relative_pose(feet[RIGHT], feet[LEFT])
    return abs(fwd) < 1e-9 and abs(lat - P.step_width) < 1e-9 and abs(dyaw) < 1e-9


def test_zero_command_at_rest_gives_no_steps() -> None:
    assert velocity_footsteps(stand_feet(P), RIGHT, (0.0, 0.0, 0.0), P) == []


def test_zero_command_comes_to_rest_side_by_side() -> None:
    feet = stand_feet(P)
    steps = velocity_footsteps(feet, RIGHT, (0.5, 0.05, 0.1), P, 3)
    cur = _walk(feet, steps)
    rest = velocity_footsteps(cur, LEFT, (0.0, 0.0, 0.0), P)
    assert 1 <= len(rest) <= 2
    check_footsteps(steps + rest, feet, P, ROBOT)
    assert _side_by_side(_walk(cur, rest))
    assert velocity_footsteps(_walk(cur, rest), RIGHT, (0.0, 0.0, 0.0), P) == []


def test_forward_command_walks_the_commanded_speed() -> None:
    feet = stand_feet(P)
    steps = velocity_footsteps(feet, RIGHT, (0.4, 0.0, 0.0), P, 6)
    assert [f.side for f in steps] == [RIGHT, LEFT] * 3
    assert [round(f.x, 9) for f in steps] == [round(0.4 * k, 9) for k in range(1, 7)]
    assert all(abs(f.y) == pytest.approx(0.5 * P.step_width) for f in steps)
    check_footsteps(steps, feet, P, ROBOT)


def test_commands_are_clipped_to_the_gait_limits() -> None:
    assert clip_displacement((5.0, 5.0, 5.0), P) == (P.step_length, 0.5 * P.max_lateral_step, 0.5 * P.max_step_yaw)
    assert clip_displacement((-5.0, -5.0, -5.0), P) == (
        -0.5 * P.step_length, -0.5 * P.max_lateral_step, -0.5 * P.max_step_yaw,
    )
    with pytest.raises(PlanningError, match="finite"):
        velocity_footsteps(stand_feet(P), RIGHT, (math.nan, 0.0, 0.0), P)
    with pytest.raises(PlanningError, match="finite"):
        goal_footsteps(stand_feet(P), RIGHT, (1.0, math.inf, 0.0), P)


@settings(max_examples=60, deadline=None)
@given(
    vx=st.floats(-1.0, 1.0), vy=st.floats(-0.5, 0.5), wz=st.floats(-1.0, 1.0), first=st.sampled_from([LEFT, RIGHT])
)
def test_velocity_footsteps_are_always_walkable(vx: float, vy: float, wz: float, first: str) -> None:
    """Any command (clipped) gives footsteps that pass check_footsteps, also when it stops."""
    feet = stand_feet(P)
    steps = velocity_footsteps(feet, first, (vx, vy, wz), P, 6, then_rest=True, robot=ROBOT)
    check_footsteps(steps, feet, P, ROBOT)
    assert _side_by_side(_walk(feet, steps))


@pytest.mark.parametrize(
    "goal",
    [(2.0, 0.0, 0.0), (0.0, 0.0, 0.5 * math.pi), (1.0, 1.0, 0.5 * math.pi), (-1.0, 0.5, math.pi), (0.2, -0.1, -0.3)],
)
def test_goal_footsteps_end_at_the_goal(goal: tuple[float, float, float]) -> None:
    feet = stand_feet(P)
    steps = goal_footsteps(feet, RIGHT, goal, P, robot=ROBOT)
    check_footsteps(steps, feet, P, ROBOT)
    end = _walk(feet, steps)
    bx, by, bpsi = body_pose(end)
    assert bx == pytest.approx(goal[0], abs=1e-9) and by == pytest.approx(goal[1], abs=1e-9)
    assert math.remainder(bpsi - goal[2], 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    assert _side_by_side(end)


def test_goal_turns_towards_it_first_then_walks() -> None:
    feet = stand_feet(P)
    steps = goal_footsteps(feet, LEFT, (0.0, 2.0, 0.0), P)  # 90° to the left, then back to heading 0
    yaws = [f.yaw for f in steps]
    first_forward = next(i for i, f in enumerate(steps) if math.hypot(f.x, f.y) > 0.5)
    assert max(yaws[:first_forward]) > 1.2  # turned (close to 90°) before walking away
    assert abs(yaws[-1]) < 1e-9 and abs(yaws[-2]) < 1e-9  # and turned back to the goal heading
    assert goal_footsteps(feet, LEFT, (0.0, 0.0, 0.0), P) == []  # already there


@settings(max_examples=40, deadline=None)
@given(
    x=st.floats(-3.0, 3.0), y=st.floats(-3.0, 3.0), yaw=st.floats(-math.pi, math.pi), first=st.sampled_from([LEFT, RIGHT])
)
def test_any_goal_gives_walkable_footsteps_ending_at_it(x: float, y: float, yaw: float, first: str) -> None:
    feet = stand_feet(P)
    steps = goal_footsteps(feet, first, (x, y, yaw), P, robot=ROBOT)
    check_footsteps(steps, feet, P, ROBOT)
    end = _walk(feet, steps)
    bx, by, bpsi = body_pose(end)
    assert math.hypot(bx - x, by - y) < 1e-6
    assert abs(math.remainder(bpsi - yaw, 2 * math.pi)) < 1e-6
    assert _side_by_side(end)


def test_goal_pose_validation() -> None:
    from heeltoe_planner.commands import goal_from_pose

    s, c = math.sin(0.25 * math.pi), math.cos(0.25 * math.pi)
    assert goal_from_pose("odom", (1.0, 2.0, 0.0), (0.0, 0.0, s, c)) == pytest.approx((1.0, 2.0, 0.5 * math.pi))
    assert goal_from_pose("", (1.0, 2.0, 0.3), (0.0, 0.0, 0.0, 1.0)) == pytest.approx((1.0, 2.0, 0.0))
    for frame, pos, quat, match in (
        ("map", (1.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), "frame_id"),
        ("odom", (math.nan, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), "finite"),
        ("odom", (1.0, 0.0, 0.0), (0.0, 0.0, 0.0, math.inf), "finite"),
        ("odom", (1.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0), "unit quaternion"),
        ("odom", (1.0, 0.0, 0.0), (0.0, 0.0, 0.0, 2.0), "unit quaternion"),
        ("odom", (1.0, 0.0, 0.0), (math.sin(0.2), 0.0, 0.0, math.cos(0.2)), "tilted"),
    ):
        with pytest.raises(PlanningError, match=match):
            goal_from_pose(frame, pos, quat)


def test_velocity_command_validation() -> None:
    from heeltoe_planner.commands import command_velocity

    assert command_velocity((0.3, -0.1, 0.2)) == (0.3, -0.1, 0.2)
    assert command_velocity((0.3, -0.1, 0.2), age=0.2) == (0.3, -0.1, 0.2)
    assert command_velocity((0.3, -0.1, 0.2), age=0.6) == (0.0, 0.0, 0.0)  # stale: counts as zero
    assert command_velocity((0.3, -0.1, 0.2), age=math.nan) == (0.0, 0.0, 0.0)
    assert command_velocity((0.3, -0.1, 0.2), age=-0.2) == (0.3, -0.1, 0.2)  # clock skew within the timeout
    with pytest.raises(PlanningError, match="in the future"):
        command_velocity((0.3, -0.1, 0.2), age=-5.0)  # would never go stale
    for bad in ((math.nan, 0.0, 0.0), (0.0, math.inf, 0.0), (1e9, 0.0, 0.0), (0.0, 0.0)):
        with pytest.raises(PlanningError):
            command_velocity(bad)
