"""The sim node's /diagnostics (:mod:`heeltoe_sim.sim_diagnostics`), in process: due on a change
or once a period, the achieved real-time factor, the values in publication order."""

from __future__ import annotations

import math
from types import SimpleNamespace

from heeltoe_msgs_py import diagnostics as dg
from heeltoe_sim.controller_presence import ControllerPresence
from heeltoe_sim.push_schedule import PushSchedule
from heeltoe_sim.sim_diagnostics import DIAG_PERIOD, DiagnosticsClock, diagnostic_values


def test_due_on_change_or_once_a_period() -> None:
    clk = DiagnosticsClock(0.0)
    assert clk.due(("a",), 0.0)
    clk.published(("a",), 0.0)
    assert not clk.due(("a",), 0.5 * DIAG_PERIOD) and clk.due(("b",), 0.5 * DIAG_PERIOD)
    assert clk.due(("a",), DIAG_PERIOD)


def test_achieved_real_time_factor() -> None:
    clk = DiagnosticsClock(0.0)
    assert math.isnan(clk.measure(0.1, 0.05))  # window not over yet
    assert clk.measure(0.5, 0.25) == 0.5
    assert clk.measure(0.6, 0.3) == 0.5  # kept until the next window is over
    assert math.isnan(clk.measure(1.0, 0.0))  # sim time went back (a reset)


def test_values() -> None:
    presence = ControllerPresence()
    presence.note(True)
    pushes = PushSchedule()
    pushes.add(10, [1.0, 0.0, 0.0], "odom", 0)  # type: ignore[arg-type]
    values = diagnostic_values(
        lockstep=True, presence=presence, t=1.23456, ticks=7, achieved_rtf=0.5, real_time_factor=1.0, resends=2,
        episode="episode:00000001-0", pushes=pushes, resets=1,
        backend=SimpleNamespace(physics_rate_hz=1000.0, control_rate_hz=200.0), pending_rebuild=False,
        realism=SimpleNamespace(engine="pybullet", sensors=SimpleNamespace(ideal=True)),
        refused=3, last_refusal="NaN", stale=4)
    assert list(values)[:5] == ["mode", dg.CONTROLLER, dg.HOLDING, "sim_time", dg.TICKS]
    assert values["mode"] == "lockstep" and values[dg.CONTROLLER] == "present" and values[dg.HOLDING] is False
    assert values["sim_time"] == "1.235" and values["achieved_real_time_factor"] == "0.500"
    assert values["pushes_pending"] == 1 and values["refused_commands"] == 3 and values["stale_commands"] == 4
    assert values["sensors"] == "ideal" and values[dg.LOCKSTEP_TIMEOUTS] == 0
