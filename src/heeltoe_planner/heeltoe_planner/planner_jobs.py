"""What the planner node's worker thread plans, ROS-free: the fixed walk of the parameters, the
walk to a goal pose (:func:`goal_plan`), and an online job (:func:`online_plan`: from rest, a
receding-horizon update, a recovery step; jobs as :class:`heeltoe_planner.online_session.
OnlineSession` makes them), with the planner options of the parameters (:func:`plan_options`)
and the log lines of a published online plan.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from heeltoe_model.footstep import RIGHT
from heeltoe_model.robot import RobotParams
from heeltoe_model.walk_params import PlanningError, WalkParams
from heeltoe_planner.online import Intent, RecedingHorizon
from heeltoe_planner.plan import WHOLE_BODY_ITERATIONS, Plan


def plan_options(extra: Mapping[str, Any], validating: bool = False) -> dict[str, Any]:
    """make_plan's options from the extra parameters (0 pitch / ω: unlimited / the default design;
    ``validating``: without the whole-body passes)."""
    pitch = extra["max_foot_pitch"]
    omega = extra["lateral_omega"]
    out = {
        "max_foot_pitch": pitch if pitch > 0.0 else None,
        "swing_height": extra["swing_height"],
        "lateral_omega": omega if omega > 0.0 else None,
        "rest_correction": bool(extra["rest_correction"]),
    }
    if not validating:
        out["whole_body_iterations"] = int(extra["whole_body_iterations"])
    return out


def check_change(params: WalkParams, extra: Mapping[str, Any], robot: RobotParams, kinematics: Any, ik: Any) -> Plan:
    """The plan that validates a parameter change: complete, analytic IK (``ik``), without the
    whole-body check (~20 ms); raises PlanningError naming the parameter and the limit."""
    from heeltoe_planner.plan import make_plan

    return make_plan(params, robot, whole_body=False, kinematics=kinematics, ik=ik, **plan_options(extra, validating=True))


def footstep_options(extra: Mapping[str, Any]) -> dict[str, Any]:
    """The footstep planner's options (it has its own ZMP design)."""
    opts = plan_options(extra)
    return {"max_foot_pitch": opts["max_foot_pitch"], "swing_height": opts["swing_height"],
            "whole_body_iterations": opts.get("whole_body_iterations", WHOLE_BODY_ITERATIONS)}


def goal_steps(goal: tuple[float, float, float], params: WalkParams, robot: RobotParams,
               feet: dict[str, Any] | None = None) -> list[Any]:
    """The footsteps from ``feet`` (default: the stand pose) to ``goal`` (raises PlanningError
    if there are none)."""
    from heeltoe_planner.commands import goal_footsteps
    from heeltoe_planner.turning import check_footsteps, stand_feet

    start = stand_feet(params) if feet is None else feet
    steps = goal_footsteps(start, RIGHT, goal, params, robot=robot)
    if not steps:
        raise PlanningError(f"goal {goal} is where the robot stands: no step to take")
    check_footsteps(steps, start, params, robot)
    return steps


def checked_goal(frame_id: str, position: tuple[float, float, float], quaternion_xyzw: tuple[float, float, float, float],
                 params: WalkParams, robot: RobotParams, feet: dict[str, Any] | None) -> tuple[float, float, float]:
    """A /goal_pose as (x, y, yaw) in odom, if well-formed and walkable from ``feet`` (raises
    PlanningError with the reason: frame, NaN, non-unit or tilted quaternion, no footsteps)."""
    from heeltoe_planner.commands import goal_from_pose

    goal = goal_from_pose(frame_id, position, quaternion_xyzw)
    goal_steps(goal, params, robot, feet)
    return goal


def goal_plan(goal: tuple[float, float, float], params: WalkParams, extra: Mapping[str, Any], robot: RobotParams,
              kinematics: Any, feet: dict[str, Any] | None) -> Plan:
    """The walk from ``feet`` (None: the stand pose at the odom origin) to ``goal``."""
    from heeltoe_planner.turning import plan_footsteps

    return plan_footsteps(goal_steps(goal, params, robot, feet), params, robot, start=feet, kinematics=kinematics,
                          **footstep_options(extra))


def walk_plan(goal: tuple[float, float, float] | None, params: WalkParams, extra: Mapping[str, Any], robot: RobotParams,
              kinematics: Any, feet: dict[str, Any] | None) -> Plan:
    """A new walk: the fixed walk of the parameters (:func:`make_plan`, no ``goal``) or the walk
    to ``goal`` from ``feet`` (:func:`goal_plan`)."""
    from heeltoe_planner.plan import make_plan

    if goal is None:
        return make_plan(params, robot, kinematics=kinematics, **plan_options(extra))
    return goal_plan(goal, params, extra, robot, kinematics, feet)


def online_plan(job: tuple[Any, ...], rh: RecedingHorizon, robot: RobotParams, kinematics: Any) -> tuple[Plan | None, Any]:
    """An online job -> (plan or None, its intent): ``("update", committed, tau, intent, extra)``,
    ``("step", committed, tau, intent, extra, d)`` or ``("rest", cmd, params, extra, feet)``."""
    from heeltoe_planner.commands import velocity_footsteps
    from heeltoe_planner.turning import plan_footsteps, stand_feet

    if job[0] == "update":
        _, committed, tau, intent, extra = job
        rh.plan_kw = footstep_options(extra)
        return rh.update(committed, tau, intent), intent
    if job[0] == "step":
        from heeltoe_planner.step_adjust import recovery_update

        _, committed, tau, intent, extra, d = job
        plan = recovery_update(committed, tau, d, robot, kinematics=kinematics, **footstep_options(extra))
        return plan, intent  # planned for the same intent: the online walk goes on from it
    _, cmd, params, extra, feet = job
    start = stand_feet(params) if feet is None else feet
    steps = velocity_footsteps(start, RIGHT, cmd, params, rh.horizon_steps, then_rest=True, robot=robot)
    if not steps:
        return None, None
    plan = plan_footsteps(steps, params, robot, start=start, kinematics=kinematics, **footstep_options(extra))
    return plan, Intent("cmd", cmd, params)


def recovery_line(plan: Plan, seq: int) -> str:
    """The log line of a published recovery step."""
    f = plan.summary["recovery_footstep"]
    splice = plan.summary.get("splice_time_s")
    return (f"recovery step: plan {seq} moves footstep {plan.summary['recovery_step']} "
            f"({f[3]}) to ({f[0]:.4f}, {f[1]:.4f}) m, spliced at t = {float(splice or 0.0):.3f} s")


def online_line(plan: Plan, seq: int, intent: Any, tic: float, planned: float, built: float, published: float,
                cmd_time: float | None) -> str:
    """The log line of a published online plan: what it is and where its time went
    (``time.perf_counter`` values: started, planned, messages built, published)."""
    splice = plan.summary.get("splice_time_s")
    what = "from rest" if splice is None else f"update at t = {float(splice):.3f} s"
    return (f"plan {seq} ({what}, {intent.kind} {intent.value}): {plan.summary_line()}; planned in "
            f"{1e3 * (planned - tic):.1f} ms, messages {1e3 * (built - planned):.1f} ms, "
            f"published {1e3 * (published - built):.1f} ms"
            + ("" if cmd_time is None else f", {1e3 * (published - cmd_time):.1f} ms after the command"))

