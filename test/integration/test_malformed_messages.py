"""Malformed messages on the topics of real node processes: nothing crashes, every dropped
message is counted in ``/diagnostics``, and none reaches a joint command or the physics.

* sim (``lockstep:=false``, real time x1, no controller): hypothesis-drawn malformed
  ``/joint_commands`` (length mismatches, NaN/inf, unknown / missing / duplicated joints, no
  joints; stamped now, 0 or in the past) built from a pose 0.1 rad away from the stand pose on
  every joint, so a command that got through would show in ``/joint_states``; each is counted
  in ``refused_commands`` and ``/joint_states`` stays at the stand pose.  Malformed pushes
  change nothing either.
* controller (``use_sim_time`` true, the test publishes ``/clock`` and plays the sim: at tick
  t_k the clock, then odom, imu, the two wrenches and ``/joint_states`` stamped t_k): each
  hypothesis example replaces one message of tick t_k by a malformed one (NaN/inf, wrong
  ``frame_id``, joint-name and length defects) and sends a valid tick t_k+1 after it; every
  malformed one is counted under ``dropped <topic>``, a valid but unloaded wrench (F_z <= 0) is
  simply used, and every ``/joint_commands`` is finite and equal to the hold pose (the plan's
  first sample).  Malformed plans (empty, non-monotonic times, wrong joint names, NaN, empty
  or non-monotonic Paths) are dropped and counted and the plan taken before stays.
* the last class probes what the contract implies but the nodes were found not to do (plan
  consistency, joint limits, stale and future stamps, degenerate quaternions); each such
  property goes through :func:`expect_or_known`: it xfails with the defect while the defect
  persists and fails once it is fixed, so that the marker is removed.

Every node process is started once per class and stopped in the class fixture's finalizer; the
controller's latched plan inputs are remapped (``-r``) to topics of its class only, and every
publisher and subscription the test creates is destroyed with the class, so that nothing
latched or published here reaches another test module's nodes (nor theirs these).
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rclpy")

from geometry_msgs.msg import WrenchStamped  # noqa: E402
from hypothesis import HealthCheck, example, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from integration_support import (  # noqa: E402
    FZ_STAND,
    SENSOR_KEYS,
    Diag,
    FakeSim,
    expect_or_known,
    matched,
    plan_specs,
    sensor_specs,
    wait_until,
)
from nav_msgs.msg import Odometry  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from heeltoe_model.robot import stand_pose  # noqa: E402
from heeltoe_msgs_py import contract as C  # noqa: E402
from heeltoe_msgs_py.conversions import (  # noqa: E402
    arrays_to_imu,
    arrays_to_joint_state,
    arrays_to_odometry,
    arrays_to_wrench,
    sec_to_stamp,
)
from heeltoe_msgs_py.diagnostics import MESSAGE  # noqa: E402
from heeltoe_msgs_py.lockstep import (
    stamp_ns,  # noqa: E402
)
from heeltoe_msgs_py.plan_messages import arrays_to_joint_trajectory, arrays_to_path  # noqa: E402
from heeltoe_walk.processes import NodeProcess, ProcessGroup  # noqa: E402

pytestmark = pytest.mark.timeout(240)

UP_TIMEOUT = 30.0  # [s] wall: start-up and discovery
DIAG_TIMEOUT = 5.0  # [s] wall: the controller's /diagnostics comes at 1 Hz
TOL_Q = 1e-3  # [rad] /joint_states of a sim holding the stand pose stays this close to it
OFFSET = 0.1  # [rad] the malformed commands' pose is the stand pose + OFFSET on every joint
STAND_H = 0.55  # [m]
RATE = 100.0  # [Hz] controller rate_hz in these tests
DT = 1.0 / RATE
NONFINITE = (math.nan, math.inf, -math.inf)
FUZZ = dict(
    deadline=None, derandomize=True, database=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)

SIM_STALE_ISSUE = (
    "sim (lockstep:=false): a well-formed /joint_commands is applied whatever its stamp, so a "
    "command stamped 0 or older than the last applied one overrides the newer command"
)
CTRL_REFUSED_PLAN_COUNT_ISSUE = (
    "controller: a plan refused because its topics disagree ('plan refused: ...' in plan_status) "
    "is counted under no /diagnostics key (only MessageErrors count as 'dropped <topic>')"
)
CTRL_VELOCITY_LENGTH_ISSUE = (
    "controller: a JointTrajectory point whose velocities have the wrong length is not dropped: "
    "the velocities of every point are discarded silently and the plan is taken"
)
CTRL_JOINT_LIMIT_ISSUE = (
    "controller: a plan outside the joint limits (10 rad on every joint) is taken and its first "
    "sample is published on /joint_commands as the hold pose"
)
CTRL_STALE_STAMP_ISSUE = (
    "controller: ONE well-formed sensor message stamped 0 (older than the last answered tick by "
    "more than half a period) is taken for a sim reset: the walk is aborted (WALKING -> IDLE, "
    "time_resets + 1) and the freshness table is cleared"
)
CTRL_FUTURE_FLOOD_ISSUE = (
    "controller: 50 well-formed /imu/data stamped in the future fill the pending-set table "
    "(MAX_PENDING_STAMPS = 50 keeps the newest stamps), so every real observation set is "
    "evicted on arrival and no tick is answered any more, with no FAULT in /diagnostics"
)
CTRL_IMU_QUAT_ISSUE = "controller: an /imu/data with a zero-norm orientation quaternion is not dropped nor counted"
CTRL_ODOM_QUAT_ISSUE = (
    "controller: an /heeltoe_sim/odom with a zero-norm orientation quaternion is not dropped: "
    "rotation_matrix_from_quat raises MessageError inside the tick and the process exits (code 1)"
)



# Fixed (these tests now assert the behaviour outright): velocity-length check in
# plan_messages.joint_trajectory_to_arrays, joint-limit check in ReferenceTrajectory, only a
# /joint_states message starts a new episode, far-future stamps are dropped, unit-quaternion
# check in conversions.imu_to_arrays / odometry_to_arrays.
CTRL_VELOCITY_LENGTH_ISSUE = CTRL_JOINT_LIMIT_ISSUE = CTRL_STALE_STAMP_ISSUE = None  # type: ignore[assignment]
CTRL_FUTURE_FLOOD_ISSUE = CTRL_IMU_QUAT_ISSUE = CTRL_ODOM_QUAT_ISSUE = None  # type: ignore[assignment]
# fixed: the sim drops (and counts as stale) a command older than the newest of the episode; the
# controller counts unusable plans as plans_rejected
SIM_STALE_ISSUE = CTRL_REFUSED_PLAN_COUNT_ISSUE = None  # type: ignore[assignment]

# ---- helpers ---------------------------------------------------------------------------------
# ---- malformed JointState (sim commands and controller /joint_states) --------------------------
JS_DEFECTS = (
    "positions_short", "positions_long", "velocities_length", "efforts_length", "nonfinite",
    "unknown_name", "missing_joint", "duplicated_joint", "no_joints",
)
_joint = st.integers(0, len(C.JOINT_NAMES) - 1)
_bad_name = st.one_of(
    st.sampled_from(["", "l_hip_yawn", "L_HIP_YAW", "knee", "l_sole", "r_knee ", "l_hip_yaw\x00"]),
    st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=14),
).filter(lambda s: s not in C.JOINT_NAMES)


@st.composite
def joint_state_defects(draw: Any) -> dict[str, Any]:
    """A description of one malformed JointState (applied by :func:`malformed_joint_state`)."""
    d: dict[str, Any] = {"defect": draw(st.sampled_from(JS_DEFECTS))}
    kind = d["defect"]
    if kind == "positions_short":
        d["drop"] = draw(st.integers(1, 12))
    elif kind == "positions_long":
        d["extra"] = draw(st.integers(1, 6))
    elif kind in ("velocities_length", "efforts_length"):
        d["length"] = draw(st.integers(1, 30).filter(lambda n: n != 12))
    elif kind == "nonfinite":
        d.update(field=draw(st.sampled_from(["position", "velocity", "effort"])), index=draw(_joint),
                 value=draw(st.sampled_from(NONFINITE)))
    elif kind == "unknown_name":
        d.update(index=draw(_joint), name=draw(_bad_name))
    elif kind == "missing_joint":
        d["index"] = draw(_joint)
    elif kind == "duplicated_joint":
        i, j = draw(st.lists(_joint, min_size=2, max_size=2, unique=True))
        d.update(index=i, copy_of=j)
    return d


def malformed_joint_state(d: dict[str, Any], t: float, q: np.ndarray, with_effort: bool) -> JointState:
    """The JointState at time ``t`` [s] with pose ``q`` and the defect ``d``."""
    n = len(C.JOINT_NAMES)
    names = list(C.JOINT_NAMES)
    pos, vel = [float(v) for v in q], [0.0] * n
    eff = [0.0] * n if with_effort else []
    kind = d["defect"]
    if kind == "positions_short":
        pos = pos[: n - d["drop"]]
    elif kind == "positions_long":
        pos = pos + [0.0] * d["extra"]
    elif kind == "velocities_length":
        vel = [0.0] * d["length"]
    elif kind == "efforts_length":
        eff = [0.0] * d["length"]
    elif kind == "nonfinite":
        arr = {"position": pos, "velocity": vel, "effort": eff}[d["field"]]
        if not arr:  # an empty effort array is valid: give it the right length first
            arr.extend([0.0] * n)
        arr[d["index"]] = d["value"]
    elif kind == "unknown_name":
        names[d["index"]] = d["name"]
    elif kind == "missing_joint":
        i = d["index"]
        del names[i], pos[i], vel[i]
        if eff:
            del eff[i]
    elif kind == "duplicated_joint":
        names[d["index"]] = names[d["copy_of"]]
    elif kind == "no_joints":
        names, pos, vel, eff = [], [], [], []
    msg = JointState()
    msg.header.stamp = sec_to_stamp(t)
    msg.name, msg.position, msg.velocity, msg.effort = names, pos, vel, eff
    return msg


# =============================================================================================
# sim: /joint_commands and /heeltoe_sim/push
# =============================================================================================
@dataclass
class SimRig:
    proc: NodeProcess
    joint_states: Any
    clock: Any
    odom: Any
    diag: Diag
    commands: Any  # publisher
    pushes: Any  # publisher
    stand: np.ndarray

    def close(self, probe: Any) -> None:
        """Destroy the test's publishers and subscriptions: nothing of it outlives the class
        (a /joint_commands publisher left behind would make later lockstep sims wait for it)."""
        for col in (self.joint_states, self.clock, self.odom, self.diag.col):
            probe.node.destroy_subscription(col.subscription)
        for pub in (self.commands, self.pushes):
            probe.node.destroy_publisher(pub)

    def sim_time(self) -> float:
        m = self.clock.wait_for(1, UP_TIMEOUT)[-1]
        return stamp_ns(m.clock) * 1e-9

    def assert_alive(self, probe: Any) -> None:
        assert self.proc.alive(), f"sim_node died:\n{self.proc.tail(40)}"
        assert probe.get_parameters(C.NODE_SIM, ["lockstep"])["lockstep"] is False

    def max_deviation(self, n: int = 20) -> float:
        """Max |q - stand| [rad] over the /joint_states since the last clear, after ``n`` more arrived."""
        have = len(self.joint_states.messages)
        self.joint_states.wait_for(have + n, UP_TIMEOUT)
        q = np.array([m.position for m in list(self.joint_states.messages)])
        return float(np.max(np.abs(q - self.stand)))


@pytest.fixture(scope="class")
def sim(request: pytest.FixtureRequest, probe: Any, domain_id: int, tmp_path_factory: pytest.TempPathFactory,
        robot: Any) -> Iterator[SimRig]:
    """A free-running sim_node (lockstep:=false, real time x1) with nothing but the test on the graph."""
    group = ProcessGroup(tmp_path_factory.mktemp("malformed_sim"), domain_id=domain_id)
    request.addfinalizer(lambda: group.stop_all(timeout=2.0))
    proc = group.start("sim_node", params={"lockstep": False, "real_time_factor": 1.0})
    probe.wait_for_node(C.NODE_SIM, timeout=UP_TIMEOUT)
    for spec in (C.TOPIC_CLOCK, C.TOPIC_JOINT_STATES, C.TOPIC_ODOM, C.TOPIC_DIAGNOSTICS):
        probe.wait_for_publishers(spec.name, timeout=UP_TIMEOUT)
    rig = SimRig(
        proc=proc,
        joint_states=probe.collect(C.TOPIC_JOINT_STATES, JointState),
        clock=probe.collect(C.TOPIC_CLOCK, Clock),
        odom=probe.collect(C.TOPIC_ODOM, Odometry),
        diag=Diag(probe, C.NODE_SIM),
        commands=matched(probe.publisher(C.TOPIC_JOINT_COMMANDS, JointState), C.TOPIC_JOINT_COMMANDS.name),
        pushes=matched(probe.publisher(C.TOPIC_PUSH, WrenchStamped), C.TOPIC_PUSH.name),
        stand=stand_pose(robot, STAND_H),
    )
    request.addfinalizer(lambda: rig.close(probe))
    rig.joint_states.wait_for(20, UP_TIMEOUT)
    assert np.allclose(rig.joint_states.last.position, rig.stand, atol=TOL_Q), "the sim does not start at the stand pose"
    yield rig
    if not proc.alive():
        print(f"----- sim_node (exit {proc.returncode()}) -----\n{proc.tail(40)}")


class TestSimJointCommands:
    def test_malformed_joint_commands_are_refused_counted_and_never_applied(self, sim: SimRig, probe: Any) -> None:
        """Every malformed /joint_commands is counted once in refused_commands and never moves a
        joint: /joint_states stays at the stand pose; the sim stays alive and answering."""
        base = int(sim.diag.wait(lambda v: "refused_commands" in v, fresh=True)["refused_commands"])
        sent = [0]
        offset_pose = sim.stand + OFFSET
        sim.joint_states.clear()

        @settings(max_examples=50, **FUZZ)
        @given(defect=joint_state_defects(), when=st.sampled_from(["now", "zero", "past"]))
        @example(defect={"defect": "positions_short", "drop": 1}, when="now")
        @example(defect={"defect": "velocities_length", "length": 11}, when="now")
        @example(defect={"defect": "nonfinite", "field": "position", "index": 3, "value": math.nan}, when="now")
        @example(defect={"defect": "nonfinite", "field": "velocity", "index": 0, "value": math.inf}, when="now")
        @example(defect={"defect": "unknown_name", "index": 0, "name": "l_hip_yawn"}, when="now")
        @example(defect={"defect": "missing_joint", "index": 11}, when="now")
        @example(defect={"defect": "duplicated_joint", "index": 6, "copy_of": 0}, when="now")
        @example(defect={"defect": "no_joints"}, when="zero")
        @example(defect={"defect": "nonfinite", "field": "position", "index": 5, "value": -math.inf}, when="past")
        def run(defect: dict[str, Any], when: str) -> None:
            now = sim.sim_time()
            t = {"now": now, "zero": 0.0, "past": max(0.0, now - 1.0)}[when]
            sim.commands.publish(malformed_joint_state(defect, t, offset_pose, with_effort=False))
            sent[0] += 1
            want = base + sent[0]
            v = sim.diag.wait(lambda v: int(v["refused_commands"]) >= want, fresh=False)
            assert int(v["refused_commands"]) == want, f"refused_commands {v['refused_commands']}, {want} sent"
            assert v["last_refusal"], "a refusal without a reason"
            assert sim.proc.alive(), sim.proc.tail(40)

        run()
        dev = sim.max_deviation()
        assert dev < TOL_Q, f"a malformed command moved the joints by {dev:.4f} rad"
        sim.assert_alive(probe)

    def test_malformed_pushes_change_nothing(self, sim: SimRig, probe: Any) -> None:
        """Pushes with NaN/inf components or a frame other than odom/base_link/empty are not
        applied (the pushes counter and the trunk position stay), the sim stays alive; and
        every refused push is counted in /diagnostics."""
        before = sim.diag.wait(lambda v: "pushes" in v, fresh=True)
        sim.odom.clear()
        sent = [0]

        @settings(max_examples=12, **FUZZ)
        @given(
            defect=st.sampled_from(["nonfinite", "frame"]),
            component=st.integers(0, 5),
            value=st.sampled_from(NONFINITE),
            frame=st.sampled_from(["l_ankle", "world", "map", "base_footprint", "/odom"]),
        )
        def run(defect: str, component: int, value: float, frame: str) -> None:
            w = [400.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # 400 N forward: a push that got through shows
            if defect == "nonfinite":
                w[component] = value
            msg = arrays_to_wrench(sim.sim_time(), w[:3], w[3:], C.FRAME_ODOM if defect == "nonfinite" else frame)
            sim.pushes.publish(msg)
            sent[0] += 1
            sim.clock.wait_for(len(sim.clock.messages) + 2, UP_TIMEOUT)  # two ticks: the push was handled

        run()
        after = sim.diag.wait(lambda v: "pushes" in v, fresh=True)  # the next 1 Hz status: every push handled
        sim.odom.wait_for(len(sim.odom.messages) + 20, UP_TIMEOUT)
        p = np.array([[m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z]
                      for m in list(sim.odom.messages)])
        assert after["pushes"] == before["pushes"], f"malformed pushes were applied: {before['pushes']} -> {after['pushes']}"
        drift = float(np.max(np.abs(p - p[0])))
        assert drift < 1e-3, f"the trunk moved by {drift:.4f} m"
        sim.assert_alive(probe)
        counters = {k: v for k, v in after.items() if "push" in k and k != "pushes"}
        counted = any(v.isdigit() and int(v) - int(before.get(k, "0")) == sent[0] for k, v in counters.items())
        expect_or_known(counted, None, f"{sent[0]} refused pushes; push keys {counters or 'none'}")  # refused_pushes

    @pytest.mark.parametrize("when", ["zero", "backward"])
    def test_a_stale_stamped_command_is_not_applied(self, sim: SimRig, probe: Any, when: str) -> None:
        """A well-formed command (the stand pose + 0.1 rad) stamped 0, or older than the
        stand-pose command applied just before it, is not applied: /joint_states stays at the
        stand pose."""
        try:
            wait_until(lambda: sim.sim_time() > 1.5, UP_TIMEOUT, "sim time > 1.5 s")
            now = sim.sim_time()
            sim.commands.publish(arrays_to_joint_state(now, sim.stand, np.zeros(12)))  # current: hold
            sim.joint_states.wait_for(len(sim.joint_states.messages) + 10, UP_TIMEOUT)
            t = 0.0 if when == "zero" else now - 1.0
            sim.joint_states.clear()
            sim.commands.publish(arrays_to_joint_state(t, sim.stand + OFFSET, np.zeros(12)))
            dev = sim.max_deviation(n=60)
            sim.assert_alive(probe)
            expect_or_known(dev < TOL_Q, SIM_STALE_ISSUE,
                            f"the command stamped {t:.3f} s (sim time {now:.3f} s) moved the joints by {dev:.3f} rad")
        finally:  # back to the stand pose for whatever runs next
            res = probe.call_trigger(C.SERVICE_RESET, timeout=20.0)
            assert res.success, res.message
            sim.joint_states.clear()
            sim.joint_states.wait_for(5, UP_TIMEOUT, lambda m: stamp_ns(m.header.stamp) < 500_000_000)
            sim.joint_states.clear()
            assert sim.max_deviation(n=5) < TOL_Q


# =============================================================================================
# controller: sensor and plan inputs (the test plays the sim and publishes /clock)
# =============================================================================================
SENSOR_SPECS = sensor_specs()
PLAN_SPECS = plan_specs()
DROP_KEYS = tuple(f"dropped {spec.name}" for spec, _ in (*SENSOR_SPECS.values(), *PLAN_SPECS.values()))
PLAN_N = 151  # samples of the standing plan (3 s at 20 ms)


def standing_plan(q: np.ndarray, n: int = PLAN_N) -> dict[str, Any]:
    """A 3 s plan standing still in pose ``q`` on the three planner topics."""
    t = np.arange(n) * 0.02
    qq = np.tile(q, (n, 1))
    return {
        "traj": arrays_to_joint_trajectory(t, qq, np.zeros_like(qq)),
        "zmp": arrays_to_path(t, np.zeros((n, 2))),
        "com": arrays_to_path(t, np.tile([0.0, 0.0, STAND_H], (n, 1)), np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))),
    }


class ControllerRig(FakeSim):
    """One controller_node process and the test as its sim (:class:`integration_support.FakeSim`:
    the clock and the five observations of a robot standing in the stand pose, ticks DT apart
    from t = 100 s; the plan on this class' private topics)."""

    def __init__(self, proc: NodeProcess, probe: Any, robot: Any, plan_topics: dict[str, str]) -> None:
        super().__init__(probe, stand_pose(robot, STAND_H), plan_topics, t0=100.0, dt=DT, height=STAND_H)
        self.proc = proc
        self.hold: np.ndarray | None = None

    def valid(self, key: str, t: float) -> Any:
        """The valid observation ``key`` at ``t``."""
        return self.message(key, t)

    def answered(self, ns: int, timeout: float) -> bool:
        """Whether tick ``ns`` is answered within ``timeout`` (False at once if the process died)."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                self.answer(ns, min(0.05, max(0.0, deadline - time.monotonic())), resend=False)
                return True
            except TimeoutError:
                if not self.proc.alive() or time.monotonic() >= deadline:
                    return False

    def jump(self, seconds: float) -> None:
        """Move the stand-in's clock forward."""
        self.k += int(round(seconds / DT))

    def dropped(self, v: dict[str, str]) -> Counter[str]:
        return Counter({k: int(v.get(k, "0")) for k in DROP_KEYS})

    def assert_alive(self) -> None:
        assert self.proc.alive(), f"controller_node died (exit {self.proc.returncode()}):\n{self.proc.tail(40)}"
        assert self.probe.get_parameters(C.NODE_CONTROLLER, ["rate_hz"])["rate_hz"] == RATE

    def assert_commands_hold(self, msgs: Sequence[JointState]) -> None:
        assert self.hold is not None
        assert msgs, "no /joint_commands at all"
        for m in msgs:
            pos, vel = np.asarray(m.position), np.asarray(m.velocity)
            assert np.all(np.isfinite(pos)) and np.all(np.isfinite(vel)), f"non-finite command {m}"
            assert list(m.name) == list(C.JOINT_NAMES)
            err = float(np.max(np.abs(pos - self.hold)))
            assert err < 1e-9, f"a command left the hold pose by {err:.3g} rad (stamp {stamp_ns(m.header.stamp)})"


def _controller_rig(request: pytest.FixtureRequest, probe: Any, domain_id: int, tmp: Any, robot: Any) -> ControllerRig:
    # The latched plan topics are remapped to names of this class only: a plan latched by
    # another test module's publisher cannot reach this controller, nor ours another one.
    private = f"/heeltoe_test_{tmp.name}"
    plan_topics = {key: f"{private}/{spec.name.rsplit('/', 1)[-1]}" for key, (spec, _) in PLAN_SPECS.items()}
    remaps = [a for key, (spec, _) in PLAN_SPECS.items() for a in ("-r", f"{spec.name}:={plan_topics[key]}")]
    group = ProcessGroup(tmp, domain_id=domain_id)
    proc = group.start("controller_node", params={"rate_hz": RATE}, extra_args=remaps)

    def stop() -> None:
        group.stop_all(timeout=2.0)
        if proc.returncode() not in (0, None):
            print(f"----- controller_node (exit {proc.returncode()}) -----\n{proc.tail(40)}")

    request.addfinalizer(stop)
    probe.wait_for_node(C.NODE_CONTROLLER, timeout=UP_TIMEOUT)
    probe.wait_for_publishers(C.TOPIC_JOINT_COMMANDS.name, timeout=UP_TIMEOUT)
    probe.wait_for_subscribers(C.TOPIC_CLOCK.name, timeout=UP_TIMEOUT)
    for topic in plan_topics.values():
        probe.wait_for_subscribers(topic, timeout=UP_TIMEOUT)
    rig = ControllerRig(proc, probe, robot, plan_topics)
    request.addfinalizer(rig.close)
    rig.publish_plan(standing_plan(rig.q))
    v = rig.step_until(lambda v: v.get("plans_taken") == "1")
    assert v["plan_samples"] == str(PLAN_N) and v["state"] == "IDLE", v
    rig.hold = np.asarray(rig.step().position)
    assert np.allclose(rig.hold, rig.q, atol=1e-9), "the IDLE command is not the plan's first sample"
    return rig


@pytest.fixture(scope="class")
def controller(request: pytest.FixtureRequest, probe: Any, domain_id: int, tmp_path_factory: pytest.TempPathFactory,
               robot: Any) -> ControllerRig:
    """controller_node (use_sim_time, 100 Hz) IDLE with a 3 s standing plan taken."""
    return _controller_rig(request, probe, domain_id, tmp_path_factory.mktemp("malformed_controller"), robot)


# ---- malformed sensor messages -------------------------------------------------------------------
_xyz = st.integers(0, 2)


@st.composite
def sensor_defects(draw: Any) -> dict[str, Any]:
    """One malformed (or, for ``unloaded``, odd but valid) observation message."""
    key = draw(st.sampled_from(SENSOR_KEYS))
    d: dict[str, Any] = {"key": key}
    if key == "js":
        d["js"] = draw(joint_state_defects())
    elif key in ("wl", "wr"):
        d["defect"] = draw(st.sampled_from(["nonfinite", "frame", "unloaded"]))
        if d["defect"] == "nonfinite":
            d.update(part=draw(st.sampled_from(["force", "torque"])), axis=draw(_xyz), value=draw(st.sampled_from(NONFINITE)))
        elif d["defect"] == "frame":
            other = "r_ankle" if key == "wl" else "l_ankle"
            d["frame"] = draw(st.sampled_from(["", other, "odom", "base_link", "l_sole", "r_ankle_ft", "L_ANKLE"]))
        else:  # F_z <= 0: a foot in the air -- physically valid, must be used, not dropped
            d["fz"] = draw(st.floats(-500.0, 0.0))
    elif key == "imu":
        d.update(part=draw(st.sampled_from(["orientation", "angular_velocity", "linear_acceleration"])),
                 index=draw(st.integers(0, 3)), value=draw(st.sampled_from(NONFINITE)))
    else:
        d.update(part=draw(st.sampled_from(["position", "orientation", "linear", "angular"])),
                 index=draw(st.integers(0, 3)), value=draw(st.sampled_from(NONFINITE)))
    return d


def counted(d: dict[str, Any]) -> bool:
    return d.get("defect") != "unloaded"


def malformed_sensor(d: dict[str, Any], t: float, rig: ControllerRig) -> Any:
    key = d["key"]
    if key == "js":
        return malformed_joint_state(d["js"], t, rig.q, with_effort=True)
    if key in ("wl", "wr"):
        frame = "l_ankle" if key == "wl" else "r_ankle"
        f, tq = [0.0, 0.0, FZ_STAND], [0.0, 0.0, 0.0]
        if d["defect"] == "nonfinite":
            (f if d["part"] == "force" else tq)[d["axis"]] = d["value"]
        elif d["defect"] == "frame":
            frame = d["frame"]
        else:
            f[2] = d["fz"]
        return arrays_to_wrench(t, f, tq, frame)
    if key == "imu":
        q, w, a = [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 9.81]
        arr = {"orientation": q, "angular_velocity": w, "linear_acceleration": a}[d["part"]]
        arr[d["index"] % len(arr)] = d["value"]
        return arrays_to_imu(t, q, w, a)
    p, q, v, w = [0.0, 0.0, STAND_H], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
    arr = {"position": p, "orientation": q, "linear": v, "angular": w}[d["part"]]
    arr[d["index"] % len(arr)] = d["value"]
    return arrays_to_odometry(t, p, q, v, w)


# ---- malformed plans ------------------------------------------------------------------------------
@st.composite
def plan_defects(draw: Any) -> dict[str, Any]:
    """One malformed message of a plan triple (the other two valid)."""
    key = draw(st.sampled_from(["traj", "zmp", "com"]))
    i = draw(st.integers(1, PLAN_N - 1))
    d: dict[str, Any] = {"key": key, "i": i}
    if key == "traj":
        d["defect"] = draw(st.sampled_from(
            ["empty", "non_monotonic", "unknown_name", "missing_joint", "duplicated_joint", "nonfinite", "positions_length"]))
        d.update(j=draw(st.integers(0, i - 1)), joint=draw(_joint), name=draw(_bad_name),
                 value=draw(st.sampled_from(NONFINITE)), field=draw(st.sampled_from(["positions", "velocities"])),
                 copy_of=draw(_joint))
    else:
        d["defect"] = draw(st.sampled_from(["empty", "non_monotonic", "nonfinite"]))
        d.update(j=draw(st.integers(0, i - 1)), value=draw(st.sampled_from(NONFINITE)),
                 part=draw(st.sampled_from(["position", "orientation"])), axis=draw(st.integers(0, 2)))
    return d


def plan_example(key: str, defect: str) -> dict[str, Any]:
    """A fixed plan defect (explicit examples: every kind the contract names is tried)."""
    return {"key": key, "defect": defect, "i": 40, "j": 12, "joint": 3, "name": "l_hip_yawn", "value": math.nan,
            "field": "positions", "copy_of": 9, "part": "position", "axis": 0}


PLAN_EXAMPLES = [
    plan_example("traj", kind)
    for kind in ("empty", "non_monotonic", "unknown_name", "missing_joint", "duplicated_joint", "nonfinite", "positions_length")
] + [plan_example(key, kind) for key in ("zmp", "com") for kind in ("empty", "non_monotonic", "nonfinite")]


def malformed_plan(d: dict[str, Any], q: np.ndarray) -> dict[str, Any]:
    msgs = standing_plan(q)
    m = msgs[d["key"]]
    i, j, kind = d["i"], d["j"], d["defect"]
    if d["key"] == "traj":
        if kind == "empty":
            m.points = []
        elif kind == "non_monotonic":
            m.points[i].time_from_start = m.points[j].time_from_start
        elif kind == "unknown_name":
            m.joint_names[d["joint"]] = d["name"]
        elif kind == "missing_joint":
            del m.joint_names[d["joint"]]
            for p in m.points:
                p.positions = [v for k, v in enumerate(p.positions) if k != d["joint"]]
                p.velocities = [v for k, v in enumerate(p.velocities) if k != d["joint"]]
        elif kind == "duplicated_joint":
            other = d["copy_of"] if d["copy_of"] != d["joint"] else (d["joint"] + 1) % 12
            m.joint_names[d["joint"]] = m.joint_names[other]
        elif kind == "nonfinite":
            arr = list(getattr(m.points[i], d["field"]))
            arr[d["joint"]] = d["value"]
            setattr(m.points[i], d["field"], arr)
        elif kind == "positions_length":
            m.points[i].positions = list(m.points[i].positions)[:11]
    else:
        if kind == "empty":
            m.poses = []
        elif kind == "non_monotonic":
            m.poses[i].header.stamp = m.poses[j].header.stamp
        else:
            pose = m.poses[i].pose
            if d["part"] == "position":
                setattr(pose.position, "xyz"[d["axis"]], d["value"])
            else:
                setattr(pose.orientation, "xyzw"[d["axis"]], d["value"])
    return msgs


class TestControllerInputs:
    def test_malformed_sensor_messages_are_dropped_counted_and_never_commanded(self, controller: ControllerRig) -> None:
        """Each malformed observation message is counted once under 'dropped <topic>'; an
        unloaded wrench (F_z <= 0) is used and its tick answered; every /joint_commands is
        finite and the hold pose; the process stays alive and answering."""
        rig = controller
        before = rig.dropped(rig.diag.wait(lambda v: DROP_KEYS[0] in v, fresh=True))
        expected: Counter[str] = Counter()
        rig.commands.clear()

        @settings(max_examples=70, **FUZZ)
        @given(d=sensor_defects())
        @example(d={"key": "js", "js": {"defect": "nonfinite", "field": "position", "index": 2, "value": math.nan}})
        @example(d={"key": "wl", "defect": "nonfinite", "part": "force", "axis": 2, "value": math.nan})
        @example(d={"key": "wr", "defect": "frame", "frame": "l_ankle"})
        @example(d={"key": "wl", "defect": "unloaded", "fz": 0.0})
        @example(d={"key": "wr", "defect": "unloaded", "fz": -120.0})
        @example(d={"key": "imu", "part": "orientation", "index": 3, "value": math.nan})
        @example(d={"key": "odom", "part": "position", "index": 2, "value": math.inf})
        def run(d: dict[str, Any]) -> None:
            ns = rig.tick(replace={d["key"]: lambda t: malformed_sensor(d, t, rig)})
            if counted(d):
                expected[f"dropped {SENSOR_SPECS[d['key']][0].name}"] += 1
            else:
                assert rig.answered(ns, 5.0), f"the tick with {d} was not answered"
            rig.step()  # a valid tick after it: answered (the executor also took the bad one)

        run()
        want = before + expected
        v = rig.diag.wait(lambda v: rig.dropped(v) == want, timeout=DIAG_TIMEOUT, fresh=True)
        assert rig.dropped(v) == want
        rig.assert_commands_hold(list(rig.commands.messages))
        rig.assert_alive()

    def test_malformed_plans_are_dropped_counted_and_the_old_plan_stays(self, controller: ControllerRig) -> None:
        """Each plan triple with one malformed message (empty, non-monotonic times, wrong joint
        names, NaN/inf, wrong lengths; empty or non-monotonic Paths) is counted once under
        'dropped <its topic>'; the plan taken before stays (plans_taken, plan_samples) and
        every /joint_commands is still the hold pose."""
        rig = controller
        v0 = rig.diag.wait(lambda v: DROP_KEYS[0] in v, fresh=True)
        before = rig.dropped(v0)
        expected: Counter[str] = Counter()
        rig.commands.clear()

        @settings(max_examples=15, **FUZZ)
        @given(d=plan_defects())
        def run(d: dict[str, Any]) -> None:
            rig.publish_plan(malformed_plan(d, rig.q))
            expected[f"dropped {PLAN_SPECS[d['key']][0].name}"] += 1
            for _ in range(3):  # answered ticks between triples: each triple is taken alone
                rig.step()

        for ex in PLAN_EXAMPLES:  # the named defects always, then 15 drawn ones
            run = example(d=ex)(run)
        run()
        want = before + expected
        v = rig.step_until(lambda v: rig.dropped(v) == want, timeout=DIAG_TIMEOUT)
        assert v["plans_taken"] == v0["plans_taken"] and v["plan_samples"] == str(PLAN_N), v
        assert v["plan_status"].startswith("plan dropped"), v["plan_status"]
        rig.assert_commands_hold(list(rig.commands.messages))
        rig.assert_alive()


# =============================================================================================
# controller: what the contract implies and the node was found not to do
# =============================================================================================
class TestControllerGaps:
    """Order matters: the later tests leave the process wedged or dead."""

    def test_a_plan_whose_topics_disagree_is_refused_and_counted(self, controller: ControllerRig) -> None:
        """A plan whose zmp_reference covers 1 s of the 3 s trajectory is refused (the plan taken
        before stays, commands hold) and counted in /diagnostics."""
        rig = controller
        v0 = rig.diag.wait(lambda v: "plans_taken" in v, fresh=True)
        msgs = standing_plan(rig.q)
        msgs["zmp"].poses = msgs["zmp"].poses[:51]
        rig.commands.clear()
        rig.publish_plan(msgs)
        v = rig.step_until(lambda v: v["plan_status"] != v0["plan_status"], timeout=DIAG_TIMEOUT)
        assert v["plans_taken"] == v0["plans_taken"] and "refused" in v["plan_status"], v
        rig.assert_commands_hold(list(rig.commands.messages))
        rig.assert_alive()
        counters = {k: v[k] for k in v if any(w in k for w in ("dropped", "refused", "rejected"))}
        grew = [k for k in counters if counters[k].isdigit() and int(counters[k]) > int(v0.get(k, "0"))]
        expect_or_known(bool(grew), CTRL_REFUSED_PLAN_COUNT_ISSUE, f"counters {counters}")

    def test_a_trajectory_point_with_wrong_velocity_length_is_dropped(self, controller: ControllerRig) -> None:
        """A JointTrajectory with one point whose velocities have 5 entries for 12 joints is a
        malformed message: dropped and counted, the plan before stays."""
        rig = controller
        v0 = rig.diag.wait(lambda v: "plans_taken" in v, fresh=True)
        msgs = standing_plan(rig.q)
        msgs["traj"].points[3].velocities = [0.0] * 5
        rig.publish_plan(msgs)
        key = f"dropped {C.TOPIC_PLAN_JOINT_TRAJECTORY.name}"
        try:
            v = rig.step_until(lambda v: v["plans_taken"] != v0["plans_taken"] or v[key] != v0[key], timeout=DIAG_TIMEOUT)
        except TimeoutError:
            v = rig.diag.wait(fresh=True)
        rig.assert_alive()
        ok = int(v[key]) == int(v0[key]) + 1 and v["plans_taken"] == v0["plans_taken"]
        expect_or_known(ok, CTRL_VELOCITY_LENGTH_ISSUE,
                        f"plans_taken {v0['plans_taken']} -> {v['plans_taken']}, {key} {v0[key]} -> {v[key]}")

    def test_a_plan_outside_the_joint_limits_is_refused(self, controller: ControllerRig, robot: Any) -> None:
        """A plan that stands at 10 rad on every joint (outside every joint limit) is refused:
        the plan before stays and no /joint_commands leaves the hold pose."""
        rig = controller
        lower, upper = robot.joint_position_bounds()
        q_bad = np.full(12, 10.0)
        assert np.all(q_bad > upper)
        v0 = rig.diag.wait(lambda v: "plans_taken" in v, fresh=True)
        try:
            rig.commands.clear()
            rig.publish_plan(standing_plan(q_bad))
            try:
                v = rig.step_until(lambda v: v["plans_taken"] != v0["plans_taken"] or v["plan_status"] != v0["plan_status"],
                                   timeout=DIAG_TIMEOUT)
            except TimeoutError:
                v = rig.diag.wait(fresh=True)
            for _ in range(3):
                rig.step()
            rig.assert_alive()
            cmds = list(rig.commands.messages)
            worst = max(float(np.max(np.abs(np.asarray(m.position) - rig.hold))) for m in cmds)
            ok = v["plans_taken"] == v0["plans_taken"] and worst < 1e-9
            expect_or_known(ok, CTRL_JOINT_LIMIT_ISSUE,
                            f"plans_taken {v0['plans_taken']} -> {v['plans_taken']}, commands up to {worst:.2f} rad "
                            f"from the hold pose (limits {lower.min():.2f}..{upper.max():.2f} rad)")
        finally:  # the standing plan back (taken again either way: a new plan object)
            n = int(rig.diag.wait(lambda v: "plans_taken" in v, fresh=True)["plans_taken"])
            rig.publish_plan(standing_plan(rig.q))
            rig.step_until(lambda v: int(v["plans_taken"]) > n)
            assert np.allclose(rig.step().position, rig.hold, atol=1e-9)

    def test_one_stale_stamped_message_does_not_abort_the_walk(self, controller: ControllerRig, probe: Any) -> None:
        """While WALKING, one well-formed /imu/data stamped 0 (a late or stray message) neither
        resets the controller nor aborts the walk: the state stays WALKING and time_resets stays."""
        rig = controller
        for _ in range(10):
            rig.step()
        res = probe.call_trigger(C.SERVICE_START)
        assert res.success, res.message
        v0 = rig.step_until(lambda v: v["state"] == "WALKING")
        for _ in range(10):
            rig.step()
        ns = rig.tick(before=[("imu", rig.valid("imu", 0.0))])
        rig.answered(ns, 2.0)
        for _ in range(5):
            rig.step()
        v = rig.diag.wait(fresh=True)
        rig.assert_alive()
        ok = v["state"] == "WALKING" and v.get("time_resets", "0") == v0.get("time_resets", "0")
        expect_or_known(ok, CTRL_STALE_STAMP_ISSUE,
                        f"state {v0['state']} -> {v['state']}, time_resets {v0.get('time_resets')} -> {v.get('time_resets')}")

    def test_future_stamped_messages_do_not_stall_the_controller(self, controller: ControllerRig) -> None:
        """60 well-formed /imu/data stamped 10 s ahead (5 per tick) do not stop the controller
        from answering the valid ticks after them."""
        rig = controller
        try:
            t_future = rig.t0 + (rig.k + 1000) * DT
            for g in range(12):
                ahead = [("imu", rig.valid("imu", t_future + (5 * g + i) * DT)) for i in range(5)]
                ns = rig.tick(before=ahead)
                rig.answered(ns, 0.5)
            for _ in range(2):
                rig.tick()
            ns = rig.tick()
            ok = rig.answered(ns, 2.0)
            rig.assert_alive()
            v = rig.diag.wait(fresh=True)
            expect_or_known(ok, CTRL_FUTURE_FLOOD_ISSUE, f"the tick after the flood was not answered; state {v['state']} "
                            f"(level message '{v[MESSAGE]}'), missed_ticks {v['missed_ticks']}")
        finally:  # past the future stamps: the table holds older stamps again
            rig.jump(11.0)
            rig.step()

    @pytest.mark.parametrize("key,issue", [("imu", CTRL_IMU_QUAT_ISSUE), ("odom", CTRL_ODOM_QUAT_ISSUE)], ids=["imu", "odom"])
    def test_a_zero_norm_quaternion_is_dropped_and_counted(self, controller: ControllerRig, key: str, issue: str) -> None:
        """An /imu/data or /heeltoe_sim/odom whose orientation quaternion is (0, 0, 0, 0) -- no
        rotation -- is malformed: the process survives, the message is counted as dropped and
        the next valid tick is answered with the hold pose."""
        rig = controller
        name = f"dropped {SENSOR_SPECS[key][0].name}"
        n0 = int(rig.diag.wait(lambda v: name in v, fresh=True)[name])

        def zero(t: float) -> Any:
            if key == "imu":
                return arrays_to_imu(t, [0, 0, 0, 0], [0, 0, 0], [0, 0, 9.81])
            return arrays_to_odometry(t, [0.0, 0.0, STAND_H], [0, 0, 0, 0], [0, 0, 0], [0, 0, 0])

        rig.tick(replace={key: zero})
        ns = rig.tick()
        answered = rig.answered(ns, 3.0)
        if not rig.proc.alive():
            expect_or_known(False, issue, f"the process died (exit {rig.proc.returncode()}): "
                            + " | ".join(rig.proc.tail(60).splitlines()[-3:]))
        assert answered, "the valid tick after it was not answered"
        last = rig.commands.last  # (the walk of the test before may be running: no hold-pose check)
        assert np.all(np.isfinite(last.position)) and np.all(np.isfinite(last.velocity)), last
        v = rig.diag.wait(lambda v: name in v, fresh=True)
        expect_or_known(int(v[name]) == n0 + 1, issue, f"{name} {n0} -> {v[name]}")
