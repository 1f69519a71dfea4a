"""The controller node's protocol (:class:`NodeSession`) in process: observation sets answered by
stamp, re-sends answered from the cache, a sim reset starting a new episode, FAULT on stale data
and the start service -- what the node decides, without DDS."""

from __future__ import annotations

from collections.abc import Iterator
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from controller_fakes import Log

from heeltoe_controller import node_parameters as np_
from heeltoe_controller.node_session import NodeSession
from heeltoe_controller.plan_intake import PlanReaders
from heeltoe_controller.stamp_sets import Admit, Next
from heeltoe_model.robot import load_robot, stand_pose
from heeltoe_msgs_py.plan_messages import joint_trajectory_to_arrays, path_to_arrays

SENSORS = ("js", "ft_l", "ft_r", "imu", "odom")
PLANS = ("traj", "zmp", "com")
DT_NS = 5_000_000  # 200 Hz


@pytest.fixture
def session() -> Iterator[tuple[NodeSession, Log]]:
    values = {p.name: p.default for p in np_.parameter_specs()}
    log = Log()
    read = PlanReaders(joint_trajectory_to_arrays, path_to_arrays)
    s = NodeSession(load_robot(), np_.config_from(values.__getitem__, {}), values.__getitem__, SENSORS, PLANS, log, read)
    yield s, log
    s.close()


def _samples(q: np.ndarray) -> dict[str, Any]:
    w = SimpleNamespace(force=np.array([0.0, 0.0, 150.0]), torque=np.zeros(3))
    return {
        "js": SimpleNamespace(position=q, velocity=np.zeros(12), effort=None),
        "ft_l": w,
        "ft_r": w,
        "imu": SimpleNamespace(orientation_xyzw=np.array([0.0, 0.0, 0.0, 1.0]), angular_velocity=np.zeros(3),
                               linear_acceleration=np.array([0.0, 0.0, 9.81])),
        "odom": SimpleNamespace(position=np.array([0.0, 0.0, 0.55]), orientation_xyzw=np.array([0.0, 0.0, 0.0, 1.0]),
                                linear_velocity=np.zeros(3), angular_velocity=np.zeros(3)),
    }


def _send_set(s: NodeSession, ns: int, tag: str = "e1") -> list[Next | Admit]:
    """The sim's order: the other sensors, then /joint_states (it closes the set)."""
    stamp = SimpleNamespace(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
    out: list[Next | Admit] = []
    samples = _samples(stand_pose(load_robot(), 0.55))
    for topic in (*SENSORS[1:], SENSORS[0]):
        adm = s.admit(topic, ns, tag if topic == "js" else None)
        if adm.kind in (Admit.RESEND, Admit.DROP):
            out.append(adm.kind)
            continue
        out.append(s.keep(topic, ns, stamp, samples[topic], adm))
    return out


def test_a_complete_set_is_due_and_answered_in_idle(session: tuple[NodeSession, Log]) -> None:
    """The set's last message makes its tick due; the tick holds IDLE (no plan) with the stand pose."""
    s, _ = session
    got = _send_set(s, 10 * DT_NS)
    assert got[:-1] == [Next.WAIT] * 4 and got[-1] is Next.TICK
    tick = s.tick(10 * DT_NS)
    assert tick.t == pytest.approx(0.05) and tick.out.state == "IDLE"
    assert tick.out.command.position.shape == (12,) and s.counters.ticks == 1
    assert s.step_request(tick) is None and s.state_changed() is None


def test_a_resend_is_answered_from_the_cache(session: tuple[NodeSession, Log]) -> None:
    """A /joint_states re-sent for the tick answered last gets the cached answer, not a new tick."""
    s, _ = session
    _send_set(s, 10 * DT_NS)
    s.tick(10 * DT_NS)
    answer = object()
    s.gate.answered(10 * DT_NS, answer)
    adm = s.admit("js", 10 * DT_NS, "e1")
    assert adm.kind is Admit.RESEND and adm.cached is answer
    assert s.counters.ticks == 1


def test_stamps_going_back_start_a_new_episode(session: tuple[NodeSession, Log]) -> None:
    """A sim reset (stamps back to 0, a new episode tag) resets the controller and is counted and logged."""
    s, log = session
    for k in (10, 11):
        _send_set(s, k * DT_NS)
        s.tick(k * DT_NS)
    adm = s.admit("js", 0, "e2")
    assert adm.kind is Admit.NEW_EPISODE
    assert s.counters.time_resets == 1 and s.ctrl.state == "IDLE"
    assert any("new episode" in m for level, m in log.lines if level == "warning")


def test_stale_sensors_fault_and_a_complete_set_recovers(session: tuple[NodeSession, Log]) -> None:
    """No data for longer than sensor_timeout puts the controller in FAULT; the next complete set ends it."""
    s, _ = session
    _send_set(s, 10 * DT_NS)
    s.tick(10 * DT_NS)
    assert s.check_freshness(0.05) == ""
    assert s.check_freshness(0.05 + 10 * s.config.sensor_timeout) == "stale"
    assert s.ctrl.state == "FAULT" and s.state_changed() == ("IDLE", "FAULT")
    assert _send_set(s, 11 * DT_NS)[-1] is Next.TICK
    s.tick(11 * DT_NS)
    assert s.ctrl.state == "IDLE"


def test_start_is_refused_without_a_plan(session: tuple[NodeSession, Log]) -> None:
    """The start service names what is missing; the parameter refusal names the value."""
    s, _ = session
    ok, message = s.start_request(0.0)
    assert not ok and "plan" in message
    values = {p.name: p.default for p in np_.parameter_specs()}
    assert s.refusal([("rate_hz", -1.0)], values.__getitem__) is not None
    assert s.refusal([("rate_hz", 200.0)], values.__getitem__) is None
    level, _, diag = s.diagnostics()
    assert level in ("ok", "warn", "error") and isinstance(diag, dict)
