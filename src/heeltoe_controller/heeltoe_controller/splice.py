"""Plan updates while walking (issue #14 receding horizon): splice a continuation in at a tick.

The planner continues a committed plan at a step boundary t_s
(:func:`heeltoe_planner.continuation.continue_plan`): the update's samples up to t_s are the
running plan's, its trunk and joints continuous in position and velocity there.  The controller
takes such an update while WALKING in two halves:

* :func:`prepare_update` (off the control tick, e.g. on the node's plan thread): the update's
  :class:`~heeltoe_controller.controller.Prepared` (control grid, ε, gains -- the same config),
  and the check that it **agrees** with the running plan on every control tick up to the splice
  tick ``k_s = round(t_s / Δt)``: joints, trunk position and reference ZMP within ``tolerance``
  (an update that disagrees is refused: it is not a continuation of what runs);
* :func:`apply_update` (in the control thread, between two ticks): refused as **late** unless
  the splice tick is at least ``min_lead_ticks`` after the next tick the controller answers (the
  command answering tick k is the plan's k+1, so with the default 1 every commanded sample up to
  k_s is common to both plans); refused if the running plan changed since the update was
  prepared (a newer update took over) or the controller no longer walks; otherwise the grid is
  swapped at once (:meth:`PreviewController.splice_reference`) keeping the walk's time origin,
  the preview law's state (X, u, the ZMP integral) and the walk aids' states -- the preview
  window of the next tick already reads the new plan's future Δε, so the horizon stays full.

A refused update changes nothing: the robot walks on with the plan it has (a late plan never
makes it fall).  :class:`SpliceStats` counts updates (received, applied, late, refused) for
``/diagnostics`` and names the sequence number of the plan that runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from heeltoe_controller.controller import PreviewController
from heeltoe_controller.controller_config import WALKING, ControllerError
from heeltoe_controller.plan_preparation import Prepared
from heeltoe_controller.reference import ReferenceGrid, ReferenceTrajectory

SPLICE_TOLERANCE = 1e-6  # [rad, m] largest disagreement of an update with the running plan up to the splice
MIN_LEAD_TICKS = 1  # the splice tick must be at least this many ticks after the next tick answered

LATE, REFUSED = "late", "refused"


class SpliceRefused(ControllerError):
    """An update the controller does not take; ``kind`` is ``"late"`` or ``"refused"``."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


@dataclass(frozen=True)
class PlanUpdate:
    """A checked update (:func:`prepare_update`): ``prepared`` for the new reference, the running
    reference ``base`` it continues, the splice time [s] / tick, its sequence number, and the
    largest disagreement with ``base`` up to the splice [rad or m]."""

    prepared: Prepared
    base: ReferenceTrajectory
    splice_time: float
    splice_tick: int
    seq: int
    mismatch: float


@dataclass
class SpliceStats:
    """Counters of plan updates (diagnostics): received, applied, late, refused (disagreeing,
    superseded, not walking, malformed); the last reason; the sequence number of the plan that
    runs (-1: none said) and the splice tick of the last applied update."""

    received: int = 0
    applied: int = 0
    late: int = 0
    refused: int = 0
    last_reason: str = ""
    running_seq: int = -1
    last_splice_tick: int = -1

    def count(self, err: SpliceRefused) -> None:
        if err.kind == LATE:
            self.late += 1
        else:
            self.refused += 1
        self.last_reason = str(err)


def mismatch(old: ReferenceGrid, new: ReferenceGrid, k_s: int) -> tuple[float, str, int]:
    """(largest |new - old|, the field, the tick) over ticks 0..k_s of q [rad], trunk position
    [m] and reference ZMP [m]."""
    worst = (0.0, "", -1)
    n = k_s + 1
    for name in ("q", "trunk_pos", "zmp"):
        a, b = getattr(old, name)[:n], getattr(new, name)[:n]
        d = np.max(np.abs(a - b).reshape(n, -1), axis=1)
        k = int(np.argmax(d))
        if d[k] > worst[0]:
            worst = (float(d[k]), name, k)
    return worst


def prepare_update(
    ctrl: PreviewController,
    reference: ReferenceTrajectory,
    splice_time: float,
    *,
    seq: int = 0,
    tolerance: float = SPLICE_TOLERANCE,
) -> PlanUpdate:
    """Check and prepare an update off the tick (module docstring); raises :class:`SpliceRefused`
    (kind ``refused``) naming the value and the limit, or ControllerError for a reference the
    controller can't take at all (e.g. a trunk model that contradicts ``plan_zmp_model``)."""
    base = ctrl.reference
    if base is None:
        raise SpliceRefused(REFUSED, "no running plan to splice into (take the plan as a new reference)")
    if not isinstance(reference, ReferenceTrajectory):
        raise SpliceRefused(REFUSED, f"reference must be a ReferenceTrajectory, got {type(reference).__name__}")
    if not (isinstance(splice_time, (int, float)) and math.isfinite(splice_time)):
        raise SpliceRefused(REFUSED, f"splice time {splice_time!r} must be a finite number")
    hi = min(base.t_end, reference.t_end)
    if not (0.0 < splice_time < hi):
        raise SpliceRefused(REFUSED, f"splice time {splice_time:.4f} s must lie inside both plans (0, {hi:.4f}) s")
    cfg = ctrl.config
    prepared = ctrl.prepare(cfg, reference)
    k_s = int(round(splice_time / cfg.dt))
    old_grid = ctrl.prepared.grid
    assert old_grid is not None and prepared.grid is not None
    worst, name, k = mismatch(old_grid, prepared.grid, k_s)
    if worst > tolerance:
        raise SpliceRefused(
            REFUSED,
            f"update {seq} disagrees with the running plan before its splice time {splice_time:.3f} s: "
            f"{name} differs by {worst:.3g} at t = {k * cfg.dt:.3f} s (tolerance {tolerance:g})",
        )
    return PlanUpdate(prepared, base, float(splice_time), k_s, int(seq), worst)


def apply_update(ctrl: PreviewController, update: PlanUpdate, *, min_lead_ticks: int = MIN_LEAD_TICKS) -> None:
    """Swap ``update`` in between two ticks, or raise :class:`SpliceRefused` (``late`` or
    ``refused``) and change nothing (module docstring)."""
    if ctrl.reference is not update.base:
        raise SpliceRefused(REFUSED, f"update {update.seq} continues a plan that no longer runs (superseded)")
    if ctrl.state != WALKING:
        raise SpliceRefused(REFUSED, f"update {update.seq} refused while {ctrl.state} (a splice needs a running walk)")
    if update.prepared.config != ctrl.config:
        raise SpliceRefused(REFUSED, f"update {update.seq} was prepared for another controller config")
    nxt = ctrl.next_tick
    if update.splice_tick < nxt + min_lead_ticks:
        raise SpliceRefused(
            LATE,
            f"update {update.seq} is late: its splice tick {update.splice_tick} (t = {update.splice_time:.3f} s) is "
            f"not at least {min_lead_ticks} tick(s) after the next tick {nxt}",
        )
    ctrl.splice_reference(update.prepared)


def offer(
    ctrl: PreviewController, update: PlanUpdate, stats: SpliceStats, *, min_lead_ticks: int = MIN_LEAD_TICKS
) -> bool:
    """:func:`apply_update` with the counting: True if the update now runs."""
    stats.received += 1
    try:
        apply_update(ctrl, update, min_lead_ticks=min_lead_ticks)
    except SpliceRefused as err:
        stats.count(err)
        return False
    stats.applied += 1
    stats.running_seq = update.seq
    stats.last_splice_tick = update.splice_tick
    return True


__all__ = [
    "LATE",
    "MIN_LEAD_TICKS",
    "PlanUpdate",
    "REFUSED",
    "SPLICE_TOLERANCE",
    "SpliceRefused",
    "SpliceStats",
    "apply_update",
    "mismatch",
    "offer",
    "prepare_update",
]
