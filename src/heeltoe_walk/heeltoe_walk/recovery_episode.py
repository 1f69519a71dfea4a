"""In-process push recovery by stepping (issue #15): :func:`heeltoe_walk.episode.in_process_walk`
plus the nodes' step adjustment path, no ROS -- for experiments on why a push is (not) recovered.

After every tick the controller's step watch (:class:`heeltoe_controller.step_request.StepWatch`,
as the controller node runs it) may ask for a moved footstep; the request is planned by
:func:`heeltoe_planner.step_adjust.recovery_update` (as the planner node does) and offered to
the controller (:mod:`heeltoe_controller.splice`) ``delay`` s of sim time after the request
(the node's planning latency; the node drops an update whose splice is less than
``RECOVERY_MARGIN`` ahead when it is planned: so does this loop).  ``step_adjustment`` off also
turns ``swing_fade_max_rate`` off, as the controller node does.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Any

import numpy as np

from heeltoe_controller.reference import ReferenceTrajectory
from heeltoe_controller.splice import SpliceRefused, SpliceStats, offer, prepare_update
from heeltoe_controller.step_adjust import MAX_ADJUSTMENT, StepAdjustConfig, StepMonitor
from heeltoe_controller.step_request import StepWatch, request_message
from heeltoe_model.kinematics import RobotKinematics
from heeltoe_model.robot import load_robot
from heeltoe_model.walk_params import PlanningError, WalkParams
from heeltoe_msgs_py.types import Observation
from heeltoe_planner.plan import make_plan
from heeltoe_planner.step_adjust import RECOVERY_MARGIN, recovery_update
from heeltoe_walk.episode import TAIL_S, EpisodeResult, Push, in_process_walk

DELAY = 0.05  # [s] sim time from a request to its update being offered (planner latency)


@dataclass(frozen=True)
class RecoveryResult:
    """One push-recovery walk: the episode, every request / offer (``events``), the number of
    splices applied and the final plan's goal (its last trunk position, x y [m])."""

    episode: EpisodeResult
    events: list[dict[str, Any]]
    splices_applied: int
    goal: list[float]

    @property
    def figures(self) -> dict[str, Any]:
        """The episode's figures with ``events``, ``splices_applied`` and ``goal`` (JSON-ready)."""
        return {**self.episode.figures, "events": self.events, "splices_applied": self.splices_applied,
                "goal": self.goal}


class _StepAdjustment:
    """The step watch -> recovery plan -> splice path of the nodes, as the episode's two hooks."""

    def __init__(self, plan: Any, robot: Any, kin: Any, watch: StepWatch, delay: float, verbose: bool) -> None:
        self.plan, self.robot, self.kin, self.watch = plan, robot, kin, watch
        self.delay, self.verbose = delay, verbose
        self.stats = SpliceStats()
        self.pending: tuple[float, Any] | None = None
        self.seq = 0
        self.log: list[dict[str, Any]] = []

    def tick_hook(self, ctrl: Any, t: float) -> None:
        """Offer the pending update once its planning latency has passed."""
        pend = self.pending
        if pend is not None and t + 1e-9 >= pend[0]:
            self.pending = None
            upd = pend[1]
            ok = offer(ctrl, upd, self.stats)
            self.log.append({"t": round(t, 3), "offer": upd.seq, "applied": ok,
                             "reason": self.stats.last_reason if not ok else ""})

    def post_hook(self, ctrl: Any, obs: Observation, out: Any, t: float) -> None:
        """The step watch's request (if any), planned and prepared for the splice."""
        req = self.watch.update(ctrl, obs.base_linear_velocity, out, t)
        if req is None:
            return
        entry: dict[str, Any] = {"t": round(t, 3), "plan_t": round(req.t, 3), "msg": request_message(req)}
        self.log.append(entry)
        if self.verbose:
            print(f"[{t:.3f}] {entry['msg']}", file=sys.stderr)
        tau = req.t + self.delay
        try:
            new = recovery_update(self.plan, tau, req.displacement, self.robot, kinematics=self.kin)
        except PlanningError as err:
            entry["planning_error"] = str(err)
            return
        except Exception as err:  # noqa: BLE001
            entry["planning_error"] = f"{type(err).__name__}: {err}"
            return
        ts = float(new.summary["splice_time_s"])
        entry["splice_t"] = ts
        entry["footstep"] = [round(float(v), 4) if not isinstance(v, str) else v for v in new.summary["recovery_footstep"]]
        if ts < tau + RECOVERY_MARGIN:
            entry["late"] = True
            return
        self.seq += 1
        try:
            upd = prepare_update(ctrl, ReferenceTrajectory.from_plan(new, self.robot, self.kin), ts, seq=self.seq)
        except SpliceRefused as err:
            entry["refused"] = str(err)
            return
        self.plan = new
        self.pending = (t + self.delay, upd)


def recovery_walk(push: Push | None, steps: int = 4, enabled: bool = True, delay: float = DELAY,
                  ctrl_kw: dict[str, Any] | None = None, verbose: bool = False,
                  max_adjustment: float | None = None, tail: float = TAIL_S) -> RecoveryResult:
    """A ``steps``-step table 7.1 walk pushed by ``push`` (or not), with step adjustment
    ``enabled`` or not, requests offered ``delay`` [s] after they are made."""
    robot = load_robot()
    kin = RobotKinematics(robot)
    plan = make_plan(WalkParams(n_steps=steps), robot, kinematics=kin)
    kw = dict(ctrl_kw or {})
    if not enabled:
        kw["swing_fade_max_rate"] = 0.0  # as the controller node: part of step adjustment
    max_adjustment = MAX_ADJUSTMENT if max_adjustment is None else max_adjustment
    watch = StepWatch(StepMonitor(robot, StepAdjustConfig(enabled=enabled, max_adjustment=max_adjustment)))
    sa = _StepAdjustment(plan, robot, kin, watch, delay, verbose)
    ep = in_process_walk(plan, kw, pushes=[push] if push else [], tick_hook=sa.tick_hook, post_hook=sa.post_hook,
                         tail=tail)
    goal = [round(float(v), 4) for v in np.asarray(sa.plan.trunk_pos[-1, :2])]
    return RecoveryResult(episode=ep, events=sa.log, splices_applied=sa.stats.applied, goal=goal)
