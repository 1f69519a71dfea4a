"""Whether a controller drives the sim, ROS-free: the sim node's view of its controller and what it
says about it (``/diagnostics`` ``controller``, ``holding``, the status line, the log).

``absent`` until a ``/joint_commands`` publisher is there; ``present`` while one is; ``gone``
when it has left the graph (its DDS participant's lease expired, for a killed process): the sim
then holds the last valid command (the stand pose before any).  A present controller is
``silent`` when a lockstep tick's command did not come within ``lockstep_timeout`` (wall; the
tick is stepped on the held command, ``timeouts`` counted) or, in real time, when no command came
for that long: a warning when it goes silent, a reminder at most every ``REMINDER_S`` while it
stays silent, one when it is gone.

Log lines are :data:`Note` = (level "info" | "warning", text, throttle [s] or None): the node
logs them."""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from heeltoe_msgs_py import diagnostics as dg

REMINDER_S = 5.0  # [s] wall: at most one "still silent" reminder this often
GRAPH_POLL = 0.05  # [s] wall: how often the publisher count of /joint_commands is re-read
Note = tuple[str, str, float | None]


class ControllerPresence:
    """absent | present | gone, silent, and whether a command was applied this episode."""

    def __init__(self) -> None:
        self.state = dg.CONTROLLER_ABSENT
        self.silent = False
        self.commanded = False  # a command was applied since the last reset
        self.timeouts = 0  # lockstep ticks stepped on the held command

    @property
    def holding(self) -> bool:
        """The sim steps on the held command (no controller answering)."""
        return self.state != dg.CONTROLLER_PRESENT or self.silent

    def _held(self) -> str:
        return "the last command" if self.commanded else "the stand pose"

    def note(self, present: bool) -> Note | None:
        """A /joint_commands publisher is (not) there."""
        if present:
            back = self.state == dg.CONTROLLER_GONE
            self.state = dg.CONTROLLER_PRESENT
            return ("info", "a /joint_commands publisher is back: following the controller again", None) if back else None
        if self.state == dg.CONTROLLER_PRESENT:
            self.state = dg.CONTROLLER_GONE
            return "warning", f"controller gone (no /joint_commands publisher left): holding {self._held()}", None
        return None

    def realtime_silence(self, silent: bool, timeout: float) -> Note | None:
        """Real time: whether no command came for ``timeout`` [s] (wall)."""
        note = None
        if silent and not self.silent and self.state == dg.CONTROLLER_PRESENT:
            note = ("warning", f"no /joint_commands for {timeout:g} s (wall): controller silent, holding the last command",
                    None)
        self.silent = silent
        return note

    def timed_out(self, t: float, timeout: float) -> Note:
        """Lockstep: the command of the tick ``t`` [s] did not come within ``timeout`` [s] (wall)."""
        self.timeouts += 1
        if not self.silent:
            note: Note = ("warning", f"no /joint_commands for t = {t:.3f} s within {timeout:g} s: holding the last command",
                          None)
        else:  # still silent: a reminder at most every 5 s (wall), one tick per lockstep_timeout
            note = ("warning", f"controller still silent at t = {t:.3f} s ({self.timeouts} lockstep timeouts): "
                    "holding the last command", REMINDER_S)
        self.silent = True
        return note

    def status(self, lockstep: bool, real_time_factor: float) -> tuple[str, str]:
        """The sim's ``/diagnostics`` (level "ok" | "warn", message)."""
        mode = "lockstep" if lockstep else "real time"
        if self.silent and self.state == dg.CONTROLLER_PRESENT:
            return "warn", "controller silent: holding last command"
        if self.state == dg.CONTROLLER_GONE:
            return "warn", f"controller gone: holding last command ({mode})"
        if self.state == dg.CONTROLLER_ABSENT:
            return "ok", f"{mode}: no controller yet, free-running at real time x{real_time_factor:g}, holding {self._held()}"
        if lockstep:
            return "ok", "lockstep: stepping on the controller's commands"
        return "ok", f"real time x{real_time_factor:g}: applying the latest command"

    def reset_message(self, lockstep: bool, reachable: Callable[[], bool]) -> str:
        """The answer of ``/heeltoe_sim/reset``; ``reachable()``: the controller can get the next
        tick (asked only when it matters)."""
        if lockstep and self.state == dg.CONTROLLER_PRESENT and not self.silent and reachable():
            return "world reset: t = 0, stand pose; lockstep with the controller from the first tick"
        return f"world reset: t = 0, stand pose; controller {self.state}: free-running until one answers"


class PublisherCount:
    """The number of ``/joint_commands`` publishers (``count()``: the graph query), re-read at most
    every ``GRAPH_POLL`` [s] of ``clock`` (wall)."""

    def __init__(self, count: Callable[[], int], clock: Callable[[], float] = time.monotonic) -> None:
        self._count, self._clock = count, clock
        self._checked = -math.inf
        self._n = 0

    def __call__(self) -> int:
        now = self._clock()
        if now - self._checked >= GRAPH_POLL:
            self._n = self._count()
            self._checked = now
        return self._n

    def recount(self) -> None:
        """Re-read at the next call (e.g. for a new episode's first tick)."""
        self._checked = -math.inf
