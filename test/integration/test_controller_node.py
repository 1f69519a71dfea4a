"""controller_node as a process: answers every observation stamp, parameters, NaN, FAULT, start.

One node process for the module (wall clock: ``use_sim_time:=false``, 50 Hz), driven by a test
feeder that publishes the five observation messages of a standing robot stamped with the wall
time (odom, imu, wrenches, and /joint_states last, as the sim does).  The process is stopped
in the fixture's finalizer whatever happens.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from integration_support import SENSOR_KEYS, standing_observation  # noqa: E402
from nav_msgs.msg import Odometry, Path  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from heeltoe_model.robot import stand_pose  # noqa: E402
from heeltoe_msgs_py import contract as C  # noqa: E402
from heeltoe_msgs_py.conversions import (  # noqa: E402
    arrays_to_joint_state,
    sec_to_stamp,
)
from heeltoe_msgs_py.diagnostics import diag_values  # noqa: E402
from heeltoe_msgs_py.lockstep import RESEND_INTERVAL, stamp_ns  # noqa: E402
from heeltoe_msgs_py.plan_messages import arrays_to_joint_trajectory, arrays_to_path  # noqa: E402

NODE = C.NODE_CONTROLLER
RATE = 50.0
TIMEOUT = 0.5  # sensor_timeout [s] (wall)


ATTEMPTS = 300  # sends of an unanswered observation set, RESEND_INTERVAL apart (30 s)


def wait_publisher_matched(probe: Any, pubs: list[Any], timeout: float = 30.0) -> None:
    """Each publisher in ``pubs`` has matched as many subscriptions as the graph counts on its topic."""
    deadline = time.monotonic() + timeout
    while True:
        short = [(p.topic_name, p.get_subscription_count(), probe.node.count_subscribers(p.topic_name)) for p in pubs]
        short = [x for x in short if x[2] < 1 or x[1] < x[2]]
        if not short:
            return
        if time.monotonic() > deadline:
            raise TimeoutError(f"publishers not matched by every subscriber (topic, matched, in graph): {short}")
        time.sleep(0.01)


def until_answered(cmds: Any, send: Callable[[int], int]) -> None:
    """``send(attempt)`` publishes an observation set and returns its stamp [ns]; repeat every
    RESEND_INTERVAL until a /joint_commands with that stamp arrives (at most ATTEMPTS times):
    the sim's side of the lockstep protocol (the same tick again until it is answered)."""
    for attempt in range(ATTEMPTS):
        ns = send(attempt)
        try:
            cmds.wait_for(1, RESEND_INTERVAL, lambda m, ns=ns: stamp_ns(m.header.stamp) == ns)
            return
        except TimeoutError:
            if attempt == ATTEMPTS - 1:
                raise

class Feeder:
    """Publishes standing-robot observation sets; ``run()`` does it at RATE in a thread."""

    def __init__(self, probe: Any, q: np.ndarray) -> None:
        self.q = q
        self.pub = {
            "odom": probe.publisher(C.TOPIC_ODOM, Odometry),
            "imu": probe.publisher(C.TOPIC_IMU, Imu),
            "wl": probe.publisher(C.TOPIC_L_ANKLE_FT, WrenchStamped),
            "wr": probe.publisher(C.TOPIC_R_ANKLE_FT, WrenchStamped),
            "js": probe.publisher(C.TOPIC_JOINT_STATES, JointState),
        }
        self.clock = probe.node.get_clock()
        self.stamps: list[int] = []
        self.probe = probe
        self.wait_matched()

    def wait_matched(self, timeout: float = 30.0) -> None:
        """Every observation publisher has matched every subscription the graph shows on its
        topic, the controller's among them (a volatile message sent before that is lost, and
        its set never completes).  Not just one: the session probe itself may still subscribe
        to these topics for an earlier module's fixture, and that match comes first."""
        wait_publisher_matched(self.probe, list(self.pub.values()), timeout)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def publish(self) -> int:
        return self.publish_at(self.clock.now().nanoseconds * 1e-9)

    def publish_at(self, t: float) -> int:
        stamp = sec_to_stamp(t)
        for key in SENSOR_KEYS:  # /joint_states last, as the sim
            self.pub[key].publish(standing_observation(key, t, self.q))
        ns = stamp_ns(stamp)
        self.stamps.append(ns)
        return ns

    def _loop(self) -> None:
        while not self._stop.is_set():
            self.publish()
            self._stop.wait(1.0 / RATE)

    def run(self) -> None:
        if self._thread is None:
            self._stop.clear()
            self._thread = threading.Thread(target=self._loop, daemon=True)
            self._thread.start()

    def stop(self) -> None:
        if self._thread is not None:
            self._stop.set()
            self._thread.join(2.0)
            self._thread = None


@pytest.fixture(scope="module")
def controller(request, probe, domain_id, tmp_path_factory, robot):
    from conftest import _wait_for_previous_nodes_to_leave

    from heeltoe_walk.processes import ProcessGroup

    _wait_for_previous_nodes_to_leave(request)
    group = ProcessGroup(tmp_path_factory.mktemp("controller_node"), domain_id=domain_id)
    proc = group.start(
        "controller_node",
        params={"use_sim_time": False, "rate_hz": RATE, "sensor_timeout": TIMEOUT, "preview_time": 1.6},
    )
    request.addfinalizer(lambda: group.stop_all(timeout=2.0))
    probe.wait_for_subscribers(C.TOPIC_JOINT_STATES.name, timeout=30.0)
    probe.wait_for_service(C.SERVICE_START, timeout=30.0)
    feeder = Feeder(probe, stand_pose(robot, 0.55))
    state = {
        "proc": proc,
        "feeder": feeder,
        "commands": probe.collect(C.TOPIC_JOINT_COMMANDS, JointState),
        "diag": probe.collect(C.TOPIC_DIAGNOSTICS, DiagnosticArray),
    }
    for spec in (C.TOPIC_JOINT_COMMANDS, C.TOPIC_DIAGNOSTICS):
        probe.wait_for_publishers(spec.name, timeout=30.0)
    # the controller's publishers must have matched these new subscriptions (seen in the full
    # suite on the loaded machine: the first /joint_commands was lost and never came again)
    state["commands"].wait_matched(timeout=30.0)
    state["diag"].wait_matched(timeout=30.0)
    yield state
    feeder.stop()
    if not proc.alive():
        print(proc.tail(40))


def _wait_diag(ctl: dict[str, Any], pred: Callable[[dict[str, str]], bool], timeout: float = 10.0) -> dict[str, str]:
    col = ctl["diag"]
    col.clear()
    msgs = col.wait_for(1, timeout, lambda m: (v := diag_values(m, NODE)) is not None and pred(v))
    v = diag_values(msgs[-1], NODE)
    assert v is not None
    return v


def test_lockstep_on_sim_time_answers_each_tick_in_order(nodes, probe, robot):
    """With use_sim_time (the default) and /clock driven like the sim does (clock t_k, then the
    five messages stamped t_k, then wait for the answer, re-sending the tick until it comes), every
    tick is answered with its exact stamp, in order -- also after the stamps restart at 0 (a sim
    reset) -- and a re-sent tick again with the identical command."""
    from rosgraph_msgs.msg import Clock

    proc = nodes.start("controller_node", params={"rate_hz": 200.0})
    probe.wait_for_subscribers(C.TOPIC_JOINT_STATES.name, timeout=30.0)
    probe.wait_for_subscribers(C.TOPIC_CLOCK.name, timeout=30.0)
    clock_pub = probe.publisher(C.TOPIC_CLOCK, Clock)
    wait_publisher_matched(probe, [clock_pub])
    feeder = Feeder(probe, stand_pose(robot, 0.55))
    cmds = probe.collect(C.TOPIC_JOINT_COMMANDS, JointState)
    probe.wait_for_publishers(C.TOPIC_JOINT_COMMANDS.name, timeout=30.0)
    def send_at(t: float) -> int:
        clock_pub.publish(Clock(clock=sec_to_stamp(t)))
        return feeder.publish_at(t)

    for t0 in (10.0, 0.0):  # the second episode starts over at 0 (a sim reset)
        for k in range(20):
            t = t0 + k * 0.005
            until_answered(cmds, lambda attempt, t=t: send_at(t))
    stamps = [stamp_ns(m.header.stamp) for m in cmds.messages]
    # every tick answered, in order, across the reset (a re-sent one possibly more than once)
    assert list(dict.fromkeys(stamps)) == list(dict.fromkeys(feeder.stamps))
    first: dict[int, tuple[tuple[float, ...], tuple[float, ...]]] = {}
    for m in cmds.messages:  # ... and then always with the identical command (answered from the cache)
        key = (tuple(m.position), tuple(m.velocity))
        ns = stamp_ns(m.header.stamp)
        assert first.setdefault(ns, key) == key, f"a re-sent tick answered differently: {ns}"
    assert proc.alive()


def test_joint_commands_answer_every_observation_stamp(controller, robot):
    """Each complete observation set gets one /joint_commands stamped exactly with its stamp:
    12 names, finite positions and velocities, the stand pose while IDLE without a plan."""
    feeder, cmds = controller["feeder"], controller["commands"]
    t_first = feeder.clock.now().nanoseconds * 1e-9
    until_answered(cmds, lambda attempt: feeder.publish_at(t_first))  # re-sent until answered, as the sim does
    time.sleep(0.03)  # the next stamp at least one control period (RATE) later: a new tick
    feeder.stamps.clear()
    for _ in range(5):
        ns = feeder.publish()
        got = cmds.wait_for(1, 10.0, lambda m, ns=ns: stamp_ns(m.header.stamp) == ns)
        m = got[-1]
        assert list(m.name) == list(C.JOINT_NAMES)
        assert np.allclose(m.position, stand_pose(robot, 0.55), atol=1e-9)
        assert len(m.velocity) == 12 and np.all(np.isfinite(m.velocity))
        time.sleep(0.03)
    feeder.run()
    time.sleep(1.0)
    feeder.stop()
    time.sleep(0.2)
    answered = {stamp_ns(m.header.stamp) for m in cmds.messages}
    assert set(feeder.stamps) <= answered


def test_a_plan_from_the_topics_is_taken(controller, probe, robot):
    """A 3 s standing plan on the three latched planner topics is converted and taken."""
    n = 151
    t = np.arange(n) * 0.02
    q = np.tile(stand_pose(robot, 0.55), (n, 1))
    probe.publisher(C.TOPIC_PLAN_ZMP, Path).publish(arrays_to_path(t, np.zeros((n, 2))))
    probe.publisher(C.TOPIC_PLAN_COM, Path).publish(
        arrays_to_path(t, np.tile([0.0, 0.0, 0.55], (n, 1)), np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)))
    )
    probe.publisher(C.TOPIC_PLAN_JOINT_TRAJECTORY, JointTrajectory).publish(
        arrays_to_joint_trajectory(t, q, np.zeros_like(q))
    )
    controller["feeder"].run()
    v = _wait_diag(controller, lambda v: v["plan_samples"] == str(n), timeout=15.0)
    assert v["state"] == "IDLE" and v["plans_taken"] == "1"


def _publish_stand_plan(probe, robot, n: int, trunk_model: str) -> None:  # noqa: ANN001
    t = np.arange(n) * 0.02
    q = np.tile(stand_pose(robot, 0.55), (n, 1))
    probe.publisher(C.TOPIC_PLAN_ZMP, Path).publish(arrays_to_path(t, np.zeros((n, 2))))
    probe.publisher(C.TOPIC_PLAN_COM, Path).publish(
        arrays_to_path(t, np.tile([0.0, 0.0, 0.55], (n, 1)), np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)))
    )
    traj = arrays_to_joint_trajectory(t, q, np.zeros_like(q))
    traj.header.frame_id = trunk_model
    probe.publisher(C.TOPIC_PLAN_JOINT_TRAJECTORY, JointTrajectory).publish(traj)


def test_a_plan_whose_trunk_model_contradicts_plan_zmp_model_is_refused(controller, probe, robot):
    """A plan whose joint trajectory says its trunk is the thesis' three-mass one is refused (with the
    reason) under plan_zmp_model = whole_body; switching plan_zmp_model to three_mass takes it, and
    switching back is then refused as contradicting that plan (the node keeps what it did)."""
    controller["feeder"].run()
    taken = int(_wait_diag(controller, lambda v: True)["plans_taken"])
    _publish_stand_plan(probe, robot, 161, "three_mass")
    v = _wait_diag(controller, lambda v: "contradicts" in v["plan_status"], timeout=15.0)
    assert "plan_zmp_model = 'whole_body'" in v["plan_status"] and v["plans_taken"] == str(taken)
    res = probe.set_parameters(NODE, {"plan_zmp_model": "three_mass"})
    assert res[0].successful, res[0].reason
    v = _wait_diag(controller, lambda v: v["plan_samples"] == "161", timeout=15.0)
    assert v["plans_taken"] == str(taken + 1) and v["plan_status"] == "ok"
    back = probe.set_parameters(NODE, {"plan_zmp_model": "whole_body"})
    assert not back[0].successful and "contradicts" in back[0].reason and "three_mass" in back[0].reason
    assert probe.get_parameters(NODE, ["plan_zmp_model"])["plan_zmp_model"] == "three_mass"
    # restore the module's controller: a plan that does not name its model, then the default model
    _publish_stand_plan(probe, robot, 171, "")
    _wait_diag(controller, lambda v: v["plan_samples"] == "171", timeout=15.0)
    assert probe.set_parameters(NODE, {"plan_zmp_model": "whole_body"})[0].successful


def test_parameters_good_taken_bad_refused_with_reason_and_gains_unchanged(controller, probe):
    """preview_time 1.0 s is accepted and the gains follow (50 steps); preview_time below one
    tick and zmp_weight < 0 are refused with reasons naming them, the gains stay."""
    controller["feeder"].run()
    res = probe.set_parameters(NODE, {"preview_time": 1.0})
    assert res[0].successful, res[0].reason
    before = _wait_diag(controller, lambda v: v["preview_steps"] == "50")
    bad = probe.set_parameters(NODE, {"preview_time": 0.001})
    assert not bad[0].successful and "preview_time" in bad[0].reason and "tick" in bad[0].reason
    neg = probe.set_parameters(NODE, {"zmp_weight": -1.0})
    assert not neg[0].successful and "zmp_weight" in neg[0].reason
    after = _wait_diag(controller, lambda v: True)
    assert (after["preview_steps"], after["K_s"], after["zmp_weight"]) == (
        before["preview_steps"], before["K_s"], before["zmp_weight"])
    assert probe.get_parameters(NODE, ["preview_time"])["preview_time"] == pytest.approx(1.0)


def test_a_nan_message_is_dropped_and_counted(controller, probe, robot):
    """A /joint_states with NaN is dropped (counted in /diagnostics), and no command carries NaN."""
    controller["feeder"].run()
    js = arrays_to_joint_state(time.time(), stand_pose(robot, 0.55))
    js.position[3] = float("nan")
    probe.publisher(C.TOPIC_JOINT_STATES, JointState).publish(js)
    v = _wait_diag(controller, lambda v: int(v["dropped /joint_states"]) >= 1)
    assert int(v["dropped /joint_states"]) >= 1
    assert all(np.all(np.isfinite(m.position)) for m in controller["commands"].messages)


def test_stalled_sensors_fault_and_recover(controller):
    """With no sensor data for longer than sensor_timeout the node reports FAULT naming the stale
    topics; when data comes back it leaves FAULT."""
    feeder = controller["feeder"]
    feeder.run()
    _wait_diag(controller, lambda v: v["state"] in ("IDLE", "DONE"))
    feeder.stop()
    v = _wait_diag(controller, lambda v: v["state"] == "FAULT", timeout=10.0)
    assert "stale" in v["reason"] and "/joint_states" in v["reason"]
    feeder.run()
    v = _wait_diag(controller, lambda v: v["state"] != "FAULT", timeout=10.0)
    assert v["state"] in ("IDLE", "DONE")


def test_a_tick_answered_in_fault_is_not_computed_again_when_its_set_completes(controller, probe, robot):
    """In FAULT a lone /joint_states stamped t is answered at once with the held command (a
    lockstep sim can step on); the rest of t's set, re-sent later with the same stamp, is not a
    new tick: its /joint_states is answered from the cache with the identical held command (the
    lockstep protocol); the next new stamp is answered and the FAULT clears."""
    feeder, cmds = controller["feeder"], controller["commands"]
    feeder.run()
    _wait_diag(controller, lambda v: v["state"] in ("IDLE", "DONE"))
    feeder.stop()
    _wait_diag(controller, lambda v: v["state"] == "FAULT", timeout=10.0)
    js_pub = feeder.pub["js"]
    t = feeder.clock.now().nanoseconds * 1e-9
    js = arrays_to_joint_state(t, feeder.q, np.zeros(12), np.zeros(12))
    js.header.stamp = sec_to_stamp(t)
    ns = stamp_ns(js.header.stamp)
    cmds.clear()
    until_answered(cmds, lambda attempt: (js_pub.publish(js), ns)[1])  # re-sent until answered
    held = [m for m in cmds.messages if stamp_ns(m.header.stamp) == ns]
    assert np.allclose(held[0].velocity, 0.0)
    n_held = len(held)
    assert feeder.publish_at(t) == ns  # the whole set, same stamp
    again = cmds.wait_for(n_held + 1, 10.0, lambda m: stamp_ns(m.header.stamp) == ns)
    key = lambda m: (tuple(m.position), tuple(m.velocity))  # noqa: E731
    assert all(key(m) == key(held[0]) for m in again)  # the cached held command, not a new tick
    time.sleep(0.05)
    until_answered(cmds, lambda attempt: feeder.publish())
    feeder.run()
    v = _wait_diag(controller, lambda v: v["state"] != "FAULT", timeout=10.0)
    assert v["state"] in ("IDLE", "DONE")


def test_start_service_begins_the_walk(controller, probe):
    """/heeltoe_controller/start with a plan and fresh sensors succeeds and the state is WALKING."""
    controller["feeder"].run()
    time.sleep(0.3)
    res = probe.call_trigger(C.SERVICE_START)
    assert res.success, res.message
    v = _wait_diag(controller, lambda v: v["state"] in ("WALKING", "DONE"))
    assert v["state"] in ("WALKING", "DONE")
    assert controller["proc"].alive()
