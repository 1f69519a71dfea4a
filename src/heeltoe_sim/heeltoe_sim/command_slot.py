"""Which ``/joint_commands`` message the sim steps a tick with, ROS-free: the sim node's
bookkeeping of the lockstep exchange (the protocol: :mod:`heeltoe_msgs_py.lockstep`).

The sim waits, in lockstep, for the command stamped with the tick it just published
(``awaiting_ns``) and of its episode; in real time it applies the newest valid command at each
tick.  A command of another episode (before a reset), one older than the newest command of this
episode (e.g. stamped 0, or late) and one for a tick not observed yet (in flight from before a
reset) never override the current command: dropped and counted (``stale``); in lockstep an older
command that is still the newest one is kept for real time but counted stale too.  After a reset
nothing is awaited until the new episode's first tick, so every command in flight is stale.

:class:`CommandSlot` is not thread-safe by itself: the node calls it under its hand-over
condition variable, which :func:`choose_command` (run by the stepping loop) waits on."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from heeltoe_msgs_py.lockstep import Action, SimLockstep
from heeltoe_msgs_py.types import JointCommand
from heeltoe_sim.controller_presence import ControllerPresence, Note
from heeltoe_sim.pacer import Pacer

WAIT_SLICE = 0.1  # [s] wall: the lockstep wait wakes this often to re-check the graph


class CommandSlot:
    """The awaited tick, the command for it, the newest valid command and the counters."""

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self.clock = clock  # wall clock [s] of the newest command (real time: the silence check)
        self.awaiting_ns = -1  # stamp of the tick the loop waits a command for
        self.for_tick: JointCommand | None = None
        self.latest: JointCommand | None = None  # real-time mode: newest valid command
        self.latest_ns = -1  # its stamp: an older-stamped command never replaces it (this episode)
        self.last_wall = -math.inf
        self.stale = 0
        self.refused = 0
        self.last_refusal = ""

    def begin(self, stamp_ns: int) -> None:
        """The observation of ``stamp_ns`` is about to be published: its command is awaited."""
        self.awaiting_ns = stamp_ns
        self.for_tick = None

    def reset(self) -> None:
        """A new episode: its commands restart from t = 0; until its first tick every command in
        flight is the old episode's."""
        self.for_tick = None
        self.latest = None
        self.latest_ns = -1
        self.awaiting_ns = -1

    def refuse(self, reason: str) -> None:
        """A malformed or invalid command (never applied)."""
        self.refused += 1
        self.last_refusal = reason

    def offer(self, stamp_ns: int, tag: str | None, episode: str, cmd: JointCommand, lockstep: bool) -> bool:
        """A valid command stamped ``stamp_ns``, episode ``tag`` (None: untagged, taken as of the
        current ``episode``); True if it is the awaited tick's (the loop is to be woken)."""
        if tag is not None and tag != episode:
            self.stale += 1  # answers an observation of another episode (before a reset)
            return False
        if stamp_ns != self.awaiting_ns and (stamp_ns < self.latest_ns or stamp_ns > self.awaiting_ns):
            self.stale += 1
            return False
        self.latest = cmd
        self.latest_ns = stamp_ns
        self.last_wall = self.clock()
        if stamp_ns == self.awaiting_ns:
            self.for_tick = cmd
            return True
        if stamp_ns < self.awaiting_ns and lockstep:
            self.stale += 1
        return False

    def take_for_tick(self) -> JointCommand | None:
        """The awaited tick's command (once), None while it has not come."""
        cmd, self.for_tick = self.for_tick, None
        return cmd

    def take_latest(self) -> JointCommand | None:
        """Real time: the newest valid command since the last tick (once), None: hold."""
        cmd, self.latest = self.latest, None
        return cmd

    def silent(self, timeout: float) -> bool:
        """No valid command for more than ``timeout`` [s] (wall)."""
        return self.clock() - self.last_wall > timeout


@dataclass(frozen=True)
class LoopPorts:
    """What :func:`choose_command` asks the node for: the hand-over condition variable and the
    stop event, whether a reset is requested (read under the condition), the number of
    ``/joint_commands`` publishers, a re-send of the tick's observation, the diagnostics while it
    waits, and the log."""

    cond: threading.Condition
    stop: threading.Event
    reset_requested: Callable[[], bool]
    publishers: Callable[[], int]
    republish: Callable[[], None]
    idle: Callable[[], None]
    say: Callable[[Note | None], None]


def choose_command(t: float, wait: bool, settings: Any, slot: CommandSlot, presence: ControllerPresence,
                   pacer: Pacer, lock: SimLockstep, ports: LoopPorts) -> JointCommand | None:
    """The command to step the tick ``t`` [s] with (``None``: hold the last valid one); ``wait``:
    lockstep with a controller that can get the tick (``settings``: the sim's
    :class:`heeltoe_sim.sim_parameters.SimSettings`).  Real time: the newest command since the
    last tick, paced; lockstep without a controller: free-running, paced; lockstep: wait for the
    tick's command, re-sending the observation, until ``lockstep_timeout`` (and, with
    ``lockstep_rate_limit`` > 0, never step faster than that x real time)."""
    s = settings
    if not s.lockstep:
        ports.say(presence.note(ports.publishers() > 0))
        pacer.wait_until(t, s.real_time_factor)
        with ports.cond:
            cmd = slot.take_latest()
            silent = slot.silent(s.lockstep_timeout)
        ports.say(presence.realtime_silence(silent, s.lockstep_timeout))
        return cmd
    if not wait:
        ports.say(presence.note(False))
        presence.silent = False
        pacer.wait_until(t, s.real_time_factor)
        return None
    ports.say(presence.note(True))
    if s.lockstep_rate_limit <= 0.0:
        pacer.reset()
    lock.timeout = s.lockstep_timeout
    lock.resend_interval = s.lockstep_resend_interval
    while True:
        with ports.cond:
            got = slot.for_tick is not None
            if got:
                presence.silent = False
                cmd = slot.take_for_tick()
        if got:
            if s.lockstep_rate_limit > 0.0:  # never faster than lockstep_rate_limit x real time
                pacer.wait_until(t, s.lockstep_rate_limit)
            return cmd
        with ports.cond:
            if slot.for_tick is not None:  # it came between the two sections
                continue
            if ports.reset_requested() or ports.stop.is_set():
                return None
            action, left = lock.poll(time.monotonic())
            if action is Action.WAIT:
                ports.cond.wait(min(left, WAIT_SLICE))
                if slot.for_tick is not None:
                    continue
        if action is Action.TIMEOUT:
            break
        if action is Action.RESEND:
            # no answer yet: the same observation again (a lost message of either side)
            ports.republish()
            continue
        if ports.publishers() == 0:  # the controller went away while we waited
            ports.say(presence.note(False))
            return None
        ports.idle()
    ports.say(presence.timed_out(t, s.lockstep_timeout))
    return None
