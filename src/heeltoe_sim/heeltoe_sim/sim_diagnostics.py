"""The sim node's ``/diagnostics``, ROS-free: when a status is due (on every change of what it
says, else every ``DIAG_PERIOD`` of wall time), the achieved real-time factor, and the key/value
list of one status as a pure function of the node's state."""

from __future__ import annotations

import math
from typing import Any

from heeltoe_msgs_py import diagnostics as dg

DIAG_PERIOD = 1.0  # [s] wall
RTF_WINDOW = 0.2  # [s] wall: the achieved real-time factor is measured over windows at least this long


class DiagnosticsClock:
    """Change detection, the period and the achieved real-time factor (wall times [s] passed in)."""

    def __init__(self, now: float) -> None:
        self.key: tuple[object, ...] | None = None
        self.wall = -math.inf
        self.rtf_window = (now, 0.0)  # (wall, sim time) at the window's start
        self.achieved_rtf = float("nan")

    def due(self, key: tuple[object, ...], now: float) -> bool:
        """Whether a status with ``key`` (what it says) is due at ``now``."""
        return key != self.key or now - self.wall >= DIAG_PERIOD

    def measure(self, now: float, t: float) -> float:
        """The achieved real-time factor at sim time ``t`` [s] (updated once a window is over)."""
        wall0, sim0 = self.rtf_window
        if now - wall0 > RTF_WINDOW:
            self.achieved_rtf = (t - sim0) / (now - wall0) if t >= sim0 else float("nan")
            self.rtf_window = (now, t)
        return self.achieved_rtf

    def published(self, key: tuple[object, ...], now: float) -> None:
        self.key = key
        self.wall = now


def diagnostic_values(*, lockstep: bool, presence: Any, t: float, ticks: int, achieved_rtf: float,
                      real_time_factor: float, resends: int, episode: str, pushes: Any,
                      resets: int, backend: Any, pending_rebuild: bool, realism: Any,
                      refused: int, last_refusal: str, stale: int) -> dict[str, object]:
    """The key/value pairs of the sim's status, in publication order (``presence``:
    :class:`heeltoe_sim.controller_presence.ControllerPresence`, ``pushes``:
    :class:`heeltoe_sim.push_schedule.PushSchedule`, ``backend``: its rates, ``realism``:
    :class:`heeltoe_sim.realism_params.Realism`; ``refused``, ``last_refusal``, ``stale``: the
    command counters, read under the node's lock)."""
    return {
        "mode": "lockstep" if lockstep else "real_time",
        dg.CONTROLLER: presence.state,
        dg.HOLDING: presence.holding,
        "sim_time": f"{t:.3f}",
        dg.TICKS: ticks,
        "achieved_real_time_factor": f"{achieved_rtf:.3f}",
        "real_time_factor": real_time_factor,
        "refused_commands": refused,
        "last_refusal": last_refusal,
        "stale_commands": stale,
        dg.LOCKSTEP_TIMEOUTS: presence.timeouts,
        "lockstep_resends": resends,
        "episode": episode,
        "pushes": pushes.applied,
        "pushes_pending": len(pushes.pending),
        dg.LATE_PUSHES: pushes.late,
        "refused_pushes": pushes.refused,
        "resets": resets,
        "physics_rate_hz": backend.physics_rate_hz,
        "control_rate_hz": backend.control_rate_hz,
        "pending_rebuild": pending_rebuild,
        "physics_engine": realism.engine,
        "sensors": "ideal" if realism.sensors.ideal else "modelled",
    }
