r"""Online walking (issue #14): commands -> receding-horizon plan updates, ROS-free.

:class:`RecedingHorizon` is what the planner node runs on its worker thread (never in a tick):

* **from rest** (:meth:`RecedingHorizon.from_rest`): a non-zero velocity command ``(v_x, v_y,
  ω_z)`` starts a walk -- ``horizon_steps`` footsteps of :func:`heeltoe_planner.commands.
  velocity_footsteps` from the stand pose, then the steps to rest (the thesis' start and end
  phases); a zero command plans nothing;
* **while walking** (:meth:`RecedingHorizon.update`): at plan time τ of the committed plan (the
  one the controller runs), the first step boundary t_s >= τ + ``lead_time``
  (:func:`heeltoe_planner.continuation.splice_step_at`) is where the update takes over; its new
  footsteps are ``horizon_steps`` steps of the command then to rest (a zero command: only the
  steps to rest, the feet side by side), or the steps to a goal pose, or -- for the fixed walk
  of the parameters -- the rest of its ``n_steps`` with the new step length; the plan is
  :func:`heeltoe_planner.continuation.continue_plan`.  Every update ends at rest, so if no
  further update comes (a stale command, a planner that stops) the robot finishes its steps and
  stands.

:meth:`RecedingHorizon.due` says when the node should plan an update: the command changed
(beyond ``COMMAND_TOLERANCE``), a goal or parameter change is pending, or the walk has passed
the splice point of the last update (one new step each step: the horizon recedes).

:meth:`RecedingHorizon.in_time` is checked when an update is planned: if the walk came within
``SPLICE_MARGIN`` of its splice point while it was planned (a slow plan, a loaded machine), it
is not published -- the controller would refuse it as late -- and the node plans it again for
the next step boundary.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from heeltoe_model.footstep import RIGHT
from heeltoe_model.robot import RobotParams
from heeltoe_model.walk_params import PlanningError, WalkParams
from heeltoe_planner.plan import Plan

HORIZON_STEPS = 3  # default footsteps of the command planned ahead (then the steps to rest)
LEAD_TIME = 0.5  # [s] default: the splice point is at least this far ahead of the walk's plan time
SPLICE_MARGIN = 0.25  # [s] an update whose splice is nearer than this when it is planned is not sent
COMMAND_TOLERANCE = 1e-3  # [m/s, rad/s] a command change below this does not replan


def is_zero(cmd: Sequence[float]) -> bool:
    return all(abs(float(v)) <= COMMAND_TOLERANCE for v in cmd)


def _close(a: Sequence[float] | None, b: Sequence[float] | None) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return all(abs(float(x) - float(y)) <= COMMAND_TOLERANCE for x, y in zip(a, b))


@dataclass(frozen=True)
class Intent:
    """What a plan was made for: a velocity command, a goal pose, or the fixed walk of the
    parameters (``kind`` 'cmd' | 'goal' | 'params'), with the parameters it used."""

    kind: str
    value: tuple[float, float, float] | None
    params: WalkParams

    def same(self, other: Intent | None) -> bool:
        return other is not None and self.kind == other.kind and _close(self.value, other.value) and self.params == other.params


def straight_continuation(committed: Plan, k: int, params: WalkParams) -> list[Any]:
    """The rest of the fixed walk (eq. 3.1-3.3) after step k with the new parameters: each step
    ``step_length`` ahead of the other foot, along the committed walk's heading, until ``n_steps``
    steps are taken in all (at least one more), the last one closing beside the other foot."""
    from heeltoe_model.footstep import LEFT, Footstep
    from heeltoe_planner.continuation import feet_after

    feet, side = feet_after(committed, k)
    other = LEFT if side == RIGHT else RIGHT
    yaw = feet[other].yaw
    c, s = math.cos(yaw), math.sin(yaw)
    mid = (0.5 * (feet[LEFT].x + feet[RIGHT].x), 0.5 * (feet[LEFT].y + feet[RIGHT].y))
    along = c * (feet[other].x - mid[0]) + s * (feet[other].y - mid[1])
    x = c * mid[0] + s * mid[1] + along  # the front foot's distance along the heading
    n_left = max(1, int(params.n_steps) - k)
    out = []
    for j in range(n_left):
        if j < n_left - 1:
            x += params.step_length
        sg = 1.0 if side == LEFT else -1.0
        lat = sg * 0.5 * params.step_width
        y0 = -s * mid[0] + c * mid[1]
        out.append(Footstep(c * x - s * (y0 + lat), s * x + c * (y0 + lat), yaw, side))
        side = LEFT if side == RIGHT else RIGHT
    return out


class RecedingHorizon:
    """See the module docstring.  ``plan_kw``: options for the footstep planner (max_foot_pitch,
    swing_height, whole_body_iterations)."""

    def __init__(
        self,
        robot: RobotParams,
        *,
        horizon_steps: int = HORIZON_STEPS,
        lead_time: float = LEAD_TIME,
        kinematics: Any = None,
        plan_kw: dict[str, Any] | None = None,
    ) -> None:
        if isinstance(horizon_steps, bool) or not isinstance(horizon_steps, int) or not 1 <= horizon_steps <= 20:
            raise PlanningError(f"horizon_steps = {horizon_steps!r} must be an integer in [1, 20]")
        if not (math.isfinite(lead_time) and 0.0 <= lead_time <= 10.0):
            raise PlanningError(f"lead_time = {lead_time} s must be in [0, 10] s")
        self.robot = robot
        self.horizon_steps = horizon_steps
        self.lead_time = float(lead_time)
        self.kinematics = kinematics
        self.plan_kw = dict(plan_kw or {})

    # ---- from rest -------------------------------------------------------------------------
    def from_rest(self, cmd: Sequence[float], params: WalkParams) -> Plan | None:
        """The walk a velocity command starts from the stand pose (None for a zero command)."""
        from heeltoe_planner.commands import velocity_footsteps
        from heeltoe_planner.turning import plan_footsteps, stand_feet

        if is_zero(cmd):
            return None
        steps = velocity_footsteps(stand_feet(params), RIGHT, cmd, params, self.horizon_steps, then_rest=True, robot=self.robot)
        if not steps:
            return None
        return plan_footsteps(steps, params, self.robot, kinematics=self.kinematics, **self._footstep_kw())

    # ---- while walking -----------------------------------------------------------------------
    def splice_point(self, committed: Plan, tau: float) -> tuple[int, float] | None:
        from heeltoe_planner.continuation import splice_step_at

        return splice_step_at(committed, tau, self.lead_time)

    @staticmethod
    def in_time(update: Plan, tau_now: float, margin: float = SPLICE_MARGIN) -> bool:
        """Whether ``update`` (a plan from :meth:`update`) still splices at least ``margin`` ahead
        of the walk's plan time ``tau_now`` (module docstring); a plan from rest always is."""
        splice = update.summary.get("splice_time_s")
        return splice is None or float(splice) - float(tau_now) >= margin

    def update(self, committed: Plan, tau: float, intent: Intent) -> Plan | None:
        """The update continuing ``committed`` at its first splice point after τ + lead_time for
        ``intent``; None if no step boundary is left (the walk is closing) or a zero command finds
        the committed plan already coming to rest there.  Raises PlanningError (infeasible)."""
        from heeltoe_planner.commands import rest_footsteps
        from heeltoe_planner.continuation import committed_footsteps, continuation_footsteps, continue_plan, feet_after

        point = self.splice_point(committed, tau)
        if point is None:
            return None
        k, _ = point
        params = intent.params
        if intent.kind == "goal":
            assert intent.value is not None
            steps = continuation_footsteps(committed, k, params, goal=intent.value, robot=self.robot)
        elif intent.kind == "cmd":
            assert intent.value is not None
            if is_zero(intent.value):
                feet, nxt = feet_after(committed, k)
                steps = rest_footsteps(feet, nxt, params, alternate=True)
                if not steps:
                    steps = [feet[nxt]]  # step in place to close the walk
                if [(f.x, f.y, f.yaw, f.side) for f in steps] == [
                    (f.x, f.y, f.yaw, f.side) for f in committed_footsteps(committed)[k:]
                ]:
                    return None  # it comes to rest there already
            else:
                steps = continuation_footsteps(
                    committed, k, params, cmd=intent.value, n_steps=self.horizon_steps, robot=self.robot
                )
        elif intent.kind == "params":
            steps = straight_continuation(committed, k, params)
        else:
            raise PlanningError(f"intent kind {intent.kind!r} must be 'cmd', 'goal' or 'params'")
        return continue_plan(committed, k, steps, params, kinematics=self.kinematics, **self._footstep_kw())

    def due(self, committed: Plan | None, committed_for: Intent | None, intent: Intent, tau: float | None,
            last_splice: float | None) -> bool:
        """Whether an update should be planned now (module docstring)."""
        if committed is None or tau is None:
            return False
        if not intent.same(committed_for):
            return True
        if intent.kind != "cmd" or intent.value is None or is_zero(intent.value):
            return False  # a goal, the fixed walk, a stop: one update is enough
        return last_splice is None or tau + 1e-9 >= last_splice  # the horizon recedes by a step

    def _footstep_kw(self) -> dict[str, Any]:
        return {k: v for k, v in self.plan_kw.items() if k in ("max_foot_pitch", "swing_height", "whole_body_iterations")}


__all__ = ["COMMAND_TOLERANCE", "HORIZON_STEPS", "Intent", "LEAD_TIME", "RecedingHorizon", "is_zero"]
