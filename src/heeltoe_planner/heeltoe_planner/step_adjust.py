r"""Push recovery by stepping (issue #15), the planner's half, ROS-free: a moved footstep as a plan update.

The controller asks (``/heeltoe_controller/step_request``, :mod:`heeltoe_controller.step_adjust`)
to move the next free footstep by d (odom x, y) [m] at plan time τ.  :func:`recovery_update`
answers with a continuation of the committed plan (:func:`heeltoe_planner.continuation.
continue_plan`) at its first step boundary t_s >= τ + ``lead`` (DS_k: footsteps 1..k and the
running swing stay; the first new footstep k+1 is the moved one); the footsteps after it are
the committed ones (the walk returns to its path, and ends where it was going).

The walk's last footstep (the one that closes the feet at the goal or at rest) is never moved:
there would be no step after it to return to the path (measured: requests late in a walk come
from the controller's pull back to the planned trunk, and moving the closing step made the walk
fall sooner and end 0.3 m short).

The moved footstep (:func:`moved_footstep`), in the frame of the stance foot it leaves from
(footstep k's pose, the other side): (u, v) = planned + Rᵀ d, then

* lateral: σ v ∈ [max(foot_width + FOOT_CLEARANCE, min(σ v_planned, step_width)), step_width +
  max_lateral_step] (σ = +1 for a left foot): the feet never cross nor touch, nor spread beyond
  the planner's limit, and a recovery step does not narrow the stance below ``step_width`` (or
  the planned width if narrower): measured, an inward step made a sideways push worse -- the
  controller's pull back to the planned trunk reverses the lateral error within the next step
  and then finds a narrow stance (quick push map, left 21.25 N s: survived without, fell with);
* forward: |u| <= ``reach`` (default :data:`RECOVERY_REACH`, at least ``step_length``).

A recovery step may be longer than ``step_length``: the plan is checked (and planned) with
``step_length`` raised to what the new steps need, at most ``reach``; the IK and the
whole-body check then say whether the legs reach; if not, the move is halved (at most
``RECOVERY_ATTEMPTS`` plans; then the error is raised: the robot walks on with its plan).  On
table 7.1 (trunk height 0.55 m) a step of 0.65 m plans, 0.68 m does not ("vertical COM
acceleration <= -g"): forward recovery steps are nearly impossible at this trunk height.  The
timeline (step time, DSR) is not changed: continuations keep it.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from heeltoe_model.footstep import LEFT, RIGHT, Footstep
from heeltoe_model.leg_geometry import KinematicsError
from heeltoe_model.robot import RobotParams
from heeltoe_model.walk_params import PlanningError, WalkParams
from heeltoe_planner.plan import Plan

FOOT_CLEARANCE = 0.01  # [m] = heeltoe_planner.turning.FOOT_CLEARANCE
RECOVERY_REACH = 0.8  # [m] default longest recovery step (forward or back, between the sole frames)
RECOVERY_LEAD = 0.1  # [s] a recovery update splices at the first step boundary at least this far ahead
RECOVERY_ATTEMPTS = 3  # an infeasible move is halved, at most this many plans in all
RECOVERY_MARGIN = 0.03  # [s] ... and is sent only if that boundary is still this far ahead once planned


def _in_frame(frame: Footstep, x: float, y: float) -> tuple[float, float]:
    c, s = math.cos(frame.yaw), math.sin(frame.yaw)
    dx, dy = x - frame.x, y - frame.y
    return c * dx + s * dy, -s * dx + c * dy


def moved_footstep(stance: Footstep, planned: Footstep, displacement: Any, params: WalkParams, robot: RobotParams,
                   reach: float = RECOVERY_REACH) -> Footstep:
    """``planned`` moved by ``displacement`` (odom x, y) [m] within the limits of the module
    docstring, relative to ``stance`` (the other foot); the yaw and side are kept."""
    d = np.asarray(displacement, dtype=float).reshape(-1)
    if d.shape != (2,) or not np.all(np.isfinite(d)):
        raise PlanningError(f"step displacement = {displacement!r} must be a finite (x, y) pair [m]")
    if stance.side == planned.side or planned.side not in (LEFT, RIGHT):
        raise PlanningError(f"stance side {stance.side!r} and moved side {planned.side!r} must be the two feet")
    if not (math.isfinite(reach) and reach > 0.0):
        raise PlanningError(f"reach = {reach} m must be finite and > 0")
    u, v = _in_frame(stance, planned.x + d[0], planned.y + d[1])
    sg = 1.0 if planned.side == LEFT else -1.0
    v_planned = sg * _in_frame(stance, planned.x, planned.y)[1]
    w_hi = params.step_width + params.max_lateral_step
    w_lo = min(max(robot.foot_width + FOOT_CLEARANCE, min(v_planned, params.step_width)), w_hi)
    v = sg * min(max(sg * v, w_lo), w_hi)
    r = max(reach, params.step_length)
    u = min(max(u, -r), r)
    c, s = math.cos(stance.yaw), math.sin(stance.yaw)
    return Footstep(stance.x + c * u - s * v, stance.y + s * u + c * v, planned.yaw, planned.side)


def recovery_footsteps(committed: Plan, k: int, displacement: Any, params: WalkParams, robot: RobotParams,
                       reach: float = RECOVERY_REACH) -> tuple[list[Footstep], WalkParams]:
    """The footsteps after step k with the first one moved (module docstring), and the walking
    parameters to check them with (``step_length`` raised to the longest new step, <= reach)."""
    from heeltoe_planner.continuation import committed_footsteps, feet_after

    rest = committed_footsteps(committed)[k:]
    if not rest:
        raise PlanningError(f"no footstep after step {k} to move: the walk is closing")
    if len(rest) == 1:
        raise PlanningError(f"footstep {k + 1} is the walk's last (it closes the feet at the goal): not moved")
    feet, nxt = feet_after(committed, k)
    other = RIGHT if nxt == LEFT else LEFT
    moved = moved_footstep(feet[other], rest[0], displacement, params, robot, reach)
    steps = [moved] + list(rest[1:])
    longest = 0.0
    cur = dict(feet)
    for f in steps:
        st = cur[RIGHT if f.side == LEFT else LEFT]
        longest = max(longest, abs(_in_frame(st, f.x, f.y)[0]))
        cur[f.side] = f
    need = min(max(reach, params.step_length), longest + 1e-9)
    checked = params if need <= params.step_length + 1e-9 else replace(params, step_length=need)
    return steps, checked


def recovery_update(committed: Plan, tau: float, displacement: Any, robot: RobotParams, *, lead: float = RECOVERY_LEAD,
                    reach: float = RECOVERY_REACH, kinematics: Any = None, **plan_kw: Any) -> Plan:
    """The continuation of ``committed`` at its first step boundary >= τ + ``lead`` with the next
    footstep moved by ``displacement`` (module docstring); ``plan_kw``: options of
    :func:`heeltoe_planner.continuation.continue_plan` (max_foot_pitch, swing_height,
    whole_body_iterations).  Raises PlanningError (no boundary left, infeasible step)."""
    from heeltoe_planner.continuation import continue_plan, splice_step_at

    if not math.isfinite(tau):
        raise PlanningError(f"tau = {tau} s must be finite")
    point = splice_step_at(committed, tau, lead)
    if point is None:
        raise PlanningError(f"no step boundary after t = {tau:.3f} s + lead {lead} s: the walk is closing")
    k, _ = point
    d = np.asarray(displacement, dtype=float)
    for attempt in range(RECOVERY_ATTEMPTS):
        steps, checked = recovery_footsteps(committed, k, d, committed.params, robot, reach)
        try:
            plan = continue_plan(committed, k, steps, checked, kinematics=kinematics, **plan_kw)
            break
        except (PlanningError, KinematicsError):
            if attempt == RECOVERY_ATTEMPTS - 1:
                raise
            d = 0.5 * d  # infeasible (beyond the legs' reach): half the move
    summary = dict(plan.summary)
    summary["recovery_step"] = k + 1
    summary["recovery_footstep"] = (float(steps[0].x), float(steps[0].y), float(steps[0].yaw), steps[0].side)
    return replace(plan, summary=summary)


__all__ = ["RECOVERY_LEAD", "RECOVERY_MARGIN", "RECOVERY_REACH", "moved_footstep", "recovery_footsteps", "recovery_update"]
