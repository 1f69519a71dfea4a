"""The planner node's worker (heeltoe_planner.plan_worker, issue #12), in process: a real
:class:`OnlineSession` and real plans (two steps), the node's side a
recording :class:`PlanOutlet`.  No DDS; the one threaded test waits on an event, not on time."""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable
from typing import Any

import pytest

from heeltoe_model.kinematics import RobotKinematics
from heeltoe_model.robot import load_robot
from heeltoe_planner.online import RecedingHorizon
from heeltoe_planner.online_session import OnlineSession
from heeltoe_planner.plan_worker import PlanOutlet, PlanWorker
from heeltoe_planner.planner_parameters import parameter_specs, walk_config

ROBOT = load_robot()
KIN = RobotKinematics(ROBOT)
DEFAULTS = {p.name: p.default for p in parameter_specs("robot.yaml")}
PARAMS, EXTRA = walk_config(DEFAULTS.__getitem__, {"n_steps": 2})
EVENT_TIMEOUT = 300.0  # [s] only a hung worker gets near this (a plan takes well under a second)


class Node:
    """The node's side: records what the worker publishes, logs and asks for."""

    def __init__(self, fail_messages: bool = False) -> None:
        self.published: list[Any] = []
        self.lines: list[tuple[str, str]] = []
        self.sites: dict[tuple[str, int], str] = {}
        self.diagnostics = 0
        self.fail_messages = fail_messages
        self.event = threading.Event()

    def messages(self, plan: Any, stamp_ns: int, seq: int) -> Any:
        if self.fail_messages:
            raise RuntimeError("message building failed")
        return ("messages of", seq)

    def publish(self, msgs: Any) -> None:
        self.published.append(msgs)
        self.event.set()

    def logger(self, level: str) -> Callable[[str], None]:
        """A log method that, like rclpy's logger, refuses a second severity from one call site."""

        def log(line: str) -> None:
            caller = sys._getframe(1)
            site = (caller.f_code.co_filename, caller.f_lineno)
            assert self.sites.setdefault(site, level) == level, f"{site} logs at {self.sites[site]} and {level}"
            self.lines.append((level, line))

        return log

    def outlet(self) -> PlanOutlet:
        def diagnostics() -> None:
            self.diagnostics += 1

        return PlanOutlet(self.messages, self.publish, self.logger("info"), self.logger("warning"), self.logger("error"),
                          diagnostics, lambda: 0.0, lambda: (PARAMS, EXTRA))


def session(pending: Any = (PARAMS, EXTRA)) -> OnlineSession:
    lock = threading.Lock()
    return OnlineSession(lock, threading.Condition(lock), RecedingHorizon(ROBOT, horizon_steps=2, kinematics=KIN), pending)


def test_a_new_walk_is_planned_published_and_recorded_under_its_sequence_number() -> None:
    """The pending walk: planned, its messages published once, the plan recorded as plan 1."""
    s, node = session(), Node()
    worker = PlanWorker(s, ROBOT, KIN, node.outlet())
    assert worker.serve(s.take_work())
    assert node.published == [("messages of", 1)]
    assert s.plan is not None and s.plan.params.n_steps == 2
    assert s.plans_published == 1 and not s.has_work()
    assert [level for level, _ in node.lines] == ["info"] and node.diagnostics == 1


def test_a_walk_that_fails_publishes_nothing_and_is_reported() -> None:
    """A failing walk: nothing published, the error logged and in the session, diagnostics sent."""
    s, node = session(), Node(fail_messages=True)
    assert PlanWorker(s, ROBOT, KIN, node.outlet()).serve(s.take_work())
    assert node.published == [] and s.plan is None
    assert node.lines[0][0] == "error" and "message building failed" in node.lines[0][1]
    assert "message building failed" in s.last_error and node.diagnostics == 1


def test_a_closed_worker_does_not_publish_the_plan_it_made() -> None:
    """close() before the plan is published: serve() returns False and publishes nothing."""
    s, node = session(), Node()
    worker = PlanWorker(s, ROBOT, KIN, node.outlet())
    work = s.take_work()
    worker.close()  # the thread never started: nothing to join
    assert not worker.serve(work)
    assert node.published == []


def test_an_online_job_from_rest_is_planned_for_the_command() -> None:
    """A velocity command from rest: the worker plans the steps for it and publishes them."""
    s, node = session(pending=None), Node()
    assert s.on_controller({"state": "IDLE", "plan_seq": "n/a", "walk_start_s": "n/a"})
    s.on_cmd_vel((0.2, 0.0, 0.0), 10.0, 10.0, 0.5)
    s.check(10.1, PARAMS, EXTRA, 0.5, lambda: True, lambda line: None)
    work = s.take_work()
    assert work[0] is not None and work[0][0] == "rest"
    assert PlanWorker(s, ROBOT, KIN, node.outlet()).serve(work)
    assert len(node.published) == 1 and node.published[0][1] == 1
    assert s.updates_published == 0 and s.plan is not None
    assert [level for level, _ in node.lines] == ["info"]


@pytest.mark.timeout(EVENT_TIMEOUT + 60)
def test_the_thread_serves_a_requested_walk_until_closed() -> None:
    """start(): the thread plans the walk requested after it started; close() stops it."""
    s, node = session(pending=None), Node()
    worker = PlanWorker(s, ROBOT, KIN, node.outlet())
    worker.start()
    s.request_walk((PARAMS, EXTRA))
    assert node.event.wait(EVENT_TIMEOUT), "the worker published nothing"
    worker.close()
    assert node.published == [("messages of", 1)]
    s.request_walk((PARAMS, EXTRA))  # after close: nobody plans it
    assert s.has_work() and len(node.published) == 1
