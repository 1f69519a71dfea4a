"""Real-time pacing of the sim's stepping loop, ROS-free: sim time advances at ``factor`` x the
wall clock (``time.monotonic``); a loop that falls behind by more than ``RESYNC_LAG`` re-anchors
instead of bursting to catch up."""

from __future__ import annotations

import threading
import time

RESYNC_LAG = 0.25  # [s] wall: a pacer that falls behind by more re-anchors instead of bursting


class Pacer:
    """Sleeps so that sim time advances at ``factor`` x the wall clock (interruptible by ``stop``)."""

    def __init__(self, stop: threading.Event) -> None:
        self._stop = stop
        self._anchor: tuple[float, float, float] | None = None  # (wall, sim, factor)

    def reset(self) -> None:
        self._anchor = None

    def wait_until(self, t_sim: float, factor: float) -> None:
        now = time.monotonic()
        if self._anchor is None or self._anchor[2] != factor:
            self._anchor = (now, t_sim, factor)
            return
        wall0, sim0, _ = self._anchor
        target = wall0 + (t_sim - sim0) / factor
        if target > now:
            self._stop.wait(target - now)
        elif now - target > RESYNC_LAG:
            self._anchor = (now, t_sim, factor)
