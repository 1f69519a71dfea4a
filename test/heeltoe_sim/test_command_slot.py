"""Which /joint_commands message steps a sim tick (:mod:`heeltoe_sim.command_slot`), in process:
the awaited tick's command, stale ones (another episode, older, not observed yet), real-time
mode's newest command, and the lockstep wait (answer, re-send, timeout, reset, controller gone)
without DDS and without sleeping."""

from __future__ import annotations

import threading
from types import SimpleNamespace
from typing import Any

import numpy as np

from heeltoe_msgs_py import diagnostics as dg
from heeltoe_msgs_py.lockstep import SimLockstep
from heeltoe_msgs_py.types import JointCommand
from heeltoe_sim.command_slot import CommandSlot, LoopPorts, choose_command
from heeltoe_sim.controller_presence import ControllerPresence
from heeltoe_sim.pacer import Pacer

NS = 5_000_000
EP = "episode:00000001-0"


def _cmd(v: float) -> JointCommand:
    return JointCommand(np.full(12, v), np.zeros(12))


def test_the_awaited_command_wakes_the_loop_and_others_are_stale() -> None:
    wall = [10.0]
    slot = CommandSlot(clock=lambda: wall[0])
    slot.begin(3 * NS)
    assert not slot.offer(3 * NS, "episode:00000001-9", EP, _cmd(1), True) and slot.stale == 1  # other episode
    assert not slot.offer(4 * NS, EP, EP, _cmd(1), True) and slot.stale == 2  # a tick not observed yet
    assert slot.offer(3 * NS, None, EP, _cmd(2), True)  # untagged: of the current episode
    assert slot.last_wall == 10.0 and slot.latest_ns == 3 * NS
    assert slot.take_for_tick() is not None and slot.take_for_tick() is None  # once
    slot.begin(4 * NS)
    assert not slot.offer(2 * NS, EP, EP, _cmd(3), True) and slot.stale == 3  # older than the newest
    assert not slot.offer(3 * NS, EP, EP, _cmd(3), True) and slot.stale == 4  # a late duplicate (lockstep)
    assert slot.latest is not None and float(slot.latest.position[0]) == 3.0  # still the newest for real time
    slot.refuse("NaN")
    assert (slot.refused, slot.last_refusal) == (1, "NaN")


def test_real_time_takes_the_newest_command_once_and_detects_silence() -> None:
    wall = [0.0]
    slot = CommandSlot(clock=lambda: wall[0])
    slot.begin(NS)
    slot.offer(NS, EP, EP, _cmd(1), False)
    slot.begin(2 * NS)
    assert not slot.offer(NS, EP, EP, _cmd(2), False) and slot.stale == 0  # not stale in real time
    assert float(slot.take_latest().position[0]) == 2.0 and slot.take_latest() is None  # type: ignore[union-attr]
    wall[0] = 0.4
    assert not slot.silent(0.5)
    wall[0] = 0.6
    assert slot.silent(0.5)


def test_a_reset_makes_every_command_in_flight_stale() -> None:
    slot = CommandSlot()
    slot.begin(7 * NS)
    slot.offer(7 * NS, EP, EP, _cmd(1), True)
    slot.reset()
    assert slot.awaiting_ns == -1 and slot.latest is None and slot.latest_ns == -1 and slot.for_tick is None
    assert not slot.offer(7 * NS, EP, EP, _cmd(1), True) and slot.stale == 1


class Loop:
    """The node's side of choose_command: counts re-sends, idles and log lines."""

    def __init__(self, slot: CommandSlot, publishers: int = 1, answer_on_resend: bool = False) -> None:
        self.slot, self.n_publishers = slot, publishers
        self.resends = self.idles = 0
        self.notes: list[Any] = []
        self.reset = False
        self.answer_on_resend = answer_on_resend
        self.ports = LoopPorts(threading.Condition(), threading.Event(), lambda: self.reset, lambda: self.n_publishers,
                               self.republish, self.idle, self.notes.append)

    def republish(self) -> None:
        self.resends += 1
        if self.answer_on_resend:  # the controller answers the re-sent observation
            self.slot.offer(self.slot.awaiting_ns, EP, EP, _cmd(5), True)

    def idle(self) -> None:
        self.idles += 1
        self.n_publishers = 0  # the controller leaves while the sim waits


def _lockstep_settings(**kw: Any) -> Any:
    base = dict(lockstep=True, real_time_factor=1.0, lockstep_timeout=5.0, lockstep_resend_interval=0.1,
                lockstep_rate_limit=0.0)
    base.update(kw)
    return SimpleNamespace(**base)


def _lock() -> SimLockstep:
    lock = SimLockstep(nonce=1)
    lock.begin(NS, 0.0)  # the observation went out long ago (wall clock 0): re-send and timeout are due
    return lock


def test_lockstep_waits_for_the_tick_command() -> None:
    slot, presence = CommandSlot(), ControllerPresence()
    slot.begin(NS)
    slot.offer(NS, EP, EP, _cmd(1), True)
    loop = Loop(slot)
    cmd = choose_command(0.005, True, _lockstep_settings(), slot, presence, Pacer(threading.Event()), _lock(), loop.ports)
    assert cmd is not None and presence.state == dg.CONTROLLER_PRESENT and not presence.silent
    assert loop.resends == 0


class _Pacer:
    """Records what choose_command asks of the pacer (no sleeping)."""

    def __init__(self) -> None:
        self.waits: list[tuple[float, float]] = []
        self.resets = 0

    def wait_until(self, t: float, factor: float) -> None:
        self.waits.append((t, factor))

    def reset(self) -> None:
        self.resets += 1


def test_lockstep_rate_limit_paces_the_answered_tick_and_zero_never_paces() -> None:
    for limit, waits in ((1.0, [(0.005, 1.0)]), (0.0, [])):
        slot, presence = CommandSlot(), ControllerPresence()
        slot.begin(NS)
        slot.offer(NS, EP, EP, _cmd(1), True)
        pacer = _Pacer()
        cmd = choose_command(0.005, True, _lockstep_settings(lockstep_rate_limit=limit), slot, presence, pacer,  # type: ignore[arg-type]
                             _lock(), Loop(slot).ports)
        assert cmd is not None
        assert pacer.waits == waits and pacer.resets == (0 if limit else 1), (limit, pacer.waits, pacer.resets)


def test_lockstep_times_out_on_a_silent_controller_and_holds() -> None:
    slot, presence = CommandSlot(), ControllerPresence()
    slot.begin(NS)
    loop = Loop(slot)
    settings = _lockstep_settings(lockstep_timeout=0.01)
    assert choose_command(0.005, True, settings, slot, presence, Pacer(threading.Event()), _lock(), loop.ports) is None
    assert presence.silent and presence.timeouts == 1 and presence.holding
    assert loop.notes[-1] == ("warning", "no /joint_commands for t = 0.005 s within 0.01 s: holding the last command", None)


def test_lockstep_resends_until_answered() -> None:
    slot, presence = CommandSlot(), ControllerPresence()
    slot.begin(NS)
    loop = Loop(slot, answer_on_resend=True)
    settings = _lockstep_settings(lockstep_timeout=1e6, lockstep_resend_interval=0.005)  # re-send due, timeout far
    lock = SimLockstep(nonce=1)
    lock.begin(NS, -1.0)  # re-send due now; the timeout (set from settings) is far
    cmd = choose_command(0.005, True, settings, slot, presence, Pacer(threading.Event()), lock, loop.ports)
    assert cmd is not None and float(cmd.position[0]) == 5.0 and loop.resends == 1 and lock.resends == 1


def test_lockstep_gives_up_on_a_reset_request_and_a_departed_controller() -> None:
    slot, presence = CommandSlot(), ControllerPresence()
    slot.begin(NS)
    loop = Loop(slot)
    loop.reset = True
    assert choose_command(0.005, True, _lockstep_settings(), slot, presence, Pacer(threading.Event()), _lock(),
                          loop.ports) is None
    assert presence.timeouts == 0
    # no reset: the wait wakes (a short slice), finds no publisher left and holds
    loop2 = Loop(slot)
    loop2.n_publishers = 0
    lock = SimLockstep(nonce=1)
    lock.begin(NS, 1e12)  # neither re-send nor timeout due: WAIT
    lock.resend_interval = lock.timeout = 1e6
    settings = _lockstep_settings(lockstep_timeout=1e6, lockstep_resend_interval=1e6)
    presence2 = ControllerPresence()
    assert choose_command(0.005, True, settings, slot, presence2, Pacer(threading.Event()), lock, loop2.ports) is None
    assert presence2.state == dg.CONTROLLER_GONE and loop2.notes[-1][0] == "warning"


def test_free_running_without_a_controller_holds() -> None:
    slot, presence = CommandSlot(), ControllerPresence()
    loop = Loop(slot, publishers=0)
    settings = _lockstep_settings()
    assert choose_command(0.0, False, settings, slot, presence, Pacer(threading.Event()), _lock(), loop.ports) is None
    assert presence.state == dg.CONTROLLER_ABSENT and loop.notes == [None]
