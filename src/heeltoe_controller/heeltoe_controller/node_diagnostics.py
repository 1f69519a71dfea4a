"""The controller node's ``/diagnostics``, ROS-free: its counters (:class:`NodeCounters`) and the
key/value list of one status as a pure function of the controller's state and those counters."""

from __future__ import annotations

import collections
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from heeltoe_controller.controller import PreviewController
from heeltoe_controller.reference import ReferenceTrajectory
from heeltoe_controller.splice import SpliceStats
from heeltoe_controller.step_adjust import StepMonitor
from heeltoe_msgs_py import diagnostics as dg

TICK_WINDOW = 2000  # tick compute times kept for p50/p99


@dataclass
class NodeCounters:
    """What the node counts and remembers for its diagnostics (all but the core's own stats)."""

    topics: tuple[str, ...] = ()  # topics whose dropped (malformed) messages are counted
    ticks: int = 0
    missed: int = 0  # observation ticks skipped between answered ones
    time_resets: int = 0
    plans_taken: int = 0
    plans_refused: int = 0
    plans_rejected: int = 0  # plans that could not be used at all
    plan_error: str = ""
    fault_reason: str = ""
    last_error: np.ndarray | None = None  # ZMP error of the last tick [m]
    tick_us: collections.deque[float] = field(default_factory=lambda: collections.deque(maxlen=TICK_WINDOW))
    est_us: collections.deque[float] = field(default_factory=lambda: collections.deque(maxlen=TICK_WINDOW))
    dropped: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.dropped = {name: 0 for name in self.topics}


def plan_status(ctrl: PreviewController, plan_error: str, target: ReferenceTrajectory | None) -> str:
    """``plan_status``: the last plan error, else why a pending new plan is refused, else "ok"."""
    if plan_error:
        return plan_error
    if target is not None and target is not ctrl.reference and (refusal := ctrl.reference_refusal()) is not None:
        return f"new plan refused {refusal}"
    return "ok"


def diagnostic_values(
    ctrl: PreviewController,
    n: NodeCounters,
    splice: SpliceStats,
    monitor: StepMonitor,
    lockstep: Any,
    target: ReferenceTrajectory | None,
) -> dict[str, object]:
    """The key/value pairs of the node's status, in publication order (``lockstep``: the node's
    :class:`heeltoe_msgs_py.lockstep.ControllerLockstep`; ``target``: the plan the node wants run)."""
    st = ctrl.stats
    state = ctrl.state
    ticks = np.array(n.tick_us) if n.tick_us else np.zeros(1)
    g = ctrl.gains
    ref = ctrl.reference
    last = monitor.last
    values: dict[str, object] = {
        dg.STATE: state,
        "walk_start_s": "n/a" if ctrl.walk_start is None else f"{ctrl.walk_start:.6f}",
        dg.REASON: (n.fault_reason or st.last_reason) if state in ("FAULT", "FALLEN") else "",
        "last_fault": st.last_reason,
        "ticks": n.ticks,
        "missed_ticks": n.missed,
        "tick_us_p50": f"{np.percentile(ticks, 50):.1f}",
        "tick_us_p99": f"{np.percentile(ticks, 99):.1f}",
        "estimator_us_p50": f"{np.percentile(np.array(n.est_us), 50):.1f}" if n.est_us else "n/a",
        "zmp_error_x": "undefined" if n.last_error is None else f"{n.last_error[0]:.5f}",
        "zmp_error_y": "undefined" if n.last_error is None else f"{n.last_error[1]:.5f}",
        "zmp_undefined": st.zmp_undefined,
        "invalid_observations": st.invalid_observations,
        "ik_saturations": st.ik_saturations,
        "rate_hz": ctrl.config.rate_hz,
        "preview_time": ctrl.config.preview_time,
        "preview_steps": g.preview_steps,
        "zmp_weight": g.zmp_weight,
        "jerk_weight": g.jerk_weight,
        "K_s": f"{g.K_s:.6g}",
        "gain_synthesis_ms": f"{ctrl.prepared.synthesis_ms:.3f}",
        dg.PLAN_SAMPLES: 0 if ref is None else ref.t.size,
        "plans_taken": n.plans_taken,
        "plans_refused": n.plans_refused,
        "plans_rejected": n.plans_rejected,
        "plan_seq": "n/a" if ref is None or ref.plan_seq is None else ref.plan_seq,
        "plan_updates_received": splice.received,
        "plan_updates_applied": splice.applied,
        "plan_updates_late": splice.late,
        "plan_updates_refused": splice.refused,
        "last_update_refusal": splice.last_reason,
        "step_requests": monitor.requests,
        "last_step_request": "" if last is None else (
            f"t={last.t:.3f} d={last.displacement[0]:+.3f},{last.displacement[1]:+.3f}"),
        dg.TIME_RESETS: n.time_resets,
        "duplicate_observations": lockstep.duplicates,
        "stale_observations": lockstep.stale,
        dg.PLAN_PENDING: target is not None and target is not ref,
        "plan_status": plan_status(ctrl, n.plan_error, target),
    }
    for name, count in n.dropped.items():
        values[f"dropped {name}"] = count
    return values


def diagnostic_level(values: dict[str, object], has_sensors: bool, has_plan: bool) -> tuple[str, str]:
    """The status' level ("ok", "warn" or "error") and message for ``values``
    (:func:`diagnostic_values`)."""
    state = str(values[dg.STATE])
    if state in ("FAULT", "FALLEN"):
        return "error", f"{state}: {values[dg.REASON]}"
    if not has_sensors:
        return "warn", f"{state}: waiting for sensors"
    if not has_plan:
        return "warn", f"{state}: no plan"
    return "ok", f"{state}"
