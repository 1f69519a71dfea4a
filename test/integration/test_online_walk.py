"""End to end (issue #14 online walking): `walk.py --cmd-vel` through the three node processes,
lockstep and headless, no recording (the final pose and the plan-update counters come from
summary.json's ``online`` entry: the sim's odom, the controller's and the planner's diagnostics).

* in-place turn: ω_z = 0.4 rad/s from t = 3 s, zero from t = 6.5 s;
* stop and go with a speed change: v_x 0.3 m/s, then 0.45 m/s with a turn while walking, stop,
  stand, then turn in place, stop.

In both: no fall, the walk starts without /start (autostart on the first plan), the plan updates
are spliced in (none late would be ideal; a late one is refused and the robot walks on, so the
test asks that most are applied), and the robot ends at rest.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
from integration_support import run_walk_py


def _walk(tmp: Path, domain_id: int, cmds: list[str], *extra: str, record: bool = False) -> dict[str, Any]:
    return run_walk_py(tmp, domain_id, *extra, *(a for c in cmds for a in ("--cmd-vel", c)), record=record)


@pytest.fixture(scope="module")
def turn(tmp_path_factory: pytest.TempPathFactory, domain_id: int) -> dict[str, Any]:
    """Turn in place at 0.4 rad/s from t = 3 s to 6.5 s; at 4.5 s (turning) the malformed
    commands and goals of heeltoe_walk.bad_commands are published (walk.py --garbage-at)."""
    return _walk(tmp_path_factory.mktemp("turn"), domain_id, ["3:0,0,0.4", "6.5:0,0,0"], "--garbage-at", "4.5")


@pytest.fixture(scope="module")
def stop_and_go(tmp_path_factory: pytest.TempPathFactory, domain_id: int) -> dict[str, Any]:
    """Recorded (a bag, no report): every walk of the session is measured against its own plan."""
    return _walk(tmp_path_factory.mktemp("stopgo"), domain_id,
                 ["3:0.3,0,0", "5.5:0.45,0,0.2", "7.5:0,0,0", "10:0,0,0.4", "12.5:0,0,0"], record=True)


def _ints(d: dict[str, Any], *keys: str) -> list[int]:
    return [int(d[k]) for k in keys]


def test_in_place_turn(turn: dict[str, Any]) -> None:
    assert turn["ok"], turn["reason"] + turn["_stdout"]
    assert turn["_code"] == 0
    o = turn["online"]
    x, y, yaw = o["final_pose"]
    # turned left: the walk starts ~1.5 s after the command (plan, approach), the stop takes effect
    # at the next step boundary -- two steps of 0.4 rad/s x 1 s, then the feet side by side around
    # the body's mean heading (0.225 rad planned; measured 0.225)
    assert 0.15 < yaw < 0.6
    assert math.hypot(x, y) < 0.1  # in place
    received, applied, late, refused = _ints(o["controller"], "plan_updates_received", "plan_updates_applied",
                                             "plan_updates_late", "plan_updates_refused")
    # a late update (the machine was slow) is counted and planned again for the next step: not a failure
    assert applied >= 1 and applied + late == received and refused == 0
    assert int(o["planner"]["update_errors"]) == 0


def test_malformed_commands_while_walking_are_dropped_and_counted(turn: dict[str, Any]) -> None:
    """Issue #14, bad input while walking: every malformed /cmd_vel and /goal_pose published while
    the robot turns is dropped and counted, none becomes a goal, and the turn goes on (the turn's
    own assertions above hold with them)."""
    from heeltoe_walk.bad_commands import BAD_CMD_VELS, BAD_GOALS

    assert turn["ok"], turn["reason"] + turn["_stdout"]
    o = turn["online"]
    (t_set, t_sent, n_cmd, n_goal), = o["garbage_at"]
    assert (n_cmd, n_goal) == (len(BAD_CMD_VELS), len(BAD_GOALS)) and t_sent >= t_set
    p = o["planner"]
    assert int(p["cmd_vel_dropped"]) == len(BAD_CMD_VELS), p.get("last_cmd_vel_drop")
    assert int(p["goals_refused"]) == len(BAD_GOALS) == int(p["goals_received"])
    assert p["mode"] == "cmd" and "goal" not in p


def test_stop_and_go(stop_and_go: dict[str, Any]) -> None:
    w = stop_and_go
    assert w["ok"], w["reason"] + w["_stdout"]
    o = w["online"]
    x, y, yaw = o["final_pose"]
    assert x > 0.5  # walked forward
    assert yaw > 0.15  # the turn while walking and the one in place (measured: 0.28-0.53 rad)
    c = o["controller"]
    assert int(c["plans_taken"]) == 2  # two walks from rest: stopped in between, started again without /start
    received, applied, late, refused = _ints(c, "plan_updates_received", "plan_updates_applied",
                                             "plan_updates_late", "plan_updates_refused")
    assert applied >= 3 and applied + late == received and refused == 0  # late ones are planned again
    assert int(o["planner"]["update_errors"]) == 0


def test_every_walk_of_a_stop_and_go_meets_the_walk_criteria_against_its_own_plan(stop_and_go: dict[str, Any]) -> None:
    """Issue #14 acceptance, per walk of the session (heeltoe_walk.walk_segments): ZMP inside the
    support polygon >= 98 % of ticks, ZMP RMS <= 25 mm per axis, toe-off and heel strike within 2°
    of the pitch the walk's own plan has (measured: 99.9 %, 9.5 / 15.0 mm, 0.26°; against the last
    plan only, the first walk's heel-toe steps counted as 34° errors)."""
    w = stop_and_go
    assert w["ok"], w["reason"] + w["_stdout"]
    walks = w["online"]["walks"]
    assert walks.get("walks") == 2, walks  # the walk, and the turn in place after the stop
    assert not walks["fell"]
    assert walks["zmp_inside_fraction"] >= 0.98
    assert walks["zmp_rms_x_mm"] <= 25.0 and walks["zmp_rms_y_mm"] <= 25.0
    assert walks["foot_pitch_max_error_deg"] is not None and walks["foot_pitch_max_error_deg"] <= 2.0


def test_the_bag_of_an_online_walk_holds_its_velocity_commands(stop_and_go: dict[str, Any]) -> None:
    """The recorder writes the commands to the planner too (contract.RECORDED_TOPICS): walk.py
    published /cmd_vel every probe period from t = 3 s on."""
    from mcap.reader import make_reader

    with open(stop_and_go["bag"], "rb") as fh:
        summary = make_reader(fh).get_summary()
    counts = {c.topic: summary.statistics.channel_message_counts.get(c.id, 0) for c in summary.channels.values()}
    assert counts.get("/cmd_vel", 0) > 10 and "/goal_pose" in counts and "/heeltoe_controller/step_request" in counts


@pytest.fixture(scope="module")
def step_change(tmp_path_factory: pytest.TempPathFactory, domain_id: int) -> dict[str, Any]:
    """The fixed walk of the parameters (6 steps of 0.6 m), step_length set to 0.45 m while walking."""
    return run_walk_py(tmp_path_factory.mktemp("stepchange"), domain_id, "--steps", "6",
                       "--param-at", "4.5:planner.step_length:=0.45")


def test_step_length_change_while_walking(step_change: dict[str, Any]) -> None:
    """Set at plan time 1.5 s, the change takes effect from the next planned step (an update at DS_2,
    t = 2.6 s): two steps of 0.6 m, three of 0.45 m, the closing one -- the trunk ends ~2.5 m ahead
    instead of ~3.0 m, without a fall."""
    w = step_change
    assert w["ok"], w["reason"] + w["_stdout"]
    o = w["online"]
    (t_set, _, name, value, ok, reason), = o["param_at"]
    assert ok, reason
    x, y, _ = o["final_pose"]
    assert 2.3 < x < 2.7 and abs(y) < 0.1
    c = o["controller"]
    assert int(c["plan_updates_applied"]) >= 1 and int(c["plan_updates_refused"]) == 0
    assert int(c["plan_updates_applied"]) + int(c["plan_updates_late"]) == int(c["plan_updates_received"])


@pytest.fixture(scope="module")
def goal_change(tmp_path_factory: pytest.TempPathFactory, domain_id: int) -> dict[str, Any]:
    """--goal 1,0,0, then at t = 4.5 s (plan time 1.5 s) a goal 90° to the left: (1, 1, π/2)."""
    return run_walk_py(tmp_path_factory.mktemp("goalchange"), domain_id, "--goal", "1,0,0",
                       "--goal-at", f"4.5:1,1,{math.pi / 2}")


def test_a_new_goal_while_walking_is_reached(goal_change: dict[str, Any]) -> None:
    """The new goal replaces the walk from a next planned step (a plan update); the robot ends
    within 5 cm of it (its trunk: ~3 cm behind the feet's midpoint in the balanced stance) and
    within 5° of its heading (measured: 3.1 cm, 0.04°).  One update is applied when it is in
    time; an update that reached the controller too late (seen once in CI: 1 applied, 1 late) is
    refused, counted and planned again for the step after, so the count of applied updates is not
    pinned to one."""
    w = goal_change
    assert w["ok"], w["reason"] + w["_stdout"]
    o = w["online"]
    x, y, yaw = o["final_pose"]
    assert math.hypot(x - 1.0, y - 1.0) < 0.05
    assert abs(yaw - math.pi / 2) < math.radians(5.0)
    c = o["controller"]
    assert int(c["plan_updates_applied"]) >= 1 and int(c["plan_updates_refused"]) == 0
    assert int(c["plan_updates_applied"]) + int(c["plan_updates_late"]) == int(c["plan_updates_received"])


@pytest.fixture(scope="module")
def goal_after_rest(tmp_path_factory: pytest.TempPathFactory, domain_id: int) -> dict[str, Any]:
    """--goal 0.6,0,0; at rest after that walk (t = 9 s) a goal 0.6 m further: (1.2, 0, 0)."""
    return run_walk_py(tmp_path_factory.mktemp("goalrest"), domain_id, "--goal", "0.6,0,0", "--goal-at", "9:1.2,0,0")


def test_a_goal_at_rest_is_walked_from_where_the_robot_stands(goal_after_rest: dict[str, Any]) -> None:
    """The second goal is planned from the feet where the first walk ended, not from the odom
    origin (that plan would walk 1.2 m from x = 0.6 and end near x = 1.8); the planner starts the
    new walk itself (a second plan taken), and the robot ends within 5 cm of (1.2, 0)."""
    w = goal_after_rest
    assert w["ok"], w["reason"] + w["_stdout"]
    o = w["online"]
    (t_g, t_sent, *_), = o["goal_at"]
    x, y, yaw = o["final_pose"]
    assert math.hypot(x - 1.2, y) < 0.05 and abs(yaw) < math.radians(5.0)
    # at least the first walk's plan and the second walk's (3 seen in a fresh-clone run: the
    # count depends on when the goal meets the first walk's end; the pose checks are the point)
    assert int(o["controller"]["plans_taken"]) >= 2
    assert o["path_tracking"]["goal_error_m"] < 0.05
