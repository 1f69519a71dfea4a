"""The controller node's ROS-free cores (node_parameters, node_diagnostics, observation_intake,
plan_intake, step_request, stamp_sets), in process: what the node decides, without DDS."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from heeltoe_controller import node_parameters as np_
from heeltoe_controller.controller import PreviewController
from heeltoe_controller.controller_config import RANGES, ControllerConfig, ControllerConfigError
from heeltoe_controller.node_diagnostics import NodeCounters, diagnostic_level, diagnostic_values, plan_status
from heeltoe_controller.observation_intake import observation_from, stale_reason, stale_topics, stamp_ns
from heeltoe_controller.plan_intake import PlanIntake, plan_id, refused_until, trunk_model
from heeltoe_controller.splice import SpliceStats
from heeltoe_controller.stamp_sets import MAX_PENDING_STAMPS, OLD_EPISODE_LEAD_TICKS, StampSets
from heeltoe_controller.step_adjust import MAX_ADJUSTMENT, StepAdjustConfig, StepMonitor, StepRequest
from heeltoe_controller.step_request import request_message, trunk_velocity
from heeltoe_model.robot import load_robot
from heeltoe_msgs_py.lockstep import ControllerLockstep

# ---- parameters ------------------------------------------------------------------------------------


def _defaults() -> dict[str, object]:
    return {p.name: p.default for p in np_.parameter_specs()}


def test_specs_cover_the_config_with_its_defaults_and_ranges() -> None:
    specs = {p.name: p for p in np_.parameter_specs()}
    assert len(specs) == len(np_.parameter_specs())  # no name twice
    d = ControllerConfig()
    for name in np_.TUNABLE + ("trunk_state_source",):
        assert name in specs, name
    for name in np_.FLOAT_FIELDS:
        s = specs[name]
        assert s.kind == "float" and isinstance(s.default, float)
        assert (s.lo, s.hi) == RANGES[name][:2]
        assert s.default == (np_.NODE_APPROACH_TIME if name == "approach_time" else getattr(d, name))
    assert specs["step_adjustment_max"].default == MAX_ADJUSTMENT
    assert specs["trunk_state_source"].read_only and specs["robot_config"].read_only
    assert specs["zmp_delay_ticks"].kind == "int" and (specs["zmp_delay_ticks"].lo, specs["zmp_delay_ticks"].hi) == (0, 20)


def test_config_from_defaults_and_changes() -> None:
    vals = _defaults()
    cfg = np_.config_from(vals.__getitem__, {})
    assert cfg == ControllerConfig(approach_time=np_.NODE_APPROACH_TIME)
    cfg2 = np_.config_from(vals.__getitem__, {"rate_hz": 100})  # an int counts as the float
    assert cfg2.rate_hz == 100.0 and isinstance(cfg2.rate_hz, float)
    with pytest.raises(ControllerConfigError):
        np_.config_from(vals.__getitem__, {"rate_hz": -1.0})


def test_step_adjustment_off_turns_the_rate_limited_fade_off() -> None:
    """swing_fade_max_rate is part of push recovery (issue #15): with step_adjustment false the
    config is today's (no limit), whatever the parameter says."""
    vals = _defaults()
    vals["swing_fade_max_rate"] = 0.1745
    assert np_.config_from(vals.__getitem__, {}).swing_fade_max_rate == 0.1745
    assert np_.config_from(vals.__getitem__, {"step_adjustment": False}).swing_fade_max_rate == 0.0
    vals["step_adjustment"] = False
    assert np_.config_from(vals.__getitem__, {}).swing_fade_max_rate == 0.0
    assert np_.config_from(vals.__getitem__, {"step_adjustment": True}).swing_fade_max_rate == 0.1745
    assert "step_adjustment" in np_.CONFIG_STEP_PARAMETERS
    with pytest.raises(ControllerConfigError, match=r"swing_fade_max_rate = -1.0 rad/s is outside"):
        np_.config_from(vals.__getitem__, {"swing_fade_max_rate": -1.0, "step_adjustment": True})


def test_step_config() -> None:
    vals = _defaults()
    assert np_.step_config(vals.__getitem__, {}) == StepAdjustConfig(enabled=True, max_adjustment=MAX_ADJUSTMENT)
    c = np_.step_config(vals.__getitem__, {"step_adjustment": False, "step_adjustment_max": 0})
    assert not c.enabled and c.max_adjustment == 0.0 and isinstance(c.max_adjustment, float)


def test_refusal_names_the_value_and_the_limit() -> None:
    vals = _defaults()
    get = vals.__getitem__
    cfg = np_.config_from(get, {})
    assert np_.refusal([("rate_hz", 200.0)], get, cfg, "") is None
    assert np_.refusal([("autostart", True), ("start_delay", 1.0)], get, cfg, "") is None
    assert np_.refusal([("autostart", 1)], get, cfg, "") == "autostart = 1 must be a bool"
    why = np_.refusal([("step_adjustment_max", 5.0)], get, cfg, "")
    assert why is not None and "step_adjustment_max" in why
    why = np_.refusal([("preview_time", -1.0)], get, cfg, "")
    assert why is not None and "preview_time" in why
    why = np_.refusal([("plan_zmp_model", "three_mass")], get, cfg, "whole_body")
    assert why is not None and "contradicts the plan" in why
    assert np_.refusal([("plan_zmp_model", "three_mass")], get, cfg, "") is None  # no plan: nothing to contradict
    why = np_.refusal([("rate_hz", "fast")], get, cfg, "")
    assert why is not None


# ---- observation intake ------------------------------------------------------------------------------


def test_stamp_ns() -> None:
    assert stamp_ns(SimpleNamespace(sec=3, nanosec=7)) == 3_000_000_007


def test_observation_from_a_set() -> None:
    js = SimpleNamespace(position=np.arange(12.0), velocity=None, effort=np.ones(12))
    w = SimpleNamespace(force=np.array([0, 0, 100.0]), torque=np.zeros(3))
    imu = SimpleNamespace(orientation_xyzw=np.array([0, 0, 0, 1.0]), angular_velocity=np.zeros(3),
                          linear_acceleration=np.array([0, 0, 9.81]))
    od = SimpleNamespace(position=np.array([1.0, 2, 3]), orientation_xyzw=np.array([0, 0, 0, 1.0]),
                         linear_velocity=np.array([0.1, 0, 0]), angular_velocity=np.zeros(3))
    obs = observation_from({"j": js, "l": w, "r": w, "i": imu, "o": od}, 1.5, "j", "l", "r", "i", "o")
    assert obs.t == 1.5 and np.array_equal(obs.q, np.arange(12.0))
    assert np.array_equal(obs.dq, np.zeros(12)) and np.array_equal(obs.tau, np.ones(12))
    assert obs.wrench_l.force[2] == 100.0 and np.array_equal(obs.base_position, [1, 2, 3])


def test_stale_topics() -> None:
    assert stale_topics({}, ("a", "b"), 10.0, 0.1) == []  # nothing yet: waiting
    out = stale_topics({"a": 9.95, "b": 9.5}, ("a", "b", "c"), 10.0, 0.1)
    assert [n for n, _ in out] == ["b", "c"] and out[0][1] == pytest.approx(0.5) and math.isinf(out[1][1])
    assert stale_reason([("b", 0.5)], 0.1) == "stale sensors: b (500 ms old) > sensor_timeout 100 ms"


# ---- plan intake -------------------------------------------------------------------------------------


def _plan_msg(sec: int, frame: str = "") -> SimpleNamespace:
    return SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=0), frame_id=frame))


def test_plan_intake_waits_for_one_new_complete_plan() -> None:
    pi = PlanIntake(("traj", "zmp", "com"), "traj")
    assert pi.offer("traj", _plan_msg(5, "whole_body")) is None
    assert pi.latest_trunk_model == "whole_body"
    assert pi.offer("zmp", _plan_msg(5)) is None
    got = pi.offer("com", _plan_msg(5))
    assert got is not None and set(got) == {"traj", "zmp", "com"}
    assert pi.offer("com", _plan_msg(5)) is None  # not every topic is new
    assert pi.offer("traj", _plan_msg(6, "nonsense grammar")) is None
    assert pi.latest_trunk_model == ""
    assert pi.offer("zmp", _plan_msg(6)) is None  # the CoM path is still the old plan's... and mixed
    assert pi.offer("com", _plan_msg(6)) is not None


def test_plan_id_and_refusal_text() -> None:
    assert plan_id("not a plan id !").seq is None
    assert trunk_model(plan_id("")) == ""
    assert refused_until("FALLEN", "while FALLEN") == "a reset"
    assert refused_until("FAULT", "while FAULT") == "the sensors are fresh again"
    assert refused_until("WALKING", "while WALKING") == "the walk is done"


# ---- stamp sets --------------------------------------------------------------------------------------

P = 0.005  # control period [s]
NS = 5_000_000


def test_stamp_sets_complete_take_and_missed() -> None:
    s = StampSets()
    for k in range(5):
        e = s.add(f"t{k}", NS, "stamp", k, joint_states=k == 4, fresh=True)
    assert len(e) == 5 and s.complete_new(5, P) == [NS] and s.is_new(NS, P)
    entry, stamp = s.take(NS)
    assert stamp == "stamp" and entry["t2"] == 2 and not s.sets
    assert s.answer(NS, P) == 0
    assert not s.is_new(NS + NS // 4, P) and s.is_new(2 * NS, P)
    assert s.answer(4 * NS, P) == 2  # ticks 2 and 3 skipped
    assert s.is_older(2 * NS, P) and not s.is_older(4 * NS, P)
    assert s.last_stamp == {f"t{k}": NS * 1e-9 for k in range(5)}


def test_stamp_sets_evicts_farthest_first() -> None:
    s = StampSets()
    s.last_answered_ns = 100 * NS
    for k in range(MAX_PENDING_STAMPS):
        s.add("a", (101 + k) * NS, k, k, joint_states=False, fresh=True)
    s.add("a", 10_000 * NS, 0, 0, joint_states=False, fresh=True)  # a far future stamp goes first
    assert len(s.sets) == MAX_PENDING_STAMPS and 10_000 * NS not in s.sets and 10_000 * NS not in s.stamps


def test_stamp_sets_new_episode_and_old_messages() -> None:
    s = StampSets()
    for k in (100, 101, 102):
        s.add("js", k * NS, k, k, joint_states=True, fresh=True)
        s.take(k * NS)
        s.answer(k * NS, P)
    s.add("imu", NS, 1, 1, joint_states=False, fresh=False)  # the new episode's first message, kept aside
    s.add("imu", 103 * NS, 1, 1, joint_states=False, fresh=True)
    s.new_episode(NS)
    assert s.last_answered_ns is None and s.old_episode_end_ns == 102 * NS
    assert list(s.sets) == [NS] and s.last_stamp == {"imu": NS * 1e-9}  # the kept-aside one is fresh
    s.add("js", NS, 1, 1, joint_states=True, fresh=True)
    assert s.in_old_episode(101 * NS, P)  # in flight from the old episode
    assert not s.in_old_episode((1 + OLD_EPISODE_LEAD_TICKS) * NS, P)  # close ahead: the new episode's
    s.joint_state_seen(103 * NS)
    assert s.old_episode_end_ns is None and not s.in_old_episode(101 * NS, P)


# ---- step request ------------------------------------------------------------------------------------


def test_trunk_velocity_by_source() -> None:
    p = np.array([1.0, 0.0, 0.8])
    est = SimpleNamespace(v=[0.3, 0.0, 0.0])
    assert np.array_equal(trunk_velocity("odom", [0.1, 0.2, 0.0], est, p, 1.0, None), [0.1, 0.2, 0.0])
    assert np.array_equal(trunk_velocity("estimator", [0.1, 0.2, 0.0], est, p, 1.0, None), [0.3, 0.0, 0.0])
    assert trunk_velocity("estimator", None, None, p, 1.0, None) is None  # no estimator, no last
    v = trunk_velocity("model", None, None, p, 1.0, (0.5, np.array([0.9, 0.0, 0.8])))
    assert v is not None and np.allclose(v, [0.2, 0.0, 0.0])
    assert trunk_velocity("model", None, None, p, 1.0, (1.0, p)) is None  # no time passed


def test_request_message() -> None:
    req = StepRequest(t=1.25, touchdown_time=1.5, displacement=np.array([0.02, -0.01]),
                      xi_error=np.array([0.031, 0.0]), xi_error_touchdown=np.array([0.05, -0.002]))
    assert request_message(req) == (
        "capture point error (+0.031, +0.000) m at plan t = 1.250 s (+0.050, -0.002) m at the touchdown "
        "at 1.500 s is beyond the plan: step request (+0.020, -0.010) m")


# ---- diagnostics --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def ctrl() -> PreviewController:
    return PreviewController(load_robot(), None, ControllerConfig())


def test_diagnostic_values_of_a_fresh_node(ctrl: PreviewController) -> None:
    n = NodeCounters(topics=("/a", "/b"))
    values = diagnostic_values(ctrl, n, SpliceStats(), StepMonitor(load_robot(), StepAdjustConfig()),
                               ControllerLockstep(0.0), None)
    assert values["state"] == "IDLE" and values["reason"] == "" and values["walk_start_s"] == "n/a"
    assert values["tick_us_p50"] == "0.0" and values["estimator_us_p50"] == "n/a"
    assert values["zmp_error_x"] == "undefined" and values["plan_samples"] == 0 and values["plan_seq"] == "n/a"
    assert values["plan_pending"] is False and values["plan_status"] == "ok" and values["last_step_request"] == ""
    assert list(values)[-2:] == ["dropped /a", "dropped /b"]
    assert list(values)[:4] == ["state", "walk_start_s", "reason", "last_fault"]
    n.tick_us.extend([10.0, 20.0, 30.0])
    n.last_error = np.array([0.001, -0.002])
    n.dropped["/a"] = 3
    n.plan_error = "plan dropped: bad"
    values = diagnostic_values(ctrl, n, SpliceStats(), StepMonitor(load_robot(), StepAdjustConfig()),
                               ControllerLockstep(0.0), None)
    assert values["tick_us_p50"] == "20.0" and values["zmp_error_y"] == "-0.00200"
    assert values["dropped /a"] == 3 and values["plan_status"] == "plan dropped: bad"
    assert plan_status(ctrl, "", None) == "ok"


def test_diagnostic_level() -> None:
    assert diagnostic_level({"state": "FAULT", "reason": "stale"}, True, True) == ("error", "FAULT: stale")
    assert diagnostic_level({"state": "IDLE", "reason": ""}, False, False) == ("warn", "IDLE: waiting for sensors")
    assert diagnostic_level({"state": "IDLE", "reason": ""}, True, False) == ("warn", "IDLE: no plan")
    assert diagnostic_level({"state": "WALKING", "reason": ""}, True, True) == ("ok", "WALKING")


# ---- start gate, plan messages, plan updates -----------------------------------------------------------


def test_start_answer() -> None:
    from heeltoe_controller.start_gate import start_answer

    assert start_answer(False, True, "", "IDLE", 1.0, 0.0, 0.0) == (False, "no plan received yet (/heeltoe_planner/* topics)")
    assert start_answer(True, False, "", "IDLE", 1.0, 0.0, 0.0) == (False, "sensors missing or stale: no data yet")
    assert start_answer(True, False, "stale x", "IDLE", 1.0, 0.0, 0.0) == (False, "sensors missing or stale: stale x")
    assert start_answer(True, True, "", "WALKING", 1.0, 0.0, 0.0) == (False, "cannot start in state WALKING")
    assert start_answer(True, True, "", "DONE", 1.0, 0.5, 2.0) == (
        True, "walk starts at the first control tick at or after t = 2.500 s")
    assert start_answer(True, True, "", "IDLE", 1.0, None, 0.0)[1].endswith("t = 1.000 s")


def test_start_due_and_autostart() -> None:
    from heeltoe_controller.start_gate import autostart_now, start_due

    asked: list[float] = []

    def remaining(t: float) -> float:
        asked.append(t)
        return 0.0

    assert not start_due(1.0, 0.0, 2.0, remaining) and asked == []  # the approach is asked only after the delay
    assert start_due(2.0 - 5e-10, 0.0, 2.0, remaining) and asked == [2.0 - 5e-10]
    assert not start_due(3.0, 0.0, 2.0, lambda t: 0.1)
    ref = object()
    assert autostart_now(True, "IDLE", ref, ref)
    assert not autostart_now(True, "IDLE", ref, object()) and not autostart_now(True, "DONE", ref, ref)
    assert not autostart_now(False, "IDLE", ref, ref) and not autostart_now(True, "IDLE", None, None)


def test_update_refusal() -> None:
    from heeltoe_controller.plan_intake import update_refusal

    assert update_refusal("WALKING", 3) is None
    late = update_refusal("DONE", 3)
    assert late is not None and late.kind == "late" and str(late) == "update 3 arrived while DONE: the robot keeps its plan"
    refused = update_refusal("FAULT", None)
    assert refused is not None and refused.kind == "refused"


def test_reference_from_messages_counts_a_malformed_topic() -> None:
    from heeltoe_controller.plan_intake import PlanReaders, reference_from_messages
    from heeltoe_model.robot import load_robot
    from heeltoe_model.walk_params import WalkParams
    from heeltoe_msgs_py.plan_messages import joint_trajectory_to_arrays, path_to_arrays
    from heeltoe_msgs_py.types import MessageError
    from heeltoe_planner.plan import make_plan
    from heeltoe_planner.plan_topics import plan_messages

    robot = load_robot()
    traj, zmp, com, _ = plan_messages(make_plan(WalkParams(n_steps=2), robot, whole_body=False), 5)
    dropped = {"t": 0, "z": 0, "c": 0}
    read = PlanReaders(joint_trajectory_to_arrays, path_to_arrays)
    ref = reference_from_messages(robot, None, {"t": traj, "z": zmp, "c": com}, ("t", "z", "c"), dropped, read)
    assert ref.t.size > 0 and dropped == {"t": 0, "z": 0, "c": 0}
    zmp.poses[0].pose.position.x = float("nan")
    with pytest.raises(MessageError, match="^z: "):
        reference_from_messages(robot, None, {"t": traj, "z": zmp, "c": com}, ("t", "z", "c"), dropped, read)
    assert dropped == {"t": 0, "z": 1, "c": 0}


# ---- plan switch, step watch -------------------------------------------------------------------------


def test_wanted_reference() -> None:
    from heeltoe_controller.plan_switch import wanted_reference

    old, new = object(), object()
    walking = SimpleNamespace(reference=old, reference_refusal=lambda: "while WALKING")
    idle = SimpleNamespace(reference=old, reference_refusal=lambda: None)
    assert wanted_reference(walking, None) == (old, None)
    assert wanted_reference(walking, old) == (old, None)
    assert wanted_reference(walking, new) == (old, "while WALKING")
    assert wanted_reference(idle, new) == (new, None)


def test_preparation_one_job_at_a_time() -> None:
    from concurrent.futures import Future

    from heeltoe_controller.plan_switch import Preparation

    jobs: list[tuple[Future[object], tuple[object, ...]]] = []

    def submit(fn: object, *args: object) -> Future[object]:
        f: Future[object] = Future()
        jobs.append((f, args))
        return f

    prep = Preparation(submit)
    ref_a, ref_b = object(), object()
    assert prep.poll(("cfg", ref_a), print) is None and len(jobs) == 1  # submitted
    assert prep.poll(("cfg", ref_a), print) is None and len(jobs) == 1  # running
    assert prep.poll(("cfg", ref_b), print) is None and len(jobs) == 1  # another key waits for the running job
    jobs[0][0].set_result("prepared a")
    done = prep.poll(("cfg", ref_a), print)
    assert done is not None and done.result() == "prepared a"  # taken once
    assert prep.poll(("cfg", ref_b), print) is None and len(jobs) == 2 and jobs[1][1] == ("cfg", ref_b)


def test_step_watch_gates_the_monitor() -> None:
    from heeltoe_controller.step_request import StepWatch

    mon = StepMonitor(load_robot(), StepAdjustConfig())
    watch = StepWatch(mon)
    out = SimpleNamespace(trunk_position_estimate=[0.0, 0.0, 0.8], tick=3)
    ctrl = SimpleNamespace(state="WALKING", grid=None, estimator=None, config=SimpleNamespace(trunk_state_source="odom"))
    assert watch.update(ctrl, [0.1, 0.0, 0.0], out, 1.0) is None and watch.last_p is not None  # no grid yet
    ctrl.state = "IDLE"
    assert watch.update(ctrl, [0.1, 0.0, 0.0], out, 1.005) is None and watch.last_p is None
    assert mon.requests == 0


def test_check_freshness_faults_and_recovers() -> None:
    from heeltoe_controller.observation_intake import check_freshness

    calls: list[tuple[str, object]] = []
    ctrl = SimpleNamespace(state="WALKING")
    ctrl.set_fault = lambda reason, t: (calls.append(("set", reason)), setattr(ctrl, "state", "FAULT"))
    ctrl.clear_fault = lambda t: (calls.append(("clear", t)), setattr(ctrl, "state", "WALKING"))
    n = SimpleNamespace(fault_reason="")
    assert check_freshness(ctrl, n, [], 0.05, 1.0) == "" and calls == []
    assert check_freshness(ctrl, n, [("/imu/data", 0.06)], 0.05, 1.0) == "stale"
    assert ctrl.state == "FAULT" and n.fault_reason == "stale sensors: /imu/data (60 ms old) > sensor_timeout 50 ms"
    assert check_freshness(ctrl, n, [], 0.05, 1.1) == "fresh again"
    assert ctrl.state == "WALKING" and n.fault_reason == "" and calls[-1] == ("clear", 1.1)
