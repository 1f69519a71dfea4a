"""sim_node as a process on the ROS graph: contract topics, clock, lockstep determinism, command
refusal, clean SIGTERM.  The test process plays the controller (conftest's ``probe`` node)."""

from __future__ import annotations

import math
import signal
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from integration_support import wait_until  # noqa: E402
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from heeltoe_model.robot import load_robot, stand_pose
from heeltoe_msgs_py.base_node import qos_profile
from heeltoe_msgs_py.contract import (
    FRAME_BASE,
    FRAME_ODOM,
    JOINT_NAMES,
    NODE_SIM,
    SERVICE_RESET,
    TOPIC_CLOCK,
    TOPIC_DIAGNOSTICS,
    TOPIC_IMU,
    TOPIC_JOINT_COMMANDS,
    TOPIC_JOINT_STATES,
    TOPIC_L_ANKLE_FT,
    TOPIC_ODOM,
    TOPIC_PUSH,
    TOPIC_R_ANKLE_FT,
    TopicSpec,
)
from heeltoe_msgs_py.conversions import arrays_to_joint_state, sec_to_stamp, stamp_to_sec
from heeltoe_msgs_py.diagnostics import MESSAGE, diag_values  # noqa: E402
from heeltoe_walk.processes import NodeProcess, ProcessGroup, find_executable, ros_args

SIM_TOPICS: tuple[tuple[TopicSpec, Any], ...] = (
    (TOPIC_CLOCK, Clock),
    (TOPIC_ODOM, Odometry),
    (TOPIC_IMU, Imu),
    (TOPIC_L_ANKLE_FT, WrenchStamped),
    (TOPIC_R_ANKLE_FT, WrenchStamped),
    (TOPIC_JOINT_STATES, JointState),
    (TOPIC_DIAGNOSTICS, DiagnosticArray),
)
pytestmark = pytest.mark.timeout(120)
N_RECORD = 200  # lockstep ticks compared between two runs (1 s of sim time)


def sim_executable() -> str:
    """``sim_node``: next to the interpreter / on PATH, else the ament layout's lib/heeltoe_sim."""
    try:
        return find_executable("sim_node")
    except FileNotFoundError:
        return str(Path(sys.executable).parent.parent / "lib" / "heeltoe_sim" / "sim_node")


def start_sim(group: ProcessGroup, name: str, params: dict[str, Any] | None = None) -> NodeProcess:
    proc = NodeProcess(name, [sim_executable(), *ros_args(params or {})], dict(group.env), group.log_dir).start()
    group.procs.append(proc)
    return proc


def wait_sim_up(probe: Any) -> None:
    probe.wait_for_node(NODE_SIM, timeout=20.0)
    for spec, _ in SIM_TOPICS:
        probe.wait_for_publishers(spec.name, timeout=20.0)


@pytest.fixture(scope="module")
def sim(probe: Any, domain_id: int, tmp_path_factory: pytest.TempPathFactory) -> Iterator[NodeProcess]:
    """One free-running sim_node (no controller), shared by the read-only tests of this module."""
    group = ProcessGroup(tmp_path_factory.mktemp("sim_logs"), domain_id=domain_id)
    try:
        proc = start_sim(group, "sim_shared", {"lockstep_timeout": 0.3})
        wait_sim_up(probe)
        yield proc
    finally:
        group.stop_all(timeout=2.0)


def test_sim_topics_have_contract_types_and_qos(sim: NodeProcess, probe: Any) -> None:
    """Every sim topic is published by heeltoe_sim with the contract's type and QoS, and its two
    inputs are subscribed with theirs."""
    node = probe.node

    def check(spec: TopicSpec, get_infos: Any) -> None:
        # the endpoint's node name arrives after the endpoint itself: wait for it
        wait_until(lambda: any(i.node_name == NODE_SIM for i in get_infos(spec.name)), 10.0, f"{NODE_SIM} on {spec.name}")
        info = [i for i in get_infos(spec.name) if i.node_name == NODE_SIM][0]
        assert info.topic_type == spec.msg_type, spec.name
        rel = ReliabilityPolicy.RELIABLE if spec.qos.reliable else ReliabilityPolicy.BEST_EFFORT
        dur = DurabilityPolicy.TRANSIENT_LOCAL if spec.qos.transient_local else DurabilityPolicy.VOLATILE
        assert info.qos_profile.reliability == rel, spec.name
        assert info.qos_profile.durability == dur, spec.name

    for spec, _ in SIM_TOPICS:
        check(spec, node.get_publishers_info_by_topic)
    for spec in (TOPIC_JOINT_COMMANDS, TOPIC_PUSH):
        probe.wait_for_subscribers(spec.name)
        check(spec, node.get_subscriptions_info_by_topic)
    probe.wait_for_service(SERVICE_RESET)


def test_sim_messages_carry_contract_frames(sim: NodeProcess, probe: Any, robot: Any) -> None:
    """Wrenches are in l_ankle / r_ankle, the IMU in base_link, odom is odom -> base_link and
    /joint_states has the 12 joints with position, velocity and effort."""
    cols = {spec.name: probe.collect(spec, typ) for spec, typ in SIM_TOPICS}
    try:
        got = {name: col.wait_for(1, timeout=10.0)[0] for name, col in cols.items()}
    finally:
        for col in cols.values():
            probe.node.destroy_subscription(col.subscription)
    assert got[TOPIC_L_ANKLE_FT.name].header.frame_id == "l_ankle"
    assert got[TOPIC_R_ANKLE_FT.name].header.frame_id == "r_ankle"
    assert got[TOPIC_IMU.name].header.frame_id == FRAME_BASE
    odom = got[TOPIC_ODOM.name]
    assert (odom.header.frame_id, odom.child_frame_id) == (FRAME_ODOM, FRAME_BASE)
    js = got[TOPIC_JOINT_STATES.name]
    assert list(js.name) == list(JOINT_NAMES)
    assert len(js.position) == len(js.velocity) == len(js.effort) == 12
    # standing: the two sensors carry the weight, the IMU reads +g
    fz = got[TOPIC_L_ANKLE_FT.name].wrench.force.z + got[TOPIC_R_ANKLE_FT.name].wrench.force.z
    weight = robot.total_mass * 9.81
    assert abs(fz - weight) < 0.01 * weight
    assert abs(got[TOPIC_IMU.name].linear_acceleration.z - 9.81) < 0.05


def test_clock_advances(sim: NodeProcess, probe: Any) -> None:
    """/clock advances strictly, in control periods (5 ms at 200 Hz)."""
    col = probe.collect(TOPIC_CLOCK, Clock)
    try:
        msgs = col.wait_for(10, timeout=10.0)
    finally:
        probe.node.destroy_subscription(col.subscription)
    t = np.array([stamp_to_sec(m.clock) for m in msgs])
    assert np.all(np.diff(t) > 0.0)
    steps = np.diff(t) / 0.005
    assert np.allclose(steps, np.round(steps), atol=1e-6)


def test_push_topic_moves_the_trunk(sim: NodeProcess, probe: Any) -> None:
    """A 300 N push along +x on /heeltoe_sim/push (frame odom) moves the trunk forward."""
    odom = probe.collect(TOPIC_ODOM, Odometry)
    pub = probe.publisher(TOPIC_PUSH, WrenchStamped)
    try:
        wait_until(lambda: pub.get_subscription_count() >= 1, 10.0, "sim subscribed to the push topic")
        x0 = odom.wait_for(1, timeout=10.0)[-1].pose.pose.position.x
        push = WrenchStamped()
        push.header.frame_id = FRAME_ODOM
        push.wrench.force.x = 300.0
        pub.publish(push)
        odom.wait_for(1, timeout=10.0, predicate=lambda m: m.pose.pose.position.x > x0 + 5e-3)
    finally:
        probe.node.destroy_publisher(pub)
        probe.node.destroy_subscription(odom.subscription)


def test_push_stamped_ahead_starts_exactly_at_its_tick(sim: NodeProcess, probe: Any) -> None:
    """A push stamped 2 s of sim time ahead waits (``pushes_pending``) and starts at exactly the
    tick of its stamp: the trunk is at rest in the odometry stamped up to it and 300 N forward
    have accelerated it (dv = F T / M ~ 19 mm/s) in the one stamped a tick later.  A push stamped
    in the past (not zero) is applied at once and counted in ``late_pushes``."""
    odom = probe.collect(TOPIC_ODOM, Odometry)
    diag = probe.collect(TOPIC_DIAGNOSTICS, DiagnosticArray)
    pub = probe.publisher(TOPIC_PUSH, WrenchStamped)
    try:
        wait_until(lambda: pub.get_subscription_count() >= 1, 10.0, "sim subscribed to the push topic")
        assert probe.call_trigger(SERVICE_RESET).success  # at rest again after the earlier pushes
        odom.clear()
        before = diag.wait_for(1, timeout=10.0, predicate=lambda m: diag_values(m, NODE_SIM) is not None)[-1]
        late0 = int(diag_values(before, NODE_SIM)["late_pushes"])
        now = stamp_to_sec(odom.wait_for(1, timeout=10.0)[-1].header.stamp)
        t_push = round(now + 2.0, 3)  # on the 5 ms tick grid; 2 s: the 1 Hz diagnostics see it pending
        push = WrenchStamped()
        push.header.frame_id = FRAME_ODOM
        push.header.stamp = sec_to_stamp(t_push)
        push.wrench.force.x = 300.0
        pub.publish(push)
        ns_push = push.header.stamp.sec * 1_000_000_000 + push.header.stamp.nanosec
        diag.wait_for(1, timeout=10.0,
                      predicate=lambda m: (v := diag_values(m, NODE_SIM)) is not None and v["pushes_pending"] == "1")

        def stamp(m: Odometry) -> int:
            return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec

        odom.wait_for(1, timeout=10.0, predicate=lambda m: stamp(m) >= ns_push + 5_000_000)
        msgs = list(odom.messages)
        at = [m.twist.twist.linear.x for m in msgs if stamp(m) <= ns_push][-1]
        after = next(m.twist.twist.linear.x for m in msgs if stamp(m) >= ns_push + 5_000_000)
        print(f"push for t = {t_push:.3f} s: v_x {at * 1e3:.3f} mm/s at its tick, {after * 1e3:.3f} mm/s one tick later")
        assert abs(at) < 1e-4 and after > 0.010, (at, after)
        # a stamp in the past (1 ns): applied now, counted late
        push.header.stamp.sec, push.header.stamp.nanosec = 0, 1
        push.wrench.force.x = 1.0
        pub.publish(push)
        diag.wait_for(1, timeout=10.0,
                      predicate=lambda m: (v := diag_values(m, NODE_SIM)) is not None and int(v["late_pushes"]) == late0 + 1)
        assert probe.call_trigger(SERVICE_RESET).success  # standing for the tests after this one
    finally:
        probe.node.destroy_publisher(pub)
        probe.node.destroy_subscription(odom.subscription)
        probe.node.destroy_subscription(diag.subscription)


def test_inconsistent_rates_are_refused(sim: NodeProcess, probe: Any) -> None:
    """Setting physics_rate_hz = 1100 (not a multiple of control_rate_hz = 200) is refused with a
    reason naming the ratio, and the old value stays."""
    res = probe.set_parameters(NODE_SIM, {"physics_rate_hz": 1100.0})[0]
    assert not res.successful
    assert "physics_rate_hz / control_rate_hz" in res.reason
    assert probe.get_parameters(NODE_SIM, ["physics_rate_hz"])["physics_rate_hz"] == 1000.0


def test_malformed_commands_are_refused_and_counted(sim: NodeProcess, probe: Any) -> None:
    """A command with a NaN, one with an unknown joint name and one with too few positions are
    each refused and counted in /diagnostics (refused_commands = 3)."""
    diag = probe.collect(TOPIC_DIAGNOSTICS, DiagnosticArray)
    pub = probe.publisher(TOPIC_JOINT_COMMANDS, JointState)
    try:
        wait_until(lambda: pub.get_subscription_count() >= 1, 10.0, "sim subscribed to /joint_commands")
        q = list(stand_pose(load_robot(), 0.55))
        nan = arrays_to_joint_state(0.0, [math.nan] + q[1:], [0.0] * 12)
        unknown = arrays_to_joint_state(0.0, q, [0.0] * 12, names=["l_hip_yawn"] + list(JOINT_NAMES[1:]))
        short = arrays_to_joint_state(0.0, q, [0.0] * 12)
        short.position = q[:11]
        for msg in (nan, unknown, short):
            pub.publish(msg)
        msgs = diag.wait_for(
            1, timeout=10.0,
            predicate=lambda m: (v := diag_values(m, NODE_SIM)) is not None and v["refused_commands"] == "3",
        )
        print("last refusal:", diag_values(msgs[0], NODE_SIM)["last_refusal"])
    finally:
        probe.node.destroy_publisher(pub)
        probe.node.destroy_subscription(diag.subscription)


def test_silent_then_gone_controller_is_held_and_reported(sim: NodeProcess, probe: Any) -> None:
    """A controller that publishes nothing while listening to /joint_states makes the lockstep
    sim time out (lockstep_timeout), hold its last command and report 'controller silent';
    once its publisher is gone the sim reports 'controller gone'."""
    diag = probe.collect(TOPIC_DIAGNOSTICS, DiagnosticArray)
    states = probe.collect(TOPIC_JOINT_STATES, JointState)
    pub = probe.publisher(TOPIC_JOINT_COMMANDS, JointState)
    try:
        wait_until(lambda: pub.get_subscription_count() >= 1, 10.0, "sim subscribed to /joint_commands")
        silent = diag.wait_for(
            1, timeout=10.0,
            predicate=lambda m: (v := diag_values(m, NODE_SIM)) is not None
            and v[MESSAGE].startswith("controller silent") and int(v["lockstep_timeouts"]) >= 1,
        )
        assert diag_values(silent[0], NODE_SIM)["holding"] == "True"
        probe.node.destroy_publisher(pub)
        pub = None
        diag.wait_for(
            1, timeout=10.0,
            predicate=lambda m: (v := diag_values(m, NODE_SIM)) is not None and v[MESSAGE].startswith("controller gone"),
        )
    finally:
        if pub is not None:
            probe.node.destroy_publisher(pub)
        probe.node.destroy_subscription(states.subscription)
        probe.node.destroy_subscription(diag.subscription)


def test_sigterm_stops_sim_with_exit_code_0(sim: NodeProcess) -> None:
    """SIGTERM stops sim_node within 2 s with exit code 0 (runs last: it ends the shared sim)."""
    assert sim.alive()
    sim.signal(signal.SIGTERM)
    assert sim.wait(2.0) == 0


# ---- lockstep determinism -----------------------------------------------------------------
class FakeController:
    """Answers every /joint_states tick with a deterministic command stamped like the tick:
    the stand pose of a squat h(t) = 0.55 - 0.015 (1 - cos 2πt) [m], velocities by central
    differences.  Records the /joint_states stream from the first t = 0 after ``arm()`` (one sample
per tick: a re-sent tick must be identical, and is answered again like the first)."""

    def __init__(self, probe: Any) -> None:
        self.robot = load_robot()
        self.node = probe.node
        self.pub = probe.publisher(TOPIC_JOINT_COMMANDS, JointState)
        self.sub = self.node.create_subscription(
            JointState, TOPIC_JOINT_STATES.name, self._on_state, qos_profile(TOPIC_JOINT_STATES)
        )
        self.armed = False
        self.recording = False
        self.stream: list[tuple[int, tuple[float, ...], tuple[float, ...], tuple[float, ...]]] = []

    def command(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        h = lambda s: 0.55 - 0.015 * (1.0 - math.cos(2.0 * math.pi * s))  # noqa: E731
        q = stand_pose(self.robot, h(t))
        eps = 1e-4
        dq = (stand_pose(self.robot, h(t + eps)) - stand_pose(self.robot, h(t - eps))) / (2.0 * eps)
        return q, dq

    def _on_state(self, msg: JointState) -> None:
        ns = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        if self.armed and not self.recording and ns == 0:
            self.recording = True
        sample = (ns, tuple(msg.position), tuple(msg.velocity), tuple(msg.effort))
        if self.recording and self.stream and self.stream[-1][0] == ns:
            # a lockstep re-send of the tick (our answer was late): the identical observation
            assert self.stream[-1] == sample, f"a re-sent observation differs (t = {ns * 1e-9:.3f} s)"
        elif self.recording and len(self.stream) < N_RECORD:
            self.stream.append(sample)
        q, dq = self.command(stamp_to_sec(msg.header.stamp))
        out = arrays_to_joint_state(0.0, q, dq)
        out.header.stamp = msg.header.stamp
        self.pub.publish(out)

    def close(self) -> None:
        self.node.destroy_subscription(self.sub)
        self.node.destroy_publisher(self.pub)


def _lockstep_run(probe: Any, domain_id: int, log_dir: Path, name: str) -> list[Any]:
    group = ProcessGroup(log_dir, domain_id=domain_id)
    diag = probe.collect(TOPIC_DIAGNOSTICS, DiagnosticArray)
    ctrl: FakeController | None = None
    try:
        start_sim(group, name, {"lockstep": True, "lockstep_timeout": 5.0})
        wait_sim_up(probe)
        ctrl = FakeController(probe)
        wait_until(lambda: ctrl.pub.get_subscription_count() >= 1, 10.0, "sim subscribed to /joint_commands")
        diag.wait_for(
            1, timeout=10.0,
            predicate=lambda m: (v := diag_values(m, NODE_SIM)) is not None and v["controller"] == "present",
        )
        ctrl.armed = True
        res = probe.call_trigger(SERVICE_RESET)
        assert res.success, res.message
        wait_until(lambda: len(ctrl.stream) >= N_RECORD, 30.0, f"{N_RECORD} lockstep ticks")
        last = [diag_values(m, NODE_SIM) for m in diag.messages if diag_values(m, NODE_SIM) is not None][-1]
        assert last["lockstep_timeouts"] == "0", last
        return list(ctrl.stream)
    finally:
        group.stop_all(timeout=2.0)
        if ctrl is not None:
            ctrl.close()
        probe.node.destroy_subscription(diag.subscription)


def test_lockstep_runs_are_bit_identical(probe: Any, domain_id: int, tmp_path: Path) -> None:
    """Two lockstep runs of sim_node answered by the same deterministic controller publish
    bit-identical /joint_states streams (stamps, positions, velocities, efforts)."""
    a = _lockstep_run(probe, domain_id, tmp_path / "a", "sim_det_a")
    b = _lockstep_run(probe, domain_id, tmp_path / "b", "sim_det_b")
    assert len(a) == len(b) == N_RECORD
    assert [s[0] for s in a] == [k * 5_000_000 for k in range(N_RECORD)]  # every tick, in order
    assert a == b
    positions = np.array([s[1] for s in a])
    moved = np.abs(positions - positions[0]).max()
    assert moved > 0.01  # the squat moved the joints: the stream is not trivially constant
