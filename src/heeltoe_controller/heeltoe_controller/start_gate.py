"""When the controller node starts a walk, ROS-free: the answer of ``/heeltoe_controller/start``
(std_srvs/Trigger) and the tick a requested start (or ``autostart``) takes effect at.

A start succeeds with a plan, fresh sensors and the state IDLE or DONE; the walk starts at the
first tick at or after ``start_delay`` [s] past the episode's first tick and once the IDLE
approach to the plan's first pose is complete (plan time 0 = that tick's stamp)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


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
