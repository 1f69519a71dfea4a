"""The planner node's walking state and decisions (heeltoe_planner.online_session, issue #12),
in process: every branch of :meth:`OnlineSession.check`, the callbacks' validation and counters,
the worker's bookkeeping and the /diagnostics values.

The plans are stand-ins (a summary, the final footsteps): the decisions only read those.  The
session runs on a :class:`CheckedLock`, which raises at once if a thread takes the lock it
already holds (what would deadlock the node's non-reentrant lock) and tells whether the caller
holds it (``service_ready`` / ``ask_start`` must be called outside it)."""

from __future__ import annotations

import math
import threading
from types import SimpleNamespace
from typing import Any

import pytest

from heeltoe_model.walk_params import WalkParams
from heeltoe_planner.online import Intent, RecedingHorizon
from heeltoe_planner.online_session import PLANS_KEPT, OnlineSession, controller_view
from heeltoe_planner.plan_summary import plan_values
from heeltoe_planner.planner_parameters import PLAN_FIELDS, parameter_specs, refusal_reason, walk_config

P = WalkParams()
EXTRA: dict[str, Any] = {"max_foot_pitch": 0.0}
CMD = (0.2, 0.0, 0.0)


class CheckedLock:
    """A non-reentrant lock that raises instead of deadlocking when its owner takes it again."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.owner: int | None = None

    def acquire(self, blocking: bool = True, timeout: float = -1) -> bool:
        if self.owner == threading.get_ident():
            raise AssertionError("the lock is taken again by the thread that holds it: a deadlock")
        ok = self._lock.acquire(blocking, timeout)
        if ok:
            self.owner = threading.get_ident()
        return ok

    def release(self) -> None:
        self.owner = None
        self._lock.release()

    def held(self) -> bool:
        return self.owner == threading.get_ident()

    def _is_owned(self) -> bool:  # threading.Condition
        return self.held()

    __enter__ = acquire

    def __exit__(self, *exc: object) -> None:
        self.release()


def fake_plan(splice: float | None = None, feet: Any = "end") -> Any:
    summary: dict[str, Any] = {} if splice is None else {"splice_time_s": splice}
    return SimpleNamespace(summary=summary, gait=SimpleNamespace(phases=[SimpleNamespace(feet={"l": feet, "r": feet})]))


class Harness:
    """A session, its lock, and the calls it made to start the controller."""

    def __init__(self, pending: Any = None) -> None:
        self.lock = CheckedLock()
        self.wake = threading.Condition(self.lock)  # type: ignore[arg-type]
        self.s = OnlineSession(self.lock, self.wake, RecedingHorizon(robot=None, horizon_steps=3), pending)  # type: ignore[arg-type]
        self.ready = True
        self.started: list[str] = []

    def _ready(self) -> bool:
        assert not self.lock.held(), "service_ready called under the lock"
        return self.ready

    def _ask(self, line: str) -> None:
        assert not self.lock.held(), "ask_start called under the lock"
        self.started.append(line)

    def check(self, now: float = 11.0, params: WalkParams = P, timeout: float = 0.5) -> None:
        self.s.check(now, params, EXTRA, timeout, self._ready, self._ask)
        assert not self.lock.held()

    def publish(self, plan: Any, intent: Any) -> int:
        """The worker publishing ``plan`` (next sequence number)."""
        seq = self.s.next_seq()
        with self.lock:
            self.s.record(plan, seq, intent)
        return seq

    def controller(self, state: str, seq: int | None = None, t0: float | None = None) -> None:
        assert self.s.on_controller({"state": state, "plan_seq": "n/a" if seq is None else str(seq),
                                     "walk_start_s": "n/a" if t0 is None else str(t0)})

    def command(self, cmd: tuple[float, float, float] = CMD, now: float = 10.0) -> bool:
        changed, dropped = self.s.on_cmd_vel(cmd, now, now, 0.5)
        assert dropped is None
        return changed


# ---- the controller's view, the callbacks -------------------------------------------------------
def test_controller_view_parses_its_diagnostics_and_skips_a_bad_number() -> None:
    assert controller_view({"state": "WALKING", "plan_seq": "3", "walk_start_s": "12.5"}) == ("WALKING", 3, 12.5)
    assert controller_view({"state": "IDLE", "plan_seq": "n/a", "walk_start_s": "n/a"}) == ("IDLE", None, None)
    assert controller_view({}) == ("", None, None)
    assert controller_view({"state": "WALKING", "plan_seq": "x"}) is None
    h = Harness()
    h.controller("WALKING", 1, 2.0)
    assert not h.s.on_controller({"state": "IDLE", "walk_start_s": "soon"})  # kept as it was
    assert (h.s.ctrl_state, h.s.ctrl_seq, h.s.ctrl_walk_start) == ("WALKING", 1, 2.0)


def test_walking_means_a_plan_of_ours_with_a_walk_start() -> None:
    h = Harness()
    h.controller("WALKING", 1, 2.0)
    assert not h.s.walking()  # plan 1 is not ours (yet)
    h.publish(fake_plan(), Intent("params", None, P))
    assert h.s.walking()
    h.controller("WALKING", 1, None)
    assert not h.s.walking()
    h.controller("DONE", 1, 2.0)
    assert not h.s.walking()


def test_step_requests_are_validated_counted_and_the_newest_kept() -> None:
    h = Harness()
    assert not h.s.on_step_request(1.0, (math.nan, 0.0), "odom")
    assert not h.s.on_step_request(1.0, (0.1, 0.0), "map")
    assert "in frame 'map' dropped" in h.s.last_recovery
    assert h.s.on_step_request(1.0, (0.1, 0.0), "")  # no frame: odom
    assert h.s.on_step_request(2.0, (0.0, -0.05), "odom")
    assert (h.s.step_requests, h.s.recovery_errors, h.s.step_request) == (4, 2, (2.0, (0.0, -0.05)))


def test_velocity_commands_are_validated_counted_and_a_change_noted() -> None:
    h = Harness()
    assert h.command() and h.s.mode == "cmd" and h.s.cmd_time is not None
    assert not h.command((0.2, 0.0, 1e-12))  # the same command: no change
    changed, dropped = h.s.on_cmd_vel((math.nan, 0.0, 0.0), 10.0, 10.0, 0.5)
    assert not changed and dropped and dropped == h.s.last_cmd_drop
    assert h.s.cmd == (0.2, 0.0, 1e-12)  # a dropped command leaves the last one in force
    changed, dropped = h.s.on_cmd_vel((0.3, 0.0, 0.0), 10.0, 9.0, 0.5)  # 1 s old: stale, taken as zero
    assert changed and dropped is None and h.s.cmd == (0.0, 0.0, 0.0)
    assert h.s.last_cmd_drop.startswith("stale: 1.000 s old")
    assert (h.s.cmd_received, h.s.cmd_dropped, h.s.cmd_stale) == (4, 1, 1)


def test_the_command_in_force_times_out() -> None:
    h = Harness()
    assert h.s.command(10.0, 0.5) == (0.0, 0.0, 0.0)  # none yet
    h.command(CMD, now=10.0)
    assert h.s.command(10.4, 0.5) == CMD
    assert h.s.command(10.6, 0.5) == (0.0, 0.0, 0.0)


def test_goals_and_parameter_changes_are_counted_and_queue_a_walk_unless_walking() -> None:
    h = Harness()
    h.s.refuse_goal("goal frame 'map' must be 'odom'")
    h.s.accept_goal((1.0, 0.0, 0.0), (P, EXTRA), walking=True)
    assert h.s.pending is None and h.s.mode == "goal" and h.s.goal == (1.0, 0.0, 0.0)
    h.s.accept_goal((2.0, 0.0, 0.0), (P, EXTRA), walking=False)
    assert h.s.pending == (P, EXTRA)
    assert (h.s.goals_received, h.s.goals_refused) == (3, 1)
    h.s.refuse_change("step_length = 2.0: too long")
    assert (h.s.refused, h.s.last_refusal) == (1, "step_length = 2.0: too long")
    h.s.set_horizon(5, 0.7)
    assert (h.s.rh.horizon_steps, h.s.rh.lead_time) == (5, 0.7)


def test_rest_feet_are_the_last_footsteps_of_the_plan_the_controller_is_done_with() -> None:
    h = Harness()
    assert h.s.rest_feet() is None
    seq = h.publish(fake_plan(feet="end1"), Intent("params", None, P))
    h.controller("WALKING", seq, 1.0)
    assert h.s.rest_feet() is None
    h.controller("DONE", seq, 1.0)
    assert h.s.rest_feet() == {"l": "end1", "r": "end1"}


# ---- the online decision -------------------------------------------------------------------------
def walking_session(intent: Intent | None = None, splice: float | None = None) -> tuple[Harness, Any]:
    h = Harness()
    plan = fake_plan(splice)
    seq = h.publish(plan, intent or Intent("params", None, P))
    h.controller("WALKING", seq, 10.0)
    return h, plan


def test_a_busy_worker_gets_no_job_and_the_step_request_waits() -> None:
    h, _ = walking_session()
    h.s.on_step_request(10.5, (0.1, 0.0), "odom")
    h.s.planning = True
    h.check()
    assert h.s.online_job is None and h.s.step_request is not None
    h.s.planning, h.s.online_job = False, ("rest",)
    h.check()
    assert h.s.online_job == ("rest",) and h.s.step_request is not None


def test_a_step_request_while_walking_continues_the_running_plan() -> None:
    intent = Intent("params", None, P)
    h, plan = walking_session(intent)
    h.s.on_step_request(10.7, (0.1, -0.02), "odom")
    h.check(now=11.0)
    assert h.s.online_job == ("step", plan, pytest.approx(0.7), intent, EXTRA, (0.1, -0.02))
    assert h.s.step_request is None


def test_a_step_request_continues_the_update_not_spliced_yet() -> None:
    h, _ = walking_session()
    update = fake_plan(splice=2.0)
    seq = h.publish(update, Intent("cmd", CMD, P))
    with h.lock:
        h.s.online_published(update, seq, ("update",), None)
    assert h.s.awaiting == (seq, 2.0)
    h.s.on_step_request(11.0, (0.1, 0.0), "odom")
    h.check(now=11.5)  # τ = 1.5 s < its splice at 2.0 s
    assert h.s.online_job is not None and h.s.online_job[1] is update
    h.s.online_job = None
    h.s.on_step_request(12.5, (0.1, 0.0), "odom")
    h.check(now=12.5)  # τ = 2.5 s: past its splice, not confirmed: the running plan
    assert h.s.online_job is not None and h.s.online_job[1] is not update


def test_a_step_request_while_not_walking_is_ignored_and_noted() -> None:
    h = Harness()
    h.controller("IDLE")
    h.s.on_step_request(1.0, (0.1, 0.0), "odom")
    h.check()
    assert h.s.online_job is None and h.s.step_request is None
    assert h.s.last_recovery == "step request while IDLE: not walking, ignored"
    h.controller("")
    h.s.on_step_request(1.0, (0.1, 0.0), "odom")
    h.check()
    assert h.s.last_recovery == "step request while unknown: not walking, ignored"


def test_a_goal_walk_from_where_the_last_one_ended_is_started_once() -> None:
    h = Harness()
    seq = h.publish(fake_plan(), Intent("goal", (1.0, 0.0, 0.0), P))
    with h.lock:
        h.s.walk_published(seq)  # planned from the feet of a finished walk
    h.s.accept_goal((1.0, 0.0, 0.0), (P, EXTRA), walking=True)
    h.controller("IDLE", seq)
    h.ready = False
    h.check()
    assert h.started == []  # the service is not there yet
    h.ready = True
    h.check()
    h.check()
    assert h.started == [f"asked the controller to start the walk to the goal (plan {seq})"]
    assert h.s.start_asked == seq and h.s.online_job is None and h.s.pending is None


def test_a_goal_that_came_while_the_walk_closed_is_walked_from_where_it_ends_once() -> None:
    h = Harness()
    seq = h.publish(fake_plan(), Intent("params", None, P))
    h.controller("DONE", seq, 1.0)
    h.s.accept_goal((1.0, 0.0, 0.0), (P, EXTRA), walking=True)
    h.check()
    assert h.s.pending == (P, EXTRA) and h.s.goal_after_close == ((1.0, 0.0, 0.0), seq)
    h.s.pending = None
    h.check()
    assert h.s.pending is None  # not again for the same (goal, plan)


def test_a_goal_whose_walk_is_the_newest_plan_is_not_planned_again_after_the_walk() -> None:
    h = Harness()
    seq = h.publish(fake_plan(), Intent("goal", (1.0, 0.0, 0.0), P))
    h.controller("DONE", seq, 1.0)
    h.s.accept_goal((1.0, 0.0, 0.0), (P, EXTRA), walking=True)
    h.check()
    assert h.s.pending is None and h.s.online_job is None
    h.s.pending = (P, EXTRA)  # a walk already queued: none more
    h.s.accept_goal((2.0, 0.0, 0.0), (P, EXTRA), walking=True)
    h.check()
    assert h.s.goal_after_close is None


def test_while_walking_an_update_is_planned_when_due() -> None:
    h, plan = walking_session(Intent("params", None, P))
    h.check(now=11.0)
    assert h.s.online_job is None  # the fixed walk it runs: nothing to change
    h.check(now=11.0, params=WalkParams(step_length=0.3))  # a parameter change: an update
    assert h.s.online_job == ("update", plan, pytest.approx(1.0), Intent("params", None, WalkParams(step_length=0.3)), EXTRA)


def test_while_walking_a_command_recedes_one_step_per_splice_and_a_goal_replaces_it() -> None:
    h, plan = walking_session(Intent("cmd", CMD, P), splice=1.5)
    h.command(CMD, now=11.2)
    h.check(now=11.4)  # τ = 1.4 s, before the plan's splice at 1.5 s
    assert h.s.online_job is None
    h.check(now=11.5)
    assert h.s.online_job == ("update", plan, pytest.approx(1.5), Intent("cmd", CMD, P), EXTRA)
    h.s.online_job = None
    h.s.accept_goal((1.0, 0.0, 0.0), (P, EXTRA), walking=True)
    h.check(now=11.0)
    assert h.s.online_job is not None and h.s.online_job[3] == Intent("goal", (1.0, 0.0, 0.0), P)


def test_while_walking_the_update_awaiting_its_splice_is_the_one_continued() -> None:
    h, running = walking_session(Intent("params", None, P))
    update = fake_plan(splice=2.0)
    seq = h.publish(update, Intent("cmd", CMD, P))
    with h.lock:
        h.s.online_published(update, seq, ("update",), None)
    h.command((0.3, 0.0, 0.0), now=11.0)
    h.check(now=11.2)
    assert h.s.online_job is not None and h.s.online_job[1] is update
    h.s.online_job = None
    h.check(now=12.2)  # past its splice and the controller still runs the old plan
    assert h.s.online_job is not None and h.s.online_job[1] is running


def test_a_command_from_rest_plans_from_the_stand_pose_or_where_the_walk_ended() -> None:
    h = Harness()
    h.controller("IDLE")
    h.command(CMD, now=10.0)
    h.check(now=10.1)
    assert h.s.online_job == ("rest", CMD, P, EXTRA, None)
    h2 = Harness()
    seq = h2.publish(fake_plan(feet="end"), Intent("params", None, P))
    h2.controller("DONE", seq, 1.0)
    h2.command(CMD, now=10.0)
    h2.check(now=10.1)
    assert h2.s.online_job == ("rest", CMD, P, EXTRA, {"l": "end", "r": "end"})


def test_a_zero_or_stale_command_from_rest_and_the_fixed_walk_at_rest_plan_nothing() -> None:
    h = Harness()
    h.controller("IDLE")
    h.command((0.0, 0.0, 0.0))
    h.check(now=10.1)
    h.command(CMD, now=10.0)
    h.check(now=11.0)  # 1 s old: zero
    assert h.s.online_job is None
    h2 = Harness()
    h2.controller("IDLE")
    h2.check()  # mode params
    assert h2.s.online_job is None and h2.started == []


def test_the_walk_planned_for_a_command_is_started_once_the_controller_holds_it() -> None:
    h = Harness()
    h.command(CMD, now=10.0)
    seq = h.publish(fake_plan(), Intent("cmd", CMD, P))
    h.controller("IDLE", None)
    h.check(now=10.1)  # the controller has not taken it yet: wait, no new job, no start
    assert h.s.online_job is None and h.started == []
    h.controller("IDLE", seq)
    h.ready = False
    h.check(now=10.1)
    assert h.started == []
    h.ready = True
    h.check(now=10.1)
    h.check(now=10.2)
    assert h.started == [f"asked the controller to start the walk of plan {seq}"] and h.s.online_job is None
    h.controller("DONE", seq, 5.0)  # walked it, the command still on: a new walk from where it ended
    h.check(now=10.3)
    assert h.s.online_job == ("rest", CMD, P, EXTRA, {"l": "end", "r": "end"})


def test_a_walk_for_another_command_or_an_update_is_not_started() -> None:
    h = Harness()
    h.command(CMD, now=10.0)
    seq = h.publish(fake_plan(), Intent("cmd", (0.1, 0.0, 0.0), P))
    h.controller("IDLE", seq)
    h.check(now=10.1)
    assert h.started == [] and h.s.online_job == ("rest", CMD, P, EXTRA, {"l": "end", "r": "end"})
    h2 = Harness()
    h2.command(CMD, now=10.0)
    seq = h2.publish(fake_plan(splice=1.0), Intent("cmd", CMD, P))
    h2.controller("IDLE", seq)
    h2.check(now=10.1)
    assert h2.started == [] and h2.s.online_job is not None and h2.s.online_job[0] == "rest"


# ---- the worker's bookkeeping --------------------------------------------------------------------
def test_the_worker_takes_an_online_job_before_a_new_walk() -> None:
    h = Harness(pending=(P, EXTRA))
    with h.lock:
        assert h.s.has_work()
        h.s.online_job = ("rest",)
        assert h.s.take_work() == (("rest",), None, None, None)
        assert h.s.pending == (P, EXTRA) and h.s.planning
        h.s.online_job = None
        assert h.s.take_work() == (None, (P, EXTRA), None, None)
        assert not h.s.has_work()


def test_published_plans_are_kept_by_sequence_number_and_a_new_walk_clears_the_awaited_update() -> None:
    h = Harness()
    h.s.awaiting = (1, 2.0)
    for _ in range(PLANS_KEPT + 2):
        last = h.publish(fake_plan(), Intent("params", None, P))
    assert sorted(h.s.published) == list(range(3, PLANS_KEPT + 3))
    assert h.s.plans_published == PLANS_KEPT + 2 and h.s.plan is h.s.published[last][0] and h.s.awaiting is None
    assert h.s.next_seq() == last + 1


def test_an_update_with_nothing_to_change_or_failing_counts_as_planned_for_its_intent() -> None:
    h, plan = walking_session(Intent("cmd", CMD, P))
    new = Intent("cmd", (0.0, 0.0, 0.0), P)
    h.s.online_job, h.s.planning = ("update", plan, 1.0, new, EXTRA), True
    h.s.online_unchanged(h.s.online_job)
    assert h.s.published[1] == (plan, new) and h.s.online_job is None and not h.s.planning
    other = Intent("cmd", (0.1, 0.0, 0.0), P)
    assert not h.s.online_failed(("update", plan, 1.0, other, EXTRA), ValueError("infeasible"))
    assert h.s.published[1] == (plan, other) and (h.s.update_errors, h.s.last_update_error) == (1, "infeasible")
    # a parameter change the walk can't continue with: the node plans it as a new walk
    assert h.s.online_failed(("update", plan, 1.0, Intent("params", None, P), EXTRA), ValueError("timing"))
    assert not h.s.online_failed(("rest", CMD, P, EXTRA, None), ValueError("no"))
    assert not h.s.online_failed(("step", plan, 1.0, other, EXTRA, (0.1, 0.0)), ValueError("reach"))
    assert (h.s.recovery_errors, h.s.last_recovery, h.s.update_errors) == (1, "recovery step refused: reach", 3)


def test_an_update_planned_too_late_is_dropped_and_counted() -> None:
    h, _ = walking_session()
    update, step = ("update",), ("step",)
    assert h.s.late_update(update, fake_plan(splice=2.0), now=11.0) is None  # 1 s ahead
    assert h.s.late_update(update, fake_plan(), now=50.0) is None  # from rest: always in time
    assert h.s.late_update(("rest",), fake_plan(splice=2.0), now=50.0) is None
    h.s.online_job, h.s.planning = ("update",), True
    late = h.s.late_update(update, fake_plan(splice=2.0), now=11.9)
    assert late is not None and late.startswith("plan update for t = 2.000 s dropped: the walk is at t = 1.900 s")
    assert h.s.updates_dropped_late == 1 and h.s.online_job is None and not h.s.planning
    assert h.s.late_update(step, fake_plan(splice=2.0), now=11.9) is None  # the recovery margin is shorter
    assert h.s.late_update(step, fake_plan(splice=2.0), now=11.99) == ""
    assert (h.s.recovery_errors, h.s.last_recovery) == (1, "recovery update for t = 2.000 s late")
    h.controller("WALKING", 1, None)
    assert h.s.late_update(update, fake_plan(splice=2.0), now=100.0) is None


def test_a_published_online_plan_updates_the_counters_and_the_latency() -> None:
    h = Harness()
    h.command(CMD)
    cmd_time = h.s.cmd_time
    plan = fake_plan()
    with h.lock:
        h.s.online_published(plan, 1, ("rest",), cmd_time)
    assert h.s.cmd_time is None and len(h.s.replan_ms) == 1 and h.s.awaiting is None
    step = fake_plan(splice=1.25)
    step.summary.update(recovery_footstep=(0.5, -0.1, 0.0, "r_"), recovery_step=3)
    with h.lock:
        h.s.online_published(step, 2, ("step",), None)
    assert (h.s.recovery_updates, h.s.updates_published, h.s.awaiting) == (1, 1, (2, 1.25))
    assert h.s.last_recovery == "plan 2: footstep 3 at (0.500, -0.100)"


def test_a_new_walk_published_or_failed() -> None:
    h = Harness()
    h.s.planning = True
    h.s.walk_failed(ValueError("infeasible"))
    assert h.s.last_error == "infeasible" and not h.s.planning
    with h.lock:
        h.s.walk_published(4)
    assert (h.s.goal_start_seq, h.s.last_error) == (4, "")


# ---- diagnostics -----------------------------------------------------------------------------------
def test_diagnostics_before_a_plan_say_planning_or_the_error() -> None:
    h = Harness()
    level, message, values = h.s.diagnostics()
    assert (level, message) == ("warn", "planning")
    assert values["mode"] == "params" and values["cmd_vel"] == "none" and values["controller_plan_seq"] == "n/a"
    assert values["replan_ms_p50"] == "n/a" and "goal" not in values and "last_refusal" not in values
    h.s.last_error = "infeasible"
    assert h.s.diagnostics()[:2] == ("error", "no plan: infeasible")


def test_diagnostics_with_a_plan_carry_its_summary_and_the_counters() -> None:
    h = Harness()
    summary = {"duration_s": 12.5, "samples": 2500, "min_zmp_margin_m": 0.0123, "three_mass_zmp_error_max_m": 1e-4,
               "max_transition_residual_m": 1e-9, "planning_time_ms": 42.0, "trunk_model": "whole_body",
               "whole_body_zmp_error_rms_m": 0.0021, "whole_body_zmp_error_max_m": 0.0052}
    plan = SimpleNamespace(summary=summary, params=P, transition=SimpleNamespace(theta_i=0.1, theta_e=-0.2))
    with h.lock:
        h.s.record(plan, 1, None)  # type: ignore[arg-type]
    h.s.accept_goal((1.0, 2.0, 0.5), (P, EXTRA), walking=True)
    h.s.refuse_change("too long")
    h.s.refuse_goal("nan")
    h.s.replan_ms = [5.0, 1.0, 3.0]
    level, message, values = h.s.diagnostics()
    assert (level, message) == ("ok", "plan published")
    assert values["goal"] == "1.0000, 2.0000, 0.5000" and values["last_refusal"] == "too long"
    assert (values["goals_received"], values["goals_refused"], values["last_goal_refusal"]) == (2, 1, "nan")
    assert (values["replan_ms_p50"], values["replan_ms_p99"]) == ("3.0", "5.0")
    assert values["duration_s"] == "12.500" and values["whole_body_zmp_error_rms_mm"] == "2.1"
    assert (values["theta_i_rad"], values["theta_e_rad"]) == ("0.1000", "-0.2000")
    assert plan_values(plan) == {k: values[k] for k in plan_values(plan)}  # type: ignore[arg-type]
    h.s.last_error = "infeasible"
    assert h.s.diagnostics()[:2] == ("warn", "replanning failed: infeasible")


# ---- parameters ------------------------------------------------------------------------------------
def test_parameter_specs_cover_the_plan_fields_and_the_walk_config_applies_changes() -> None:
    specs = {p.name: p for p in parameter_specs("robot.yaml")}
    assert set(PLAN_FIELDS) <= set(specs) and specs["robot_config"].read_only
    assert isinstance(specs["n_steps"].default, int) and isinstance(specs["step_length"].default, float)
    values = {n: p.default for n, p in specs.items()}
    params, extra = walk_config(values.__getitem__, {"step_length": 0.3, "swing_height": 0.05})
    assert params == WalkParams(step_length=0.3) and extra["swing_height"] == 0.05
    assert refusal_reason({"step_length": 2.0}, ValueError("step_length 2.0 m exceeds 0.6 m")) == \
        "step_length 2.0 m exceeds 0.6 m"
    assert refusal_reason({"step_length": 2.0}, ValueError("leg too short")) == "step_length = 2.0: leg too short"
