"""The sim's view of its controller (:mod:`heeltoe_sim.controller_presence`), in process: absent,
present, gone and back, silent (lockstep timeouts, real time), the status line, the reset answer,
and the publisher count polled at most every GRAPH_POLL."""

from __future__ import annotations

from heeltoe_msgs_py import diagnostics as dg
from heeltoe_sim.controller_presence import GRAPH_POLL, REMINDER_S, ControllerPresence, PublisherCount


def test_absent_present_gone_and_back() -> None:
    p = ControllerPresence()
    assert p.state == dg.CONTROLLER_ABSENT and p.holding
    assert p.status(True, 1.0) == ("ok", "lockstep: no controller yet, free-running at real time x1, holding the stand pose")
    assert p.note(False) is None and p.note(True) is None
    assert p.state == dg.CONTROLLER_PRESENT and not p.holding
    assert p.status(True, 1.0) == ("ok", "lockstep: stepping on the controller's commands")
    assert p.status(False, 2.0) == ("ok", "real time x2: applying the latest command")
    p.commanded = True
    assert p.note(False) == ("warning", "controller gone (no /joint_commands publisher left): holding the last command", None)
    assert p.state == dg.CONTROLLER_GONE and p.holding
    assert p.status(True, 1.0) == ("warn", "controller gone: holding last command (lockstep)")
    assert p.note(True) == ("info", "a /joint_commands publisher is back: following the controller again", None)


def test_lockstep_timeouts_warn_once_then_remind() -> None:
    p = ControllerPresence()
    p.note(True)
    assert p.timed_out(1.0, 5.0) == ("warning", "no /joint_commands for t = 1.000 s within 5 s: holding the last command", None)
    assert p.silent and p.holding and p.status(True, 1.0) == ("warn", "controller silent: holding last command")
    level, text, throttle = p.timed_out(1.005, 5.0)
    assert throttle == REMINDER_S and "still silent" in text and "(2 lockstep timeouts)" in text


def test_real_time_silence_warns_once() -> None:
    p = ControllerPresence()
    assert p.realtime_silence(True, 0.5) is None  # no controller yet: nothing to say
    p.silent = False
    p.note(True)
    assert p.realtime_silence(True, 0.5) is not None and p.realtime_silence(True, 0.5) is None
    assert p.realtime_silence(False, 0.5) is None and not p.silent


def test_reset_message_asks_the_graph_only_when_it_matters() -> None:
    p = ControllerPresence()
    asked: list[int] = []

    def reachable() -> bool:
        asked.append(1)
        return True

    assert p.reset_message(True, reachable).endswith("controller absent: free-running until one answers") and not asked
    p.note(True)
    assert p.reset_message(True, reachable).endswith("lockstep with the controller from the first tick") and asked == [1]


def test_publisher_count_is_polled() -> None:
    wall, calls = [0.0], [0]

    def count() -> int:
        calls[0] += 1
        return 1

    n = PublisherCount(count, clock=lambda: wall[0])
    assert n() == 1 and n() == 1 and calls[0] == 1
    wall[0] = GRAPH_POLL
    assert n() == 1 and calls[0] == 2
    n.recount()
    assert n() == 1 and calls[0] == 3
