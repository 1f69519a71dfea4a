"""The planner node's worker thread, ROS-free (issue #12: the node only wires ROS).

:class:`PlanWorker` waits on the session's condition (``OnlineSession.wake``, the node's lock)
until :class:`~heeltoe_planner.online_session.OnlineSession` has work, takes it (an online job
before a new walk) and plans it outside the lock: a new walk with
:func:`~heeltoe_planner.planner_jobs.walk_plan` (the fixed walk of the parameters, or the walk to
the goal from where the last walk ended) or an online job with
:func:`~heeltoe_planner.planner_jobs.online_plan` (from rest, a receding-horizon update, a recovery
step).  It builds the plan's messages and publishes them under the lock, recording the plan in the
session by its sequence number.  A plan that fails is reported (the session's counters, the log,
``/diagnostics``) and the robot keeps the plan it has; an online job the walk can't continue with
queues a new walk of the parameters.  An update planned too late for its splice is dropped
(:meth:`OnlineSession.late_update`).

What it needs from the node (the messages, the publishers, the logger, the clock, the parameters)
is a :class:`PlanOutlet` of callables, so the worker runs in process in the unit tests.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from heeltoe_model.robot import RobotParams
from heeltoe_model.walk_params import WalkParams
from heeltoe_planner.online import Intent
from heeltoe_planner.online_session import OnlineSession
from heeltoe_planner.plan import Plan
from heeltoe_planner.planner_jobs import online_line, online_plan, recovery_line, walk_plan

Work = tuple[tuple[Any, ...] | None, tuple[WalkParams, dict[str, Any]] | None, Any, float | None]


@dataclass(frozen=True)
class PlanOutlet:
    """The node's side of the worker.

    messages(plan, stamp_ns, seq): the plan's four topic messages (the node: their serialized
    bytes, :func:`heeltoe_planner.plan_topics.plan_payloads`); publish(messages): send them
    (called under the lock); info / warning / error(line): log at that severity (the node's
    logger's methods: rclpy refuses two severities from one call site, so each severity has its
    own); diagnostics(): publish ``/diagnostics`` now; now(): the node clock [s]; current(): the
    walk of the parameters in force (WalkParams, extra options).
    """

    messages: Callable[[Plan, int, int], Any]
    publish: Callable[[Any], None]
    info: Callable[[str], None]
    warning: Callable[[str], None]
    error: Callable[[str], None]
    diagnostics: Callable[[], None]
    now: Callable[[], float]
    current: Callable[[], tuple[WalkParams, dict[str, Any]]]


class PlanWorker:
    """See the module docstring: :meth:`start` the thread, :meth:`close` it; :meth:`serve` plans
    and publishes one item of :meth:`OnlineSession.take_work` (what the thread does per item)."""

    def __init__(self, session: OnlineSession, robot: RobotParams, kinematics: Any, outlet: PlanOutlet) -> None:
        self.s, self.robot, self.kin, self.out = session, robot, kinematics, outlet
        self._stop = False
        self._thread = threading.Thread(target=self.run, name="heeltoe-planner-worker", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def close(self, timeout: float = 5.0) -> None:
        """Stop the thread (a plan being made is not published) and wait for it up to ``timeout`` [s]."""
        with self.s.wake:
            self._stop = True
            self.s.wake.notify_all()
        if self._thread.ident is not None:
            self._thread.join(timeout=timeout)

    def run(self) -> None:
        """The thread: serve the session's work until :meth:`close`."""
        while True:
            with self.s.wake:
                while not self.s.has_work() and not self._stop:
                    self.s.wake.wait()
                if self._stop:
                    return
                work = self.s.take_work()
            if not self.serve(work):
                return

    def serve(self, work: Work) -> bool:
        """Plan and publish ``work`` = ``(online job, walk, goal, command time)`` of
        :meth:`OnlineSession.take_work`; False if the worker was closed before it published."""
        online, walk, goal, cmd_time = work
        if online is not None:
            self._run_online(online, cmd_time)
            return True
        assert walk is not None
        return self._run_walk(walk, goal)

    def _run_walk(self, walk: tuple[WalkParams, dict[str, Any]], goal: Any) -> bool:
        params, extra = walk
        try:
            feet = None if goal is None else self.s.rest_feet()  # after a walk: from where it ended
            plan = walk_plan(goal, params, extra, self.robot, self.kin, feet)
            seq = self.s.next_seq()
            msgs = self.out.messages(plan, time.time_ns(), seq)
        except Exception as err:  # noqa: BLE001 - report, keep the old plan
            self.s.walk_failed(err)
            self.out.error(f"replanning failed, the old plan stays published: {err}")
            self.out.diagnostics()
            return True
        intent = Intent("goal", goal, params) if goal is not None else Intent("params", None, params)
        with self.s.lock:
            if self._stop:
                return False
            self._publish(plan, msgs, seq, intent)
            self.s.walk_published(seq if goal is not None and feet is not None else None)
        self.out.info(plan.summary_line())
        self.out.diagnostics()
        return True

    def _publish(self, plan: Plan, msgs: Any, seq: int, intent: Any) -> None:
        """Publish one plan's messages (caller holds the lock) and remember it by ``seq``."""
        self.out.publish(msgs)
        self.s.record(plan, seq, intent)

    def _run_online(self, job: tuple[Any, ...], cmd_time: float | None) -> None:
        """Plan an online job and publish it (an update names its splice time)."""
        try:
            tic = time.perf_counter()
            plan, intent = online_plan(job, self.s.rh, self.robot, self.kin)
            planned = time.perf_counter()
            if plan is None:
                self.s.online_unchanged(job)
                return
            late = self.s.late_update(job, plan, self.out.now())  # None: in time
            if late is not None:  # dropped (with the warning, if any)
                if late:
                    self.out.warning(late)
                return
            seq = self.s.next_seq()
            msgs = self.out.messages(plan, time.time_ns(), seq)
            built = time.perf_counter()
        except Exception as err:  # noqa: BLE001 - report; the robot walks on with the plan it has
            retry = self.s.online_failed(job, err)
            what = "recovery step" if job[0] == "step" else "online plan"
            self.out.error(f"{what} failed, the robot keeps its plan: {err}")
            if retry:
                with self.s.wake:  # a change the walk can't continue with (e.g. its timing): a new walk
                    self.s.pending = self.out.current()
                    self.s.wake.notify_all()
            return
        with self.s.lock:
            self._publish(plan, msgs, seq, intent)
            published = time.perf_counter()
            self.s.online_published(plan, seq, job, cmd_time)
        if job[0] == "step":
            self.out.info(recovery_line(plan, seq))
        self.out.info(online_line(plan, seq, intent, tic, planned, built, published, cmd_time))
        self.out.diagnostics()
