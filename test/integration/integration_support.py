"""Helpers shared by the integration tests (imported as a module: pytest puts this folder on sys.path).

* :func:`run_walk_py`: ``walk.py --no-record --quiet`` as a process on the test's domain, its
  summary's main walk (``walks.heel_toe``) with the process's output tail and exit code;
* :func:`planner_values`: the planner's ``/diagnostics`` key/values in one DiagnosticArray;
* :func:`planner_input`: what a test of one planner input topic needs -- the plan collector
  (after the first plan), a ``/diagnostics`` collector and a publisher matched to the planner;
* waiting without fixed sleeps (:func:`wait_until`, :func:`matched`), known defects
  (:func:`expect_or_known`), ``/diagnostics`` through the contract's one parser (:class:`Diag`,
  :func:`wait_diag`), and the one sim stand-in for a lone controller (:class:`FakeSim`).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from heeltoe_msgs_py import contract as C
from heeltoe_msgs_py.contract import TOPIC_DIAGNOSTICS, TOPIC_PLAN_COM, TopicSpec
from heeltoe_msgs_py.diagnostics import diag_values
from heeltoe_msgs_py.lockstep import RESEND_INTERVAL, stamp_ns

ROOT = Path(__file__).resolve().parents[2]
TIMEOUT = 30.0  # [s] wall-clock limit of one wait on the graph or a message


def run_walk_py(tmp: Path, domain_id: int, *args: str, timeout: float = 900.0, record: bool = False) -> dict[str, Any]:
    """Run ``walk.py --no-record --quiet --out tmp *args`` on ``domain_id`` (``record``: the bag and
    its metrics, ``--no-report``, instead of ``--no-record``); return the summary's
    ``walks.heel_toe`` entry plus ``_stdout`` (the output's last 4000 characters) and ``_code``."""
    env = dict(os.environ)
    env["HEELTOE_DOMAIN_ID"] = str(domain_id)
    cmd = [sys.executable, str(ROOT / "walk.py"), "--no-report" if record else "--no-record", "--quiet",
           "--out", str(tmp), *args]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout, cwd=ROOT)
    summary = json.loads(((tmp / "latest").resolve() / "summary.json").read_text())
    walk: dict[str, Any] = summary["walks"]["heel_toe"]
    walk["_stdout"] = proc.stdout[-2000:] + proc.stderr[-2000:]
    walk["_code"] = proc.returncode
    return walk


def planner_values(msg: Any) -> dict[str, str]:
    """The key/values of the planner's status in a DiagnosticArray ({} when it has none)."""
    return diag_values(msg, C.NODE_PLANNER) or {}


def planner_input(probe: Any, spec: TopicSpec, msg_type: type) -> tuple[Any, Any, Any]:
    """(plan trunk-path collector holding the first plan, /diagnostics collector, publisher on
    ``spec`` matched to the planner's subscription)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Path as PathMsg

    com = probe.collect(TOPIC_PLAN_COM, PathMsg)
    com.wait_for(1, TIMEOUT)
    diag = probe.collect(TOPIC_DIAGNOSTICS, DiagnosticArray)
    pub = probe.publisher(spec, msg_type)
    probe.wait_for_subscribers(spec.name, timeout=TIMEOUT)
    matched(pub)
    return com, diag, pub


# ---- waiting and known defects ------------------------------------------------------------------
def wait_until(fn: Callable[[], bool], timeout: float, what: str, alive: Callable[[], None] = lambda: None) -> None:
    """Poll ``fn`` (10 ms period; ``alive()`` between, which raises if a process died) until true,
    or raise TimeoutError naming ``what``."""
    deadline = time.monotonic() + timeout
    while not fn():
        alive()
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.01)


def matched(pub: Any, what: str | None = None, timeout: float = TIMEOUT) -> Any:
    """``pub`` once its writer matched at least one reader (discovery, no fixed sleep)."""
    wait_until(lambda: pub.get_subscription_count() >= 1, timeout, f"a reader of {what or pub.topic_name}")
    return pub


def expect_or_known(ok: bool, issue: str | None, detail: str) -> None:
    """Assert ``ok``; where a node is known to violate it (``issue``) xfail instead, and fail
    once the property holds, so that the known-issue marker is removed."""
    import pytest

    if issue is None:
        assert ok, detail
    elif ok:
        pytest.fail(f"known issue fixed, remove its marker: {issue}")
    else:
        pytest.xfail(f"{issue} -- {detail}")


def node_subscribes(probe: Any, topic: str, node: str) -> bool:
    return any(i.node_name == node for i in probe.node.get_subscriptions_info_by_topic(topic))


def node_publishes(probe: Any, topic: str, node: str) -> bool:
    return any(i.node_name == node for i in probe.node.get_publishers_info_by_topic(topic))


# ---- /diagnostics ----------------------------------------------------------------------------------
class Diag:
    """The ``/diagnostics`` statuses of the nodes, one subscription; parsed by the contract's one
    parser (:func:`heeltoe_msgs_py.diagnostics.diag_values`: the status' message under
    :data:`~heeltoe_msgs_py.diagnostics.MESSAGE`).  ``node``: the node the methods read when they are
    given none."""

    def __init__(self, probe: Any, node: str | None = None, qos: Any = None) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        self.node = node
        self.col = probe.collect(TOPIC_DIAGNOSTICS, DiagnosticArray, *(() if qos is None else (qos,)))

    def all(self, node: str | None = None, since: int = 0) -> list[dict[str, str]]:
        """Every status of ``node`` among the messages from index ``since`` on."""
        name = node or self.node
        return [v for m in list(self.col.messages[since:]) if (v := diag_values(m, name)) is not None]

    def last(self, node: str | None = None) -> dict[str, str] | None:
        got = self.all(node)
        return got[-1] if got else None

    def mark(self) -> int:
        """An index for ``since``: the messages received so far."""
        return len(self.col.messages)

    def wait(self, pred: Callable[[dict[str, str]], bool] = lambda v: True, timeout: float = TIMEOUT, *,
             node: str | None = None, alive: Callable[[], None] = lambda: None, since: int | None = None,
             fresh: bool = False) -> dict[str, str]:
        """The first status of ``node`` that satisfies ``pred``: among the messages from ``since``
        on (all if None), or from now on if ``fresh`` (the received ones are cleared)."""
        name = node or self.node
        if fresh:
            self.col.clear()
        found: list[dict[str, str]] = []

        def check() -> bool:
            for m in list(self.col.messages[since or 0:]):
                v = diag_values(m, name)
                if v is not None and pred(v):
                    found.append(v)
                    return True
            return False

        try:
            wait_until(check, timeout, f"{name} /diagnostics", alive)
        except TimeoutError:
            raise TimeoutError(f"no {name} /diagnostics as expected within {timeout} s; last: {self.last(name)}") from None
        return found[0]

    def close(self, probe: Any) -> None:
        probe.node.destroy_subscription(self.col.subscription)


def wait_diag(probe: Any, node: str, pred: Callable[[dict[str, str]], bool] = lambda v: True,
              timeout: float = TIMEOUT) -> dict[str, str]:
    """The first ``node`` status received from now on that satisfies ``pred`` (a subscription of its own)."""
    diag = Diag(probe, node)
    try:
        return diag.wait(pred, timeout)
    finally:
        diag.close(probe)


# ---- the sim stand-in -------------------------------------------------------------------------------
SENSOR_KEYS = ("odom", "imu", "wl", "wr", "js")  # the sim's publication order: /joint_states last
FZ_STAND = 0.5 * 80.0 * 9.81  # [N] per foot of the standing robot


def sensor_specs() -> dict[str, tuple[TopicSpec, type]]:
    """key -> (contract topic, message type) of the five observation topics."""
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu, JointState

    return {"odom": (C.TOPIC_ODOM, Odometry), "imu": (C.TOPIC_IMU, Imu), "wl": (C.TOPIC_L_ANKLE_FT, WrenchStamped),
            "wr": (C.TOPIC_R_ANKLE_FT, WrenchStamped), "js": (C.TOPIC_JOINT_STATES, JointState)}


def plan_specs() -> dict[str, tuple[TopicSpec, type]]:
    """key -> (contract topic, message type) of the three plan topics."""
    from nav_msgs.msg import Path as PathMsg
    from trajectory_msgs.msg import JointTrajectory

    return {"traj": (C.TOPIC_PLAN_JOINT_TRAJECTORY, JointTrajectory), "zmp": (C.TOPIC_PLAN_ZMP, PathMsg),
            "com": (C.TOPIC_PLAN_COM, PathMsg)}


def standing_observation(key: str, t: float, q: Any, height: float = 0.55) -> Any:
    """Observation ``key`` (:data:`SENSOR_KEYS`) of a robot standing still in pose ``q`` at sim time ``t``."""
    import numpy as np

    from heeltoe_msgs_py.conversions import arrays_to_imu, arrays_to_joint_state, arrays_to_odometry, arrays_to_wrench

    if key == "odom":
        return arrays_to_odometry(t, [0.0, 0.0, height], [0, 0, 0, 1], [0, 0, 0], [0, 0, 0])
    if key == "imu":
        return arrays_to_imu(t, [0, 0, 0, 1], [0, 0, 0], [0, 0, 9.81])
    if key in ("wl", "wr"):
        return arrays_to_wrench(t, [0, 0, FZ_STAND], [0, 0, 0], "l_ankle" if key == "wl" else "r_ankle")
    return arrays_to_joint_state(t, q, np.zeros(12), np.zeros(12))


class FakeSim:
    """The test as the sim of a lone controller_node: per tick k (sim time ``t0 + k dt``) ``/clock``,
    then odom, imu, the two wrenches and ``/joint_states`` stamped t_k (:meth:`message`: a robot
    standing still in pose ``q`` whatever is commanded, so the controller's commands are a function
    of its plan time only), and the sim's side of the lockstep protocol: a tick is published again
    every RESEND_INTERVAL until its answer comes.  ``plan_topics``: key -> topic name of the plan
    publishers (``traj``, ``zmp``, ``com``; a test's private remaps)."""

    def __init__(self, probe: Any, q: Any, plan_topics: dict[str, str] | None = None, *, t0: float = 10.0,
                 dt: float = 0.005, height: float = 0.55, qos: Any = None) -> None:
        from geometry_msgs.msg import PointStamped
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState

        self.probe, self.q, self.t0, self.dt, self.height = probe, q, t0, dt, height
        self.k = 0
        self.sent: tuple[int, list[tuple[Any, Any]]] = (-1, [])
        self.clock = probe.publisher(C.TOPIC_CLOCK, Clock)
        self.pub = {key: probe.publisher(spec, typ) for key, (spec, typ) in sensor_specs().items()}
        self.plan_pub = {key: probe.publisher(plan_topics[key], typ, spec.qos)
                         for key, (spec, typ) in plan_specs().items()} if plan_topics else {}
        for pub in (self.clock, *self.pub.values(), *self.plan_pub.values()):
            matched(pub, timeout=60.0)
        extra = () if qos is None else (qos,)
        self.commands = probe.collect(C.TOPIC_JOINT_COMMANDS, JointState, *extra)
        self.zmp_ref = probe.collect(C.TOPIC_ZMP_REFERENCE, PointStamped, *extra)
        self.diag = Diag(probe, C.NODE_CONTROLLER, qos)

    def message(self, key: str, t: float) -> Any:
        return standing_observation(key, t, self.q, self.height)

    def tick(self, skip: tuple[str, ...] = (), replace: dict[str, Callable[[float], Any]] | None = None,
             before: Sequence[tuple[str, Any]] = ()) -> int:
        """Publish tick k: /clock, ``before`` (key, message) pairs, then the observations not in
        ``skip`` (``replace[key](t)`` instead of :meth:`message`); its stamp [ns] (``self.t``: its time)."""
        from rosgraph_msgs.msg import Clock

        from heeltoe_msgs_py.conversions import sec_to_stamp

        t = self.t0 + self.k * self.dt
        self.k += 1
        self.t = t
        stamp = sec_to_stamp(t)
        msgs = [(self.clock, Clock(clock=stamp))] + [(self.pub[key], msg) for key, msg in before]
        msgs += [(self.pub[key], (replace or {}).get(key, lambda t, key=key: self.message(key, t))(t))
                 for key in SENSOR_KEYS if key not in skip]
        self.sent = (stamp_ns(stamp), msgs)
        for pub, msg in msgs:
            pub.publish(msg)
        return stamp_ns(stamp)

    def answer(self, ns: int, timeout: float = 5.0, resend: bool = True) -> Any:
        """The controller's answer to tick ``ns``; ``resend``: the tick's messages are published
        again every RESEND_INTERVAL until it comes (the lockstep protocol)."""
        deadline = time.monotonic() + timeout
        while True:
            left = max(0.0, deadline - time.monotonic())
            try:
                return self.commands.wait_for(1, min(RESEND_INTERVAL, left) if resend else left,
                                              lambda m: stamp_ns(m.header.stamp) == ns)[-1]
            except TimeoutError:
                if time.monotonic() >= deadline:
                    raise
            if self.sent[0] == ns:
                for pub, msg in self.sent[1]:
                    pub.publish(msg)

    def step(self, timeout: float = 5.0) -> Any:
        """A complete tick and the controller's answer to it (lockstep)."""
        return self.answer(self.tick(), timeout)

    def step_until(self, pred: Callable[[dict[str, str]], bool], timeout: float = 60.0) -> dict[str, str]:
        """Answered ticks until a controller status received meanwhile satisfies ``pred``."""
        deadline = time.monotonic() + timeout
        while True:
            mark = self.diag.mark()
            self.step()
            for v in self.diag.all(since=mark):
                if pred(v):
                    return v
            if time.monotonic() > deadline:
                raise TimeoutError(f"no controller status as expected; last {self.diag.last()}")

    def publish_plan(self, msgs: dict[str, Any]) -> None:
        """The plan messages (``zmp``, ``com``, then ``traj``) on the test's plan topics."""
        for key in ("zmp", "com", "traj"):
            self.plan_pub[key].publish(msgs[key])

    def close(self) -> None:
        """Destroy the test's publishers (the latched plan ones above all) and subscriptions."""
        for pub in (self.clock, *self.pub.values(), *self.plan_pub.values()):
            self.probe.node.destroy_publisher(pub)
        for col in (self.commands, self.zmp_ref, self.diag.col):
            self.probe.node.destroy_subscription(col.subscription)
