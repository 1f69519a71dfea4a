"""Bad parameter values set remotely (as ``ros2 param set`` does) are refused by every node process.

For each node (planner, controller, sim) one process is started for its test class and a table
of >= 10 bad values is sent through the node's ``SetParameters`` service, one raw
``rcl_interfaces/msg/Parameter`` each, so wrong *types* reach the node too (a string for a
double, an integer for a bool, a double for an integer): wrong type, NaN, +inf, -inf, negative,
zero where it divides, out of range, and geometrically infeasible.  Every value must be refused
(``successful == False``) with a reason that names the parameter (and states the limit where
the limit is a number), the process must stay alive and keep answering ``get_parameters``, every
parameter must read back unchanged and the node's outputs must be unchanged afterwards:

* planner: the latched ``/heeltoe_planner/joint_trajectory`` and ``zmp_reference`` a fresh
  subscriber receives are the very messages of the first plan, and no replan was published;
* controller: parameters and the gains reported in ``/diagnostics`` are unchanged;
* sim: parameters and the rates in ``/diagnostics`` are unchanged, no rebuild is pending and
  ``/clock`` still advances one control period per tick.

A last test per node sets a good value, so that a node refusing everything cannot pass.
The latched planner topics and ``/joint_commands`` are remapped (``-r``) to names of this module
only, so that messages other test modules left latched in the session cannot interfere.

Known node defects (see ``expect_or_known``) make their checks xfail while they persist and
fail once they are fixed, so that their marker gets removed.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rclpy")

from integration_support import expect_or_known, wait_diag  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from rcl_interfaces.msg import Parameter as ParameterMsg  # noqa: E402
from rcl_interfaces.msg import ParameterType, ParameterValue  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from heeltoe_msgs_py import contract as C  # noqa: E402
from heeltoe_msgs_py.plan_messages import joint_trajectory_to_arrays  # noqa: E402
from heeltoe_walk.processes import NodeProcess, ProcessGroup  # noqa: E402

pytestmark = pytest.mark.timeout(180)

UP_TIMEOUT = 30.0  # [s] wall: process start-up and discovery
DIAG_TIMEOUT = 5.0  # [s] wall: /diagnostics comes at 1 Hz

# rclpy checks a value's type against the parameter's descriptor before the node's own
# on-set callback runs, and answers with this text, which names neither the parameter nor
# what would be accepted.
WRONG_TYPE_ISSUE_WAS = (
    "rclpy's descriptor check refuses a wrong type before the node's on-set callback, with "
    "\"Wrong parameter type, expected 'Type.X' got 'Type.Y'\", which does not name the parameter"
)
PLANNER_FORCE_ISSUE = (
    "planner: the eq. (2.3) refusal ('three-mass vertical force ... <= 0') names neither the "
    "parameter that was changed nor its limit"
)


WRONG_TYPE_ISSUE = None  # fixed: heeltoe_msgs_py.base_node.enforce_parameter_types names the parameter
PLANNER_FORCE_ISSUE = None  # fixed: the planner node prefixes the refusal with the changed parameter(s)

# ---- helpers ---------------------------------------------------------------------------------
def raw_parameter(name: str, value: Any) -> ParameterMsg:
    """A raw ``rcl_interfaces/Parameter`` whose wire type follows the Python type of ``value``
    (bool, int, float, str), whatever type the node declared."""
    pv = ParameterValue()
    if isinstance(value, bool):
        pv.type, pv.bool_value = ParameterType.PARAMETER_BOOL, value
    elif isinstance(value, int):
        pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, value
    elif isinstance(value, float):
        pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, value
    elif isinstance(value, str):
        pv.type, pv.string_value = ParameterType.PARAMETER_STRING, value
    else:
        raise TypeError(f"no parameter type for {value!r}")
    return ParameterMsg(name=name, value=pv)


_NUMBER = re.compile(r"[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?")


def numbers_in(text: str) -> list[float]:
    return [float(m) for m in _NUMBER.findall(text)]


@dataclass(frozen=True)
class Bad:
    """One bad value: ``name := value``; the reason must name ``name``, state every number in
    ``limits`` and contain every string in ``words``; ``issue``: a known defect of the reason."""

    name: str
    value: Any
    why: str
    limits: tuple[float, ...] = ()
    words: tuple[str, ...] = ()
    issue: str | None = None

    @property
    def id(self) -> str:
        return f"{self.name}={self.value!r}-{self.why}"


def wrong_type(name: str, value: Any, why: str) -> Bad:
    return Bad(name, value, why, issue=WRONG_TYPE_ISSUE)


def reason_problems(reason: str, bad: Bad) -> list[str]:
    """What the refusal's reason lacks (empty: it names the parameter and states the limits)."""
    problems = []
    if not re.search(rf"(?<![A-Za-z0-9_]){re.escape(bad.name)}(?![A-Za-z0-9_])", reason):
        problems.append(f"does not name '{bad.name}'")
    found = numbers_in(reason)
    for lim in bad.limits:
        if not any(math.isclose(lim, x, rel_tol=1e-9, abs_tol=1e-12) for x in found):
            problems.append(f"does not state the limit {lim:g}")
    for w in bad.words:
        if w not in reason:
            problems.append(f"does not contain '{w}'")
    return problems


def same_value(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    return type(a) is type(b) and a == b


def fresh_latched(probe: Any, topic: str, msg_type: Any, attempts: int = 3) -> Any:
    """The latched message a new subscriber (contract QoS) receives on ``topic``.

    Fast DDS now and then does not hand a transient-local sample to a reader created right
    after another was destroyed (seen once in 7 runs); a further fresh reader gets it, so a
    message that is really gone still fails after ``attempts`` readers."""
    for attempt in range(attempts):
        col = probe.collect(topic, msg_type, C.QOS_LATCHED)
        try:
            return col.wait_for(1, UP_TIMEOUT / attempts)[0]
        except TimeoutError:
            if attempt == attempts - 1:
                raise
        finally:
            probe.node.destroy_subscription(col.subscription)
    raise AssertionError("unreachable")


@dataclass
class Rig:
    """The node process under test and its state before any bad value."""

    proc: NodeProcess
    params: dict[str, Any]
    outputs: dict[str, Any] = field(default_factory=dict)


@pytest.fixture(scope="class")
def rig(request: pytest.FixtureRequest, probe: Any, domain_id: int, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Rig]:
    """One process of the class' node for all its tests; stopped in the finalizer."""
    cls = request.cls
    group = ProcessGroup(tmp_path_factory.mktemp(f"bad_params_{cls.NODE}"), domain_id=domain_id)
    proc = None

    def stop() -> None:
        group.stop_all(timeout=2.0)
        if proc is not None and proc.returncode() not in (0, None):
            print(f"----- {cls.NODE} (exit {proc.returncode()}) -----\n{proc.tail(40)}")

    request.addfinalizer(stop)
    remaps = [a for old, new in cls.REMAPS.items() for a in ("-r", f"{old}:={new}")]
    proc = group.start(cls.EXECUTABLE, params=cls.START_PARAMS, extra_args=remaps)
    probe.wait_for_node(cls.NODE, timeout=UP_TIMEOUT)
    for topic in cls.WAIT_TOPICS:
        probe.wait_for_publishers(topic, timeout=UP_TIMEOUT)
    params = probe.get_parameters(cls.NODE, cls.PARAMETERS, timeout=UP_TIMEOUT)
    r = Rig(proc, params)
    r.outputs = cls.snapshot(probe)
    yield r


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    """``bad``: every row of the test class' table."""
    if "bad" in metafunc.fixturenames and metafunc.cls is not None:
        cases = metafunc.cls.CASES
        metafunc.parametrize("bad", cases, ids=[c.id for c in cases])


class _Table:
    """The checks, shared by the three nodes (subclasses give the node and its table)."""

    NODE: str
    EXECUTABLE: str
    START_PARAMS: dict[str, Any]
    REMAPS: dict[str, str] = {}  # topics moved to names of this test only (see PRIVATE)
    WAIT_TOPICS: tuple[str, ...]
    PARAMETERS: tuple[str, ...]  # every tunable parameter (read back after each refusal)
    CASES: tuple[Bad, ...]
    GOOD: tuple[str, Any]

    @classmethod
    def snapshot(cls, probe: Any) -> dict[str, Any]:
        raise NotImplementedError

    @classmethod
    def check_outputs(cls, probe: Any, before: dict[str, Any]) -> None:
        raise NotImplementedError

    def _assert_params_unchanged(self, probe: Any, rig: Rig, after: str) -> None:
        now = probe.get_parameters(self.NODE, self.PARAMETERS)
        changed = {n: (rig.params[n], now[n]) for n in self.PARAMETERS if not same_value(rig.params[n], now[n])}
        assert not changed, f"parameters changed after {after}: {changed} (before, after)"

    def test_bad_value_is_refused_with_a_reason_and_nothing_changes(self, rig: Rig, probe: Any, bad: Bad) -> None:
        """Refused, the node alive and answering, every parameter unchanged, the reason names
        the parameter (and the limit)."""
        res = probe.set_parameter_raw(self.NODE, raw_parameter(bad.name, bad.value))
        assert not res.successful, f"{self.NODE} accepted {bad.name} = {bad.value!r} ({bad.why})"
        assert rig.proc.alive(), f"{self.NODE} died on {bad.name} = {bad.value!r}:\n{rig.proc.tail(30)}"
        self._assert_params_unchanged(probe, rig, f"refused {bad.name} = {bad.value!r}")
        problems = reason_problems(res.reason, bad)
        expect_or_known(not problems, bad.issue, f"reason {res.reason!r}: {', '.join(problems)}")

    def test_outputs_unchanged_after_the_whole_table(self, rig: Rig, probe: Any) -> None:
        """After every bad value of the table (sent again here), the node's outputs are those
        from before the first one."""
        for bad in self.CASES:
            res = probe.set_parameter_raw(self.NODE, raw_parameter(bad.name, bad.value))
            assert not res.successful, f"accepted {bad.name} = {bad.value!r}"
        assert rig.proc.alive(), rig.proc.tail(30)
        self._assert_params_unchanged(probe, rig, "the whole table")
        self.check_outputs(probe, rig.outputs)

    def test_a_good_value_is_still_accepted(self, rig: Rig, probe: Any) -> None:
        """After the table, a valid value is accepted and reads back (the node is not wedged)."""
        name, value = self.GOOD
        res = probe.set_parameter_raw(self.NODE, raw_parameter(name, value))
        assert res.successful, res.reason
        assert same_value(probe.get_parameters(self.NODE, [name])[name], value)
        assert rig.proc.alive()


# Latched topics and /joint_commands are remapped to names only this module uses: a plan latched
# by another test module's publisher (they outlive their tests in the session's probe) can
# neither reach these nodes nor be mistaken for their output, and no stray /joint_commands
# publisher makes the lockstep sim wait.
PRIVATE = "/heeltoe_test_bad_parameters"
PLANNER_TRAJ = f"{PRIVATE}/joint_trajectory"
PLANNER_ZMP = f"{PRIVATE}/zmp_reference"
PLAN_INPUT_REMAPS = {
    spec.name: f"{PRIVATE}/unused_{spec.name.rsplit('/', 1)[-1]}"
    for spec in (C.TOPIC_PLAN_JOINT_TRAJECTORY, C.TOPIC_PLAN_ZMP, C.TOPIC_PLAN_COM)
}


# ---- planner -----------------------------------------------------------------------------------
def _planner_diag_idle(probe: Any) -> dict[str, str]:
    return wait_diag(probe, C.NODE_PLANNER, lambda v: v.get("planning") == "False" and "plans_published" in v)


class TestPlanner(_Table):
    NODE = C.NODE_PLANNER
    EXECUTABLE = "planner_node"
    START_PARAMS = {"use_sim_time": False, "n_steps": 4}
    REMAPS = {C.TOPIC_PLAN_JOINT_TRAJECTORY.name: PLANNER_TRAJ, C.TOPIC_PLAN_ZMP.name: PLANNER_ZMP}
    WAIT_TOPICS = (PLANNER_TRAJ, PLANNER_ZMP)
    PARAMETERS = (
        "n_steps", "step_length", "step_time", "double_support_ratio", "start_time", "end_time",
        "trunk_height", "step_width", "sample_time", "heel_toe", "ik_method", "max_foot_pitch",
        "swing_height", "robot_config", "max_lateral_step", "max_step_yaw",
    )
    CASES = (
        wrong_type("step_length", "long", "string-for-double"),
        wrong_type("n_steps", 4.0, "double-for-integer"),
        wrong_type("heel_toe", 1, "integer-for-bool"),
        wrong_type("ik_method", 3, "integer-for-string"),
        Bad("step_time", math.nan, "nan", (0.2, 5.0)),
        Bad("trunk_height", math.inf, "+inf", (0.2, 1.5)),
        Bad("step_width", -math.inf, "-inf", (0.05, 0.6)),
        Bad("step_length", -0.1, "negative", (0.0, 1.5)),
        Bad("start_time", -1.0, "negative", (0.1, 5.0)),
        Bad("n_steps", -2, "negative", (2, 200)),
        Bad("sample_time", 0.0, "zero-divides", (0.001, 0.05)),
        Bad("step_time", 0.0, "zero-divides", (0.2, 5.0)),
        Bad("n_steps", 0, "zero", (2, 200)),
        Bad("double_support_ratio", 1.0, "dsr-equal-1", (0.01, 0.9)),
        Bad("double_support_ratio", 1.5, "dsr-above-1", (0.01, 0.9)),
        Bad("swing_height", 0.5, "out-of-range", (0.0, 0.2)),
        Bad("max_foot_pitch", -0.1, "negative", (0.0, 1.5)),
        Bad("max_step_yaw", 2.0, "beyond-twice-the-hip-yaw-range", (0.0, 1.2)),
        Bad("max_lateral_step", math.nan, "nan", (0.0, 0.4)),
        Bad("step_length", 1.2, "beyond-leg-reach-at-h-0.55", (0.7,), ("reach",)),
        Bad("trunk_height", 0.70, "equal-to-leg-length", (0.7,)),
        Bad("trunk_height", 0.8, "above-leg-length", (0.7,)),
        Bad("n_steps", 5, "odd", (), ("even",)),
        Bad("step_width", 0.05, "feet-overlap", (0.147,)),
        Bad("double_support_ratio", 0.9, "negative-vertical-force", (0.0,), issue=PLANNER_FORCE_ISSUE),
        Bad("step_time", 0.2, "negative-vertical-force", (0.0,), issue=PLANNER_FORCE_ISSUE),
        Bad("ik_method", "magic", "unknown-choice", (), ("analytic",)),
        Bad("robot_config", "/tmp/other.yaml", "read-only", (), ("read-only",)),
    )
    GOOD = ("n_steps", 6)

    @classmethod
    def snapshot(cls, probe: Any) -> dict[str, Any]:
        traj = fresh_latched(probe, PLANNER_TRAJ, JointTrajectory)
        zmp = fresh_latched(probe, PLANNER_ZMP, Path)
        diag = _planner_diag_idle(probe)
        return {"traj": traj, "zmp": zmp, "plans_published": diag["plans_published"]}

    @classmethod
    def check_outputs(cls, probe: Any, before: dict[str, Any]) -> None:
        diag = _planner_diag_idle(probe)
        assert diag["plans_published"] == before["plans_published"], "a refused change was planned and published"
        traj = fresh_latched(probe, PLANNER_TRAJ, JointTrajectory)
        zmp = fresh_latched(probe, PLANNER_ZMP, Path)
        assert traj == before["traj"], "the latched joint trajectory changed"
        assert zmp == before["zmp"], "the latched ZMP reference changed"

    def test_a_good_value_is_still_accepted(self, rig: Rig, probe: Any) -> None:
        """After the table, n_steps 6 is accepted and replanned: the new latched trajectory
        lasts t_start + 6 t_s + t_end."""
        super().test_a_good_value_is_still_accepted(rig, probe)
        n0 = int(rig.outputs["plans_published"])
        _ = wait_diag(probe, self.NODE, lambda v: int(v.get("plans_published", 0)) > n0, timeout=UP_TIMEOUT)
        t, _, _ = joint_trajectory_to_arrays(fresh_latched(probe, PLANNER_TRAJ, JointTrajectory))
        assert t[-1] == pytest.approx(0.7 + 6 * 1.0 + 0.8, abs=1e-6)


# ---- controller --------------------------------------------------------------------------------
CONTROLLER_GAIN_KEYS = ("rate_hz", "preview_time", "preview_steps", "zmp_weight", "jerk_weight", "K_s")


class TestController(_Table):
    NODE = C.NODE_CONTROLLER
    EXECUTABLE = "controller_node"
    # wall clock: the node needs no /clock to answer parameter services and report diagnostics
    START_PARAMS = {"use_sim_time": False}
    REMAPS = PLAN_INPUT_REMAPS  # no plan can arrive and change the gains (h of the plan)
    WAIT_TOPICS = (C.TOPIC_JOINT_COMMANDS.name, C.TOPIC_DIAGNOSTICS.name)
    PARAMETERS = (
        "rate_hz", "preview_time", "zmp_weight", "jerk_weight", "zmp_feedback", "autostart",
        "sensor_timeout", "contact_force_threshold", "max_correction", "zmp_delay_ticks",
        "trunk_state_source", "robot_config",
    )
    CASES = (
        wrong_type("rate_hz", "fast", "string-for-double"),
        wrong_type("rate_hz", 100, "integer-for-double"),
        wrong_type("zmp_feedback", 1, "integer-for-bool"),
        wrong_type("autostart", "yes", "string-for-bool"),
        Bad("rate_hz", math.nan, "nan", (10.0, 2000.0)),
        Bad("sensor_timeout", math.nan, "nan", (0.0, 10.0)),
        Bad("preview_time", math.inf, "+inf", (0.0, 10.0)),
        Bad("jerk_weight", -math.inf, "-inf", (1e-15, 1e3)),
        Bad("zmp_weight", -1.0, "negative", (1e-9, 1e9)),
        Bad("zmp_delay_ticks", -1, "negative", (0, 20)),
        Bad("rate_hz", 0.0, "zero-divides", (10.0, 2000.0)),
        Bad("zmp_weight", 0.0, "zero", (1e-9, 1e9)),
        Bad("jerk_weight", 0.0, "zero-riccati-singular", (1e-15, 1e3)),
        Bad("preview_time", 0.001, "shorter-than-one-tick", (0.005,), ("tick",)),
        Bad("preview_time", 0.0, "zero-horizon", (0.005,), ("tick",)),
        Bad("sensor_timeout", 0.001, "shorter-than-one-tick", (0.005,), ("tick",)),
        Bad("rate_hz", 10.0, "tick-longer-than-sensor-timeout", (0.1,), ("sensor_timeout",)),
        Bad("rate_hz", 5000.0, "out-of-range", (10.0, 2000.0)),
        Bad("contact_force_threshold", 0.0, "out-of-range", (1.0, 2000.0)),
        Bad("max_correction", 1.0, "out-of-range", (0.0, 0.5)),
        Bad("zmp_delay_ticks", 50, "out-of-range", (0, 20)),
        Bad("trunk_state_source", "kinematics", "read-only", (), ("read-only",)),
        Bad("robot_config", "/tmp/other.yaml", "read-only", (), ("read-only",)),
    )
    GOOD = ("zmp_weight", 2.0)

    @classmethod
    def snapshot(cls, probe: Any) -> dict[str, Any]:
        v = wait_diag(probe, cls.NODE, lambda v: "K_s" in v)
        return {k: v[k] for k in CONTROLLER_GAIN_KEYS}

    @classmethod
    def check_outputs(cls, probe: Any, before: dict[str, Any]) -> None:
        v = wait_diag(probe, cls.NODE, lambda v: "K_s" in v)
        assert {k: v[k] for k in CONTROLLER_GAIN_KEYS} == before, "the controller's gains changed"

    def test_a_good_value_is_still_accepted(self, rig: Rig, probe: Any) -> None:
        """After the table, zmp_weight 2.0 is accepted and the reported gains follow it."""
        super().test_a_good_value_is_still_accepted(rig, probe)
        v = wait_diag(probe, self.NODE, lambda v: v.get("zmp_weight") == "2.0")
        assert v["K_s"] != rig.outputs["K_s"]


# ---- sim ---------------------------------------------------------------------------------------
def _clock_periods(probe: Any, n: int = 12) -> np.ndarray:
    """Differences [ns] of ``n`` consecutive /clock messages received from now on."""
    col = probe.collect(C.TOPIC_CLOCK, Clock)
    try:
        msgs = col.wait_for(n, UP_TIMEOUT)[:n]
    finally:
        probe.node.destroy_subscription(col.subscription)
    ns = np.array([m.clock.sec * 1_000_000_000 + m.clock.nanosec for m in msgs], dtype=np.int64)
    return np.diff(ns)


SIM_DIAG_KEYS = ("physics_rate_hz", "control_rate_hz", "pending_rebuild", "mode", "real_time_factor")


class TestSim(_Table):
    NODE = C.NODE_SIM
    EXECUTABLE = "sim_node"
    START_PARAMS: dict[str, Any] = {}  # defaults: lockstep, free-running while no controller is there
    REMAPS = {C.TOPIC_JOINT_COMMANDS.name: f"{PRIVATE}/joint_commands"}
    WAIT_TOPICS = (C.TOPIC_CLOCK.name, C.TOPIC_JOINT_STATES.name, C.TOPIC_DIAGNOSTICS.name)
    PARAMETERS = (
        "physics_rate_hz", "control_rate_hz", "lockstep", "real_time_factor", "gui", "push_duration",
        "stand_height", "lockstep_timeout", "lockstep_resend_interval", "robot_config",
        "physics_engine", "ft_force_noise", "trunk_mass_scale", "sensor_delay_ticks",
    )
    CASES = (
        wrong_type("physics_rate_hz", "fast", "string-for-double"),
        wrong_type("physics_rate_hz", 1000, "integer-for-double"),
        wrong_type("lockstep", 1, "integer-for-bool"),
        wrong_type("real_time_factor", "1", "string-for-double"),
        Bad("physics_rate_hz", math.nan, "nan", (10.0, 20000.0)),
        Bad("control_rate_hz", math.inf, "+inf", (1.0, 2000.0)),
        Bad("real_time_factor", -math.inf, "-inf", (0.01, 100.0)),
        Bad("push_duration", -0.1, "negative", (0.001, 10.0)),
        Bad("stand_height", -0.55, "negative", (0.3, 0.7)),
        Bad("physics_rate_hz", 0.0, "zero-divides", (10.0, 20000.0)),
        Bad("control_rate_hz", 0.0, "zero-divides", (1.0, 2000.0)),
        Bad("real_time_factor", 0.0, "zero-divides", (0.01, 100.0)),
        Bad("lockstep_timeout", 0.0, "zero", (0.01, 60.0)),
        Bad("lockstep_resend_interval", 0.0, "zero", (0.005, 60.0)),
        Bad("physics_rate_hz", 1100.0, "not-a-multiple-of-control-rate", (1100.0, 200.0), ("integer",)),
        Bad("control_rate_hz", 300.0, "physics-not-a-multiple", (1000.0, 300.0), ("integer",)),
        Bad("control_rate_hz", 2000.0, "faster-than-physics", (1000.0, 2000.0), ("integer",)),
        Bad("stand_height", 0.8, "above-leg-length", (0.3, 0.7)),
        Bad("gui", True, "read-only", (), ("read-only",)),
        Bad("robot_config", "/tmp/other.yaml", "read-only", (), ("read-only",)),
        Bad("physics_engine", "ode", "unknown-engine", (), ("pybullet", "mujoco")),
        Bad("ft_force_noise", -1.0, "negative-noise", (0.0,)),
        Bad("imu_gyro_noise_density", -1e-3, "negative-noise", (0.0,)),
        Bad("trunk_mass_scale", 0.0, "mass-scale-zero"),
        Bad("link_mass_scale", -1.0, "mass-scale-negative"),
        Bad("sensor_delay_ticks", -1, "negative-delay", (0.0,)),
    )
    GOOD = ("push_duration", 0.2)

    @classmethod
    def snapshot(cls, probe: Any) -> dict[str, Any]:
        v = wait_diag(probe, cls.NODE, lambda v: "physics_rate_hz" in v)
        assert v["pending_rebuild"] == "False"
        return {k: v[k] for k in SIM_DIAG_KEYS}

    @classmethod
    def check_outputs(cls, probe: Any, before: dict[str, Any]) -> None:
        v = wait_diag(probe, cls.NODE, lambda v: "physics_rate_hz" in v)
        assert {k: v[k] for k in SIM_DIAG_KEYS} == before, "the sim's physics settings changed"
        period = round(1e9 / float(before["control_rate_hz"]))
        # /clock is best effort: a lost message shows as a multiple of the period, and a loaded
        # machine can lose many (CI: not one pair of consecutive ticks in 12). The tick period is
        # the greatest common divisor of the steps; a batch whose lost samples happen to leave
        # only multiples of 2 periods is followed by another (at most 3 batches).
        ticks: list[np.ndarray] = []  # each step in ticks of the period (a stamp may be 1-2 ns off)
        for _ in range(3):
            d = _clock_periods(probe)
            assert np.all(d > 0), f"/clock does not advance: {d}"
            m = np.round(d / period).astype(np.int64)
            assert np.all(np.abs(d - m * period) <= 2), f"/clock steps {d} ns are not multiples of {period} ns"
            ticks.append(m)
            if int(np.gcd.reduce(np.concatenate(ticks))) == 1:
                break
        assert int(np.gcd.reduce(np.concatenate(ticks))) == 1, f"/clock steps {ticks} periods, expected one {period} ns tick"
