"""When a ``/heeltoe_sim/push`` is applied, ROS-free: the sim node's push schedule.

A push (a force on base_link's COM for ``push_duration``, its components in ``odom`` (or an empty
frame) or ``base_link``, the latter rotated by the trunk orientation at the tick it starts) is
applied from the first control tick ``t_k >= stamp`` on: a push stamped in the future waits for
that sim time (tick-exact whenever it arrives before it; a stamp on the tick grid starts exactly
there); stamp zero or in the past = the next tick (a scheduled push received after its tick
was stepped is applied at once and counted as ``late``); a stamp more than ``MAX_PUSH_LEAD``
(1 h) ahead of sim time is taken as wall-clock stamped and applied at once.  A reset drops the
pushes still pending.

Not thread-safe by itself: the node calls :meth:`PushSchedule.add` and :meth:`PushSchedule.take_due`
under its hand-over condition variable."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from heeltoe_model.rotations import rotation_matrix_from_quat
from heeltoe_msgs_py.contract import FRAME_BASE, FRAME_ODOM

MAX_PUSH_LEAD = 3600.0  # [s] a push stamped further ahead of sim time is taken as wall-clock stamped: now
Push = tuple[int, np.ndarray, str]  # (due stamp [ns], force [N], frame)


def frame_error(frame: str) -> str | None:
    """Why a push's ``frame_id`` is refused, or None."""
    if frame not in ("", FRAME_ODOM, FRAME_BASE):
        return f"push frame_id '{frame}' must be '{FRAME_ODOM}', '{FRAME_BASE}' or empty"
    return None


class PushSchedule:
    """The pending pushes, by arrival, and the counters (applied, late, refused)."""

    def __init__(self) -> None:
        self.pending: list[Push] = []
        self.applied = 0
        self.late = 0  # scheduled (stamp > 0) but received after their tick had been stepped
        self.refused = 0

    def add(self, stamp_ns: int, force: np.ndarray, frame: str, sim_ns: int) -> str | None:
        """Schedule a push stamped ``stamp_ns`` received at sim time ``sim_ns`` (the tick awaited);
        the warning to log when its stamp is taken as wall-clock, else None."""
        warning = None
        if stamp_ns > sim_ns + int(MAX_PUSH_LEAD * 1e9):
            warning = (f"/heeltoe_sim/push stamped {stamp_ns * 1e-9:.3f} s, more than {MAX_PUSH_LEAD:g} s after sim "
                       f"time {sim_ns * 1e-9:.3f} s (a wall-clock stamp?): applied now")
            stamp_ns = 0
        self.pending.append((stamp_ns, force, frame))
        return warning

    def take_due(self, tick_ns: int) -> list[Push]:
        """The pushes due at the tick ``tick_ns`` (stamped at or before it: zero or past = now), in
        order of arrival; the rest waits for its tick."""
        due = [ps for ps in self.pending if ps[0] <= tick_ns]
        self.pending = [ps for ps in self.pending if ps[0] > tick_ns]
        return due

    def forces(self, due: list[Push], prev_tick_ns: int, orientation_xyzw: np.ndarray, t: float,
               warn: Callable[[str], object]) -> list[np.ndarray]:
        """The forces in odom [N] of the ``due`` pushes at the tick ``t`` [s] (trunk orientation
        ``orientation_xyzw``; ``prev_tick_ns``: the tick stepped last), counted as applied; a late
        one is counted and ``warn``-ed."""
        out = []
        for due_ns, force, frame in due:
            if 0 < due_ns <= prev_tick_ns:
                self.late += 1
                warn(f"/heeltoe_sim/push for t = {due_ns * 1e-9:.3f} s arrived late: applied at t = {t:.3f} s")
            if frame == FRAME_BASE:
                force = rotation_matrix_from_quat(orientation_xyzw) @ force
            out.append(force)
            self.applied += 1
        return out
