"""When the controller node starts a walk (:class:`heeltoe_controller.start_gate.StartGate`), in
process: a request or autostart takes effect at the first due tick, once; a reset drops it."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

from heeltoe_controller.controller_config import ControllerError
from heeltoe_controller.start_gate import StartGate


class FakeController:
    def __init__(self, state: str = "IDLE", reference: Any = None, refuse: bool = False) -> None:
        self.state, self.reference, self.refuse = state, reference, refuse
        self.started: list[float] = []

    def approach_remaining(self, t: float) -> float:
        return 0.0

    def start(self, t: float) -> None:
        if self.refuse:
            raise ControllerError("no plan")
        self.started.append(t)
        self.state = "WALKING"


def _monitor() -> Any:
    mon = SimpleNamespace(resets=0)
    mon.reset = lambda: setattr(mon, "resets", mon.resets + 1)
    return mon


def test_a_request_starts_the_walk_at_the_first_due_tick_once() -> None:
    gate, ctrl, mon = StartGate(False, 0.5), FakeController(reference=object()), _monitor()
    ok, msg = gate.request(True, True, "", "IDLE", 0.1)
    assert ok and gate.requested and msg.endswith("t = 0.600 s")  # no tick yet: the delay counts from now
    assert gate.at_tick(0.2, ctrl, ctrl.reference, mon) is None and gate.episode_t0 == 0.2  # the first tick
    assert gate.at_tick(0.6, ctrl, ctrl.reference, mon) is None  # not due before 0.7
    assert gate.at_tick(0.7, ctrl, ctrl.reference, mon) == (True, "start: walking from t = 0.700 s")
    assert ctrl.started == [0.7] and mon.resets == 1 and not gate.requested
    assert gate.at_tick(0.705, ctrl, ctrl.reference, mon) is None


def test_autostart_takes_the_held_plan_and_a_refused_start_is_reported() -> None:
    ref = object()
    gate, mon = StartGate(True, 0.0), _monitor()
    assert gate.at_tick(1.0, FakeController(reference=ref), object(), mon) is None  # another plan is wanted
    ctrl = FakeController(reference=ref)
    assert gate.at_tick(1.005, ctrl, ref, mon) == (True, "autostart: walking from t = 1.005 s")
    bad = FakeController(reference=ref, refuse=True)
    assert gate.at_tick(1.01, bad, ref, mon) == (False, "start refused: no plan") and mon.resets == 1


def test_a_reset_drops_a_request_and_restarts_the_delay() -> None:
    gate = StartGate(False, 1.0)
    assert gate.request(True, True, "", "DONE", 3.0)[0]
    gate.new_episode(0.005)
    assert not gate.requested and gate.episode_t0 == 0.005
    assert gate.request(False, True, "", "IDLE", 0.01) == (False, "no plan received yet (/heeltoe_planner/* topics)")
    assert not gate.requested
