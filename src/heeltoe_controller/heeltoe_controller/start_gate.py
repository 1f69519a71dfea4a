"""When the controller node starts a walk, ROS-free: the answer of ``/heeltoe_controller/start``
(std_srvs/Trigger) and the tick a requested start (or ``autostart``) takes effect at.

A start succeeds with a plan, fresh sensors and the state IDLE or DONE; the walk starts at the
first tick at or after ``start_delay`` [s] past the episode's first tick and once the IDLE
approach to the plan's first pose is complete (plan time 0 = that tick's stamp)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from heeltoe_controller.controller_config import ControllerError


def start_answer(has_plan: bool, sensors_fresh: bool, fault_reason: str, state: str, now: float,
                 episode_t0: float | None, start_delay: float) -> tuple[bool, str]:
    """(success, message) of a start request at ``now`` [s]; ``sensors_fresh``: every sensor topic
    received and none stale; ``episode_t0``: the episode's first tick [s] (None: none yet)."""
    if not has_plan:
        return False, "no plan received yet (/heeltoe_planner/* topics)"
    if not sensors_fresh:
        return False, "sensors missing or stale: " + (fault_reason or "no data yet")
    if state not in ("IDLE", "DONE"):
        return False, f"cannot start in state {state}"
    t_due = (episode_t0 or now) + start_delay
    return True, f"walk starts at the first control tick at or after t = {max(now, t_due):.3f} s"


def autostart_now(autostart: bool, state: str, reference: Any, target: Any) -> bool:
    """``autostart`` takes the plan the controller holds, IDLE, when it is the plan the node wants."""
    return autostart and state == "IDLE" and reference is not None and target is reference


def start_due(t: float, episode_t0: float, start_delay: float, approach_remaining: Callable[[float], float]) -> bool:
    """Whether a start may take effect at the tick ``t`` [s] (``approach_remaining(t)``: time [s]
    until the IDLE approach is complete, asked only once the delay is over)."""
    return t + 1e-9 >= episode_t0 + start_delay and approach_remaining(t) <= 0.0


class StartGate:
    """A start request (``/heeltoe_controller/start``) or ``autostart`` until the tick it takes
    effect at; ``episode_t0``: the stamp [s] of the episode's first observation, from which
    ``start_delay`` counts (None until the first tick)."""

    def __init__(self, autostart: bool, start_delay: float) -> None:
        self.autostart = autostart
        self.start_delay = start_delay
        self.requested = False
        self.episode_t0: float | None = None

    def new_episode(self, t0: float) -> None:
        """A sim reset: a pending request is dropped.  The episode began with the observation
        stamped ``t0`` (the sim's first tick after its reset): the start delay counts from it,
        not from the first tick the node answers (held FAULT answers or a late set could make
        that a few ticks later: the walk started 45 ms late)."""
        self.requested = False
        self.episode_t0 = t0

    def request(self, has_plan: bool, sensors_fresh: bool, fault_reason: str, state: str,
                now: float) -> tuple[bool, str]:
        """A start request at ``now`` [s]: :func:`start_answer`; a success is taken by the next tick."""
        ok, message = start_answer(has_plan, sensors_fresh, fault_reason, state, now, self.episode_t0,
                                   self.start_delay)
        if ok:
            self.requested = True
        return ok, message

    def at_tick(self, t: float, ctrl: Any, target: Any, monitor: Any) -> tuple[bool, str] | None:
        """At the tick ``t`` [s] (``ctrl``: the controller, ``target``: the plan the node wants,
        ``monitor``: the step monitor, reset at a start): the walk starts now if due (plan time
        0 = ``t``); (started, the log line) when it was due, else None."""
        autostart = autostart_now(self.autostart, ctrl.state, ctrl.reference, target)
        if self.episode_t0 is None:
            self.episode_t0 = t
        due = start_due(t, self.episode_t0, self.start_delay, ctrl.approach_remaining)
        if not ((self.requested or autostart) and due):
            return None
        self.requested = False
        try:
            ctrl.start(t)  # plan time 0 = this tick
        except ControllerError as err:
            return False, f"start refused: {err}"
        monitor.reset()
        return True, f"{'autostart' if autostart else 'start'}: walking from t = {t:.3f} s"
