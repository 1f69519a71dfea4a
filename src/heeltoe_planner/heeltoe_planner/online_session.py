"""The planner node's walking state and decisions, ROS-free (issue #12: the node only wires ROS).

:class:`OnlineSession` keeps what the planner node knows between callbacks: the plans it
published (by sequence number, with the :class:`~heeltoe_planner.online.Intent` each was made
for and its messages), what the walk follows (``mode``: ``params`` | ``goal`` | ``cmd``), the goal
pose, the velocity command and its stamp, the controller's view from its ``/diagnostics``
(``state``, ``walk_start_s``, ``plan_seq``), the last update published and not yet confirmed
(``awaiting``), the step request not yet planned, the start requests sent, the counters of
``/diagnostics`` and the work for the node's worker thread (``pending``: a new walk;
``online_job``: one online job at a time).

:meth:`OnlineSession.check` is the online walk's decision (node clock, every ``ONLINE_PERIOD``
and at once on a changed command or a goal while walking), first match wins:

1. a job is queued or being planned: nothing;
2. a step request (issue #15) while WALKING a plan of ours: a ``step`` job continuing the running
   plan (or the update published and not spliced yet); not walking: ignored, noted;
3. a goal walk planned from where the last walk ended, held by the IDLE controller: ask it to
   start (once per plan);
4. a goal while the controller is DONE with a plan not made for it, no walk queued: plan a new
   walk (``pending``) from where the robot stands -- once per (goal, plan);
5. WALKING a plan of ours: an ``update`` of it (or of the update awaiting its splice) when
   :meth:`RecedingHorizon.due` says so;
6. a non-zero command while IDLE or DONE: if the newest plan is a walk from rest for it, ask the
   IDLE controller holding it to start (once) and wait; else a ``rest`` job from where the last
   walk ended.

Locking: the node's one lock (and its condition, which the worker waits on) guard every field.
The methods the node's callbacks call (executor thread) take the lock themselves, in the same
sections the node took it before this module existed; the methods marked "caller holds the
lock" are the worker's, called inside the node's own lock sections.  Nothing here publishes,
calls a service or logs: :meth:`check` hands that back to the node through ``service_ready`` /
``ask_start``, called outside the lock.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Mapping
from typing import Any

from heeltoe_model.walk_params import PlanningError, WalkParams
from heeltoe_msgs_py import diagnostics as dg
from heeltoe_planner.online import SPLICE_MARGIN, Intent, RecedingHorizon, is_zero
from heeltoe_planner.plan import Plan
from heeltoe_planner.plan_summary import plan_values

PLANS_KEPT = 8  # published plans remembered by sequence number (the controller may run an older one)
REPLAN_SAMPLES = 200  # command -> plan latencies kept for replan_ms_p50/_p99


def controller_view(values: Mapping[str, str]) -> tuple[str, int | None, float | None] | None:
    """(state, plan_seq, walk_start_s) of the controller's /diagnostics values ('n/a': None);
    None if a number does not parse."""
    try:
        seq = int(values["plan_seq"]) if values.get("plan_seq", "n/a") != "n/a" else None
        t0 = float(values["walk_start_s"]) if values.get("walk_start_s", "n/a") != "n/a" else None
    except ValueError:
        return None
    return str(values.get(dg.STATE, "")), seq, t0


class OnlineSession:
    """See the module docstring.  ``pending``: the first walk to plan (None: wait for a command
    or a goal)."""

    def __init__(self, lock: Any, wake: threading.Condition, rh: RecedingHorizon,
                 pending: tuple[WalkParams, dict[str, Any]] | None = None) -> None:
        self.lock, self.wake, self.rh = lock, wake, rh
        self.pending = pending  # a new walk for the worker (parameters, extra options)
        self.planning = False
        self.plan: Plan | None = None  # the last plan published
        self.plans_published = 0
        self.refused = 0
        self.last_refusal = ""
        self.last_error = ""
        self.goal: tuple[float, float, float] | None = None  # active /goal_pose (x, y, yaw) in odom
        self.goals_received = 0
        self.goals_refused = 0
        self.last_goal_refusal = ""
        self.published: dict[int, tuple[Plan, Any]] = {}  # seq -> (plan, intent)
        self.mode = "params"  # what the walk follows: params | goal | cmd
        self.ctrl_state = ""
        self.ctrl_walk_start: float | None = None
        self.ctrl_seq: int | None = None
        self.online_job: tuple[Any, ...] | None = None
        self.awaiting: tuple[int, float] | None = None  # (seq, splice time) of the last update published
        self.cmd: tuple[float, float, float] | None = None
        self.cmd_stamp = 0.0  # [s] node clock
        self.cmd_received = 0
        self.cmd_dropped = 0
        self.cmd_stale = 0
        self.last_cmd_drop = ""
        self.updates_published = 0
        self.update_errors = 0
        self.updates_dropped_late = 0  # updates planned too slowly to be sent (online.SPLICE_MARGIN)
        self.last_update_error = ""
        self.replan_ms: list[float] = []
        self.cmd_time: float | None = None  # perf_counter time of the command the next plan answers
        self.step_request: tuple[float, tuple[float, float]] | None = None  # (sim time, d) not planned yet
        self.step_requests = 0
        self.recovery_updates = 0
        self.recovery_errors = 0
        self.last_recovery = ""
        self.start_asked: int | None = None  # the plan whose walk the planner asked the controller to start
        self.goal_after_close: tuple[Any, Any] | None = None  # (goal, plan seq) planned from rest after a walk closed
        self.goal_start_seq: int | None = None  # a goal walk planned from where the last walk ended: to start

    # ---- callbacks (executor thread; each takes the lock) -------------------------------------
    def walking(self) -> bool:
        """The controller walks a plan this planner published (its /diagnostics)."""
        with self.lock:
            return self.ctrl_state == "WALKING" and self.ctrl_seq in self.published and self.ctrl_walk_start is not None

    def on_controller(self, values: Mapping[str, str]) -> bool:
        """The controller's /diagnostics values: its view (False if they do not parse)."""
        view = controller_view(values)
        if view is None:
            return False
        with self.lock:
            self.ctrl_state, self.ctrl_seq, self.ctrl_walk_start = view
        return True

    def on_step_request(self, stamp: float, d: tuple[float, float], frame_id: str) -> bool:
        """A step request (move the next free footstep by d [m], asked at sim time ``stamp``): kept,
        the newest one, for :meth:`check`; False (dropped and counted) if not finite or not in odom."""
        with self.lock:
            self.step_requests += 1
            if not all(math.isfinite(v) for v in d) or (frame_id and frame_id != "odom"):
                self.recovery_errors += 1
                self.last_recovery = f"step request {d} in frame {frame_id!r} dropped (finite, odom)"
                return False
            self.step_request = (stamp, d)
        return True

    def on_cmd_vel(self, raw: tuple[float, float, float], now: float, stamp: float, timeout: float) -> tuple[bool, str | None]:
        """A velocity command (v_x, v_y, ω_z) stamped ``stamp`` received at ``now`` [s, node clock]:
        (changed, why it was dropped or None).  NaN / huge: dropped and counted; older than
        ``timeout``: counted as stale, taken as zero; ``mode`` becomes ``cmd``."""
        from heeltoe_planner.commands import command_velocity

        try:
            cmd = command_velocity(raw, now - stamp, timeout)
        except PlanningError as err:
            with self.lock:
                self.cmd_received += 1
                self.cmd_dropped += 1
                self.last_cmd_drop = str(err)
            return False, str(err)
        with self.lock:
            self.cmd_received += 1
            if cmd == (0.0, 0.0, 0.0) and any(v != 0.0 for v in raw):
                self.cmd_stale += 1
                self.last_cmd_drop = f"stale: {now - stamp:.3f} s old (cmd_vel_timeout = {timeout} s)"
            changed = self.cmd is None or any(abs(a - b) > 1e-9 for a, b in zip(cmd, self.cmd))
            if changed:
                self.cmd_time = time.perf_counter()
            self.cmd, self.cmd_stamp = cmd, stamp
            self.mode = "cmd"
        return changed, None

    def command(self, now: float, timeout: float) -> tuple[float, float, float]:
        """The velocity command in force (zero once older than ``timeout``)."""
        with self.lock:
            cmd, stamp = self.cmd, self.cmd_stamp
        if cmd is None or now - stamp > timeout:
            return (0.0, 0.0, 0.0)
        return cmd

    def rest_feet(self) -> dict[str, Any] | None:
        """Where the robot stands between walks: the last footsteps of the plan the controller ran
        (its ``plan_seq``) once it is done with it; None before any walk (the stand pose at the
        odom origin) or while a walk is running."""
        with self.lock:
            state, seq = self.ctrl_state, self.ctrl_seq
            entry = self.published.get(seq) if seq is not None else None
        if state != "DONE" or entry is None:
            return None
        return dict(entry[0].gait.phases[-1].feet)

    def refuse_goal(self, reason: str) -> None:
        with self.lock:
            self.goals_received += 1
            self.goals_refused += 1
            self.last_goal_refusal = reason

    def accept_goal(self, goal: tuple[float, float, float], walk: tuple[WalkParams, dict[str, Any]], walking: bool) -> None:
        """A valid goal: the walk follows it (a new walk unless ``walking``: then :meth:`check`
        replaces the old goal at the next step)."""
        with self.wake:
            self.goals_received += 1
            self.goal = goal
            self.mode = "goal"
            if not walking:
                self.pending = walk
            self.wake.notify_all()

    def refuse_change(self, reason: str) -> None:
        with self.lock:
            self.refused += 1
            self.last_refusal = reason

    def set_horizon(self, horizon_steps: int, lead_time: float) -> None:
        with self.lock:
            self.rh.horizon_steps = horizon_steps
            self.rh.lead_time = lead_time

    def request_walk(self, walk: tuple[WalkParams, dict[str, Any]]) -> None:
        """Plan a new walk of these parameters (the worker)."""
        with self.wake:
            self.pending = walk
            self.wake.notify_all()

    # ---- the online decision ------------------------------------------------------------------
    def _queue(self, job: tuple[Any, ...]) -> None:
        with self.wake:
            self.online_job = job
            self.wake.notify_all()

    def check(self, now: float, params: WalkParams, extra: dict[str, Any], timeout: float,
              service_ready: Callable[[], bool], ask_start: Callable[[str], None]) -> None:
        """The online walk's decision at node time ``now`` (module docstring): queues a job for
        the worker, a new walk, or calls ``ask_start(log line)`` (outside the lock) to have the
        controller start the walk it holds; ``service_ready()``: whether its start service is."""
        with self.lock:
            busy = self.online_job is not None or self.planning
            mode, goal, state, seq, t0 = self.mode, self.goal, self.ctrl_state, self.ctrl_seq, self.ctrl_walk_start
            entry = self.published.get(seq) if seq is not None else None
            awaiting = self.awaiting
            pending_update = self.published.get(awaiting[0]) if awaiting is not None else None
        if busy:
            return
        with self.lock:
            step, self.step_request = self.step_request, None
        if step is not None:
            if state == "WALKING" and entry is not None and t0 is not None:
                entry = self._continued(entry, seq, now - t0, awaiting, pending_update)
                self._queue(("step", entry[0], step[0] - t0, entry[1], extra, step[1]))
                return
            with self.lock:
                self.last_recovery = f"step request while {state or 'unknown'}: not walking, ignored"
        cmd = self.command(now, timeout)
        with self.lock:
            goal_start = self.goal_start_seq
        if (mode == "goal" and state == "IDLE" and seq is not None and seq == goal_start
                and self.start_asked != seq and service_ready()):
            # a goal after a walk: the controller holds its plan; start it (as for a command)
            self.start_asked = seq
            ask_start(f"asked the controller to start the walk to the goal (plan {seq})")
            return
        if mode == "goal" and goal is not None and state == "DONE" and entry is not None:
            with self.lock:
                newest = self.published[max(self.published)] if self.published else None
                pending = self.pending is not None
            if (not pending and newest is not None and not Intent("goal", goal, params).same(newest[1])
                    and self.goal_after_close != (goal, seq)):
                self.goal_after_close = (goal, seq)  # once: a failing plan is not retried every period
                # a goal that came while the walk was closing (no step left to replace): walk it
                # from where the robot now stands
                self.request_walk((params, extra))
                return
        if mode == "cmd":
            intent = Intent("cmd", cmd, params)
        elif mode == "goal" and goal is not None:
            intent = Intent("goal", goal, params)
        else:
            intent = Intent("params", None, params)
        if state == "WALKING" and entry is not None and t0 is not None:
            tau = now - t0
            plan, made_for = self._continued(entry, seq, tau, awaiting, pending_update)
            splice = plan.summary.get("splice_time_s")
            if self.rh.due(plan, made_for, intent, tau, None if splice is None else float(splice)):
                job: tuple[Any, ...] = ("update", plan, tau, intent, extra)
            else:
                return
        elif mode == "cmd" and state in ("IDLE", "DONE") and not is_zero(cmd):
            rest = self._rest_job(cmd, params, extra, state, seq, service_ready, ask_start)
            if rest is None:
                return
            job = rest
        else:
            return
        self._queue(job)

    @staticmethod
    def _continued(entry: tuple[Plan, Any], seq: int | None, tau: float, awaiting: tuple[int, float] | None,
                   pending_update: tuple[Plan, Any] | None) -> tuple[Plan, Any]:
        """The plan an update or a step continues at plan time τ: the last update published, while
        the controller has not confirmed it and its splice is still ahead (up to its splice it is
        the running plan; if the controller refuses it, the next update continues the running
        plan again), else the running plan ``entry``."""
        if (awaiting is not None and seq is not None and awaiting[0] > seq and tau < awaiting[1]
                and pending_update is not None):
            return pending_update
        return entry

    def _rest_job(self, cmd: tuple[float, float, float], params: WalkParams, extra: dict[str, Any], state: str,
                  seq: int | None, service_ready: Callable[[], bool], ask_start: Callable[[str], None]) -> tuple[Any, ...] | None:
        """A non-zero command while IDLE or DONE: the walk from rest to plan, or None when the
        newest plan is that walk (then the IDLE controller holding it is asked to start, once)."""
        with self.lock:
            last = self.published.get(seq) if seq is not None else None
            newest = self.published[max(self.published)] if self.published else None
        if (newest is not None and Intent("cmd", cmd, params).same(newest[1])
                and newest[0].summary.get("splice_time_s") is None):
            # that walk is planned: once the controller holds it, ask it to start (no /start
            # from the user; with the controller's autostart it starts by itself anyway)
            newest_seq = max(self.published)
            if state == "IDLE" and seq == newest_seq and self.start_asked != newest_seq and service_ready():
                self.start_asked = newest_seq
                ask_start(f"asked the controller to start the walk of plan {newest_seq}")
            if state == "IDLE" or seq != newest_seq:
                return None  # it waits to be taken (the controller's view may lag) or started
        # from where the last walk ended (the plan the controller ran), else the stand pose
        feet = None if last is None else dict(last[0].gait.phases[-1].feet)
        return ("rest", cmd, params, extra, feet)

    # ---- the worker (caller holds the lock unless said otherwise) -----------------------------
    def has_work(self) -> bool:
        """(caller holds the lock)"""
        return self.pending is not None or self.online_job is not None

    def take_work(self) -> tuple[tuple[Any, ...] | None, tuple[WalkParams, dict[str, Any]] | None, Any, float | None]:
        """(caller holds the lock) (online job, else the new walk's parameters; the goal; the
        command time): the worker plans it now (``planning``)."""
        online, walk = self.online_job, None
        if online is None:
            assert self.pending is not None
            walk, self.pending = self.pending, None
        self.planning = True
        return online, walk, self.goal, self.cmd_time

    def next_seq(self) -> int:
        with self.lock:
            return self.plans_published + 1

    def record(self, plan: Plan, seq: int, intent: Any) -> None:
        """(caller holds the lock) ``plan`` was published as ``seq``."""
        self.plan = plan
        self.plans_published += 1
        self.published[seq] = (plan, intent)
        if plan.summary.get("splice_time_s") is None:
            self.awaiting = None  # a new walk: no update of the old one is pending
        for old in sorted(self.published)[:-PLANS_KEPT]:
            del self.published[old]

    def walk_failed(self, err: Exception) -> None:
        with self.lock:
            self.last_error = str(err)
            self.planning = False

    def walk_published(self, goal_start_seq: int | None) -> None:
        """(caller holds the lock) A new walk is published (``goal_start_seq``: the goal walk
        from where the last one ended, for the controller to start)."""
        self.goal_start_seq = goal_start_seq
        self.last_error = ""
        self.planning = False

    def _mark_planned(self, job: tuple[Any, ...]) -> None:
        """(caller holds the lock) An update found nothing to change or failed: its plan counts as
        planned for the job's intent (not retried every period)."""
        if job[0] == "update":
            seq = next((k for k, v in self.published.items() if v[0] is job[1]), None)
            if seq is not None:
                self.published[seq] = (job[1], job[3])

    def online_unchanged(self, job: tuple[Any, ...]) -> None:
        """An online job gave no plan (nothing to change)."""
        with self.lock:
            self._mark_planned(job)
            self.online_job = None
            self.planning = False

    def late_update(self, job: tuple[Any, ...], plan: Plan, now: float) -> str | None:
        """None if the plan of ``job`` still splices in time at node time ``now`` (a walk from rest
        always does), else the warning to log ('' for a recovery step): an update whose splice came
        within SPLICE_MARGIN (RECOVERY_MARGIN for a recovery step) of the walk while it was planned
        is dropped and counted; the next check plans it again."""
        from heeltoe_planner.step_adjust import RECOVERY_MARGIN

        if job[0] not in ("update", "step"):
            return None
        recovery = job[0] == "step"
        with self.lock:
            t0 = self.ctrl_walk_start
            if t0 is None or RecedingHorizon.in_time(plan, now - t0, RECOVERY_MARGIN if recovery else SPLICE_MARGIN):
                return None
            if recovery:
                self.recovery_errors += 1
                self.last_recovery = f"recovery update for t = {float(plan.summary['splice_time_s']):.3f} s late"
                self.online_job = None
                self.planning = False
                return ""
            self.updates_dropped_late += 1
            self.online_job = None
            self.planning = False
        return (f"plan update for t = {float(plan.summary['splice_time_s']):.3f} s dropped: the walk is at "
                       f"t = {now - t0:.3f} s, nearer than the margin; planning it again for the next step")

    def online_failed(self, job: tuple[Any, ...], err: Exception) -> bool:
        """An online job failed (the robot keeps its plan), counted; True if the failed job was a
        parameter change the walk can't continue with (the node then plans it as a new walk)."""
        with self.lock:
            if job[0] == "step":
                self.recovery_errors += 1
                self.last_recovery = f"recovery step refused: {err}"
                self.online_job = None
                self.planning = False
                return False
            self.update_errors += 1
            self.last_update_error = str(err)
            self.online_job = None
            self.planning = False
            self._mark_planned(job)  # do not retry the same infeasible intent every period
        return job[0] == "update" and job[3].kind == "params"

    def online_published(self, plan: Plan, seq: int, job: tuple[Any, ...], cmd_time: float | None) -> None:
        """(caller holds the lock) An online plan is published as ``seq``: counters, the update
        awaiting its splice, the command's latency."""
        if job[0] == "step":
            self.recovery_updates += 1
            f = plan.summary["recovery_footstep"]
            self.last_recovery = f"plan {seq}: footstep {plan.summary['recovery_step']} at ({f[0]:.3f}, {f[1]:.3f})"
        if plan.summary.get("splice_time_s") is not None:
            self.updates_published += 1
            self.awaiting = (seq, float(plan.summary["splice_time_s"]))
        else:
            self.awaiting = None  # a new walk: no update of the old one is pending
        if cmd_time is not None:
            self.replan_ms.append(1e3 * (time.perf_counter() - cmd_time))
            self.replan_ms = self.replan_ms[-REPLAN_SAMPLES:]
            if self.cmd_time == cmd_time:
                self.cmd_time = None
        self.online_job = None
        self.planning = False

    # ---- diagnostics --------------------------------------------------------------------------
    def diagnostics(self) -> tuple[str, str, dict[str, object]]:
        """(level 'ok' | 'warn' | 'error', message, values) of the planner's /diagnostics."""
        with self.lock:
            plan, n, refused, refusal, error, busy = (
                self.plan, self.plans_published, self.refused, self.last_refusal, self.last_error, self.planning,
            )
            goal, goals, goals_refused, goal_refusal = (
                self.goal, self.goals_received, self.goals_refused, self.last_goal_refusal,
            )
        values: dict[str, object] = {"plans_published": n, "refused_changes": refused, dg.PLANNING: busy}
        with self.lock:
            values.update(self._online_values())
        if refusal:
            values["last_refusal"] = refusal
        values.update({"goals_received": goals, dg.GOALS_REFUSED: goals_refused})
        if goal_refusal:
            values[dg.LAST_GOAL_REFUSAL] = goal_refusal
        if goal is not None:
            values[dg.GOAL] = f"{goal[0]:.4f}, {goal[1]:.4f}, {goal[2]:.4f}"
        if plan is None:
            return ("error", f"no plan: {error}", values) if error else ("warn", "planning", values)
        values.update(plan_values(plan))
        return ("warn", f"replanning failed: {error}", values) if error else ("ok", "plan published", values)

    def _online_values(self) -> dict[str, object]:
        """(caller holds the lock)"""
        rp = sorted(self.replan_ms)
        return {
            "mode": self.mode,
            "cmd_vel": "none" if self.cmd is None else ", ".join(f"{v:.3f}" for v in self.cmd),
            "cmd_vel_received": self.cmd_received,
            "cmd_vel_dropped": self.cmd_dropped,
            "cmd_vel_stale": self.cmd_stale,
            "last_cmd_vel_drop": self.last_cmd_drop,
            "updates_published": self.updates_published,
            "update_errors": self.update_errors,
            "updates_dropped_late": self.updates_dropped_late,
            "last_update_error": self.last_update_error,
            "step_requests": self.step_requests,
            "recovery_updates": self.recovery_updates,
            "recovery_errors": self.recovery_errors,
            "last_recovery": self.last_recovery,
            "controller_plan_seq": "n/a" if self.ctrl_seq is None else self.ctrl_seq,
            "replan_ms_p50": f"{rp[len(rp) // 2]:.1f}" if rp else "n/a",
            "replan_ms_p99": f"{rp[min(len(rp) - 1, int(0.99 * len(rp)))]:.1f}" if rp else "n/a",
        }


__all__ = ["PLANS_KEPT", "OnlineSession", "controller_view"]
