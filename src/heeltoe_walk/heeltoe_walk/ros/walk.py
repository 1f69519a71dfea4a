"""One walk's state, shared by its phases (:mod:`.run`).

:class:`Walk` holds what the phases hand on to each other: the node processes, the probe's
subscriptions and publishers, the schedules of the online inputs and their logs, the latest
diagnostics, and where the run's wall time went (``phases``, summary.json's ``phases_s``)."""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from heeltoe_walk.constants import SETTLE_S
from heeltoe_walk.state import WalkFailed, WalkResult


class Walk:
    """The state of one walk through the nodes (see the module docstring)."""

    def __init__(self, args: argparse.Namespace, probe: Any, domain_id: int, run_dir: Path, label: str,
                 params: dict[str, dict[str, Any]], record: bool, eff: dict[str, dict[str, Any]],
                 n_steps: int, duration: float):
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PointStamped, WrenchStamped
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState

        from heeltoe_msgs_py import contract as c
        from heeltoe_walk.processes import ProcessGroup

        self.args, self.probe, self.run_dir, self.label = args, probe, run_dir, label
        self.params, self.record, self.eff = params, record, eff
        self.n_steps, self.duration = n_steps, duration
        self.pl = eff["planner"]
        self.autostart = bool(eff["controller"].get("autostart", False))
        self.goal: tuple[float, float, float] | None = getattr(args, "goal", None)
        # the online inputs' schedules (consumed by the walk loop) and what was published
        self.cmd_vels = sorted(getattr(args, "cmd_vel", None) or [])
        self.param_ats = sorted(getattr(args, "param_at", None) or [], key=lambda pa: pa[0])
        self.goal_ats = sorted(getattr(args, "goal_at", None) or [])
        self.garbage_ats = sorted(getattr(args, "garbage_at", None) or [])
        self.garbage_log: list[list[Any]] = []
        self.goal_log: list[list[float]] = []
        self.param_log: list[list[Any]] = []
        self.pushes = sorted(args.push or [])
        self.goal_pub: Any = None
        self.cmd_pub: Any = None
        self.odom: Any = None

        self.group = ProcessGroup(run_dir / "logs", domain_id=domain_id)
        self.bag_path = run_dir / "walk.mcap" if record else None
        self.recorder: Any = None
        # the tick-rate topics: only their newest messages are read (GraphProbe.latest: a lean reader)
        self.clock = probe.latest(c.TOPIC_CLOCK, Clock)
        self.diag = probe.collect(c.TOPIC_DIAGNOSTICS, DiagnosticArray)
        self.zmp_meas = probe.latest(c.TOPIC_ZMP_MEASURED, PointStamped)
        self.zmp_ref = probe.latest(c.TOPIC_ZMP_REFERENCE, PointStamped)
        self.push_pub = probe.publisher(c.TOPIC_PUSH, WrenchStamped)
        self.commands = probe.latest(c.TOPIC_JOINT_COMMANDS, JointState)
        self.t_wall0 = time.monotonic()
        self.phases: dict[str, float] = {}
        self._phase_t = self.t_wall0
        self.progress: Any = None

        self.state = "?"
        self.sim_t = 0.0
        self.fell_t: float | None = None  # [s] sim time of the controller's first FALLEN status
        self.ok, self.reason = False, ""
        self.ctrl_vals: dict[str, str] = {}
        self.planner_vals: dict[str, str] = {}
        self.actual: dict[str, dict[str, Any]] = {}
        self.actual_error = ""
        self.resets_before = 0  # the controller's time_resets before walk.py's reset
        self.t_walk0 = float(eff["controller"].get("start_delay", SETTLE_S))  # [s] sim time the walk starts
        self.codes: dict[str, int | None] = {}
        self.watchdog_nodes: list[str] = []  # nodes whose shutdown watchdog fired (stacks in their log)

    def phase(self, name: str) -> None:
        """End the phase ``name`` (summary.json's ``phases_s``: where a run's wall time goes)."""
        now = time.monotonic()
        self.phases[name] = round(now - self._phase_t, 3)
        self._phase_t = now

    def check_alive(self) -> None:
        dead = self.group.dead()
        if dead:
            p = dead[0]
            tail = p.tail(8).strip().splitlines()
            why = tail[-1] if tail else "no output"
            raise WalkFailed(f"node {p.name} died (exit code {p.returncode()}): {why}")

    def wait_until(self, pred: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not pred():
            self.check_alive()
            if time.monotonic() > deadline:
                raise WalkFailed(f"timeout: {what} not within {timeout:.0f} s")
            time.sleep(0.02)

    def matched(self, pub: Any, node_name: str) -> bool:
        """``pub`` has matched ``node_name``'s subscription: that node's reader is in the graph and
        the writer counts it besides walk.py's own recorder (which subscribes to every recorded
        topic; counting readers alone would let a command go out before the node listens)."""
        from heeltoe_msgs_py import contract as c

        mine = int(self.recorder is not None and any(t.name == pub.topic_name for t in c.RECORDED_TOPICS))
        return (pub.get_subscription_count() >= 1 + mine
                and any(i.node_name == node_name for i in self.probe.node.get_subscriptions_info_by_topic(pub.topic_name)))

    def sim_time(self) -> float:
        m = self.clock.last
        return 0.0 if m is None else m.clock.sec + 1e-9 * m.clock.nanosec

    def result(self) -> WalkResult:
        return WalkResult(self.label, self.ok, self.reason, self.run_dir, self.bag_path, time.monotonic() - self.t_wall0,
                          self.sim_t, self.params, self.state, self.ctrl_vals, self.codes, self.eff, self.actual,
                          self.actual_error, {}, self.phases)
