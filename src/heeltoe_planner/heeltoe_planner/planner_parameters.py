"""The planner node's parameters, ROS-free: name, default, range and description of each, in the
order the node declares them (:func:`parameter_specs`), and the walk they configure
(:func:`walk_config`: :class:`WalkParams` plus the planner options).

The walking parameters are :class:`WalkParams`' with its ranges (:data:`heeltoe_model.walk_params.
RANGES`), then ``heel_toe`` and ``ik_method``; the plan options (:data:`EXTRA_RANGES`, the
trunk model :data:`MODEL_OPTIONS`); ``robot_config`` (read-only); the online walk's
(``cmd_vel_stamped`` and ``initial_plan`` read-only).  A change of one of :data:`PLAN_FIELDS`
replans; ``horizon_steps`` / ``replan_lead_time`` retune the receding horizon.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from heeltoe_model.ik_common import IK_METHODS
from heeltoe_model.walk_params import RANGES, WalkParams
from heeltoe_msgs_py.parameter_names import ParameterSpec
from heeltoe_planner.commands import CMD_VEL_TIMEOUT
from heeltoe_planner.online import HORIZON_STEPS, LEAD_TIME
from heeltoe_planner.plan import MAX_FOOT_PITCH, WHOLE_BODY_ITERATIONS
from heeltoe_planner.swing import SWING_HEIGHT

WALK_FIELDS = tuple(RANGES) + ("heel_toe", "ik_method")
EXTRA_RANGES = {
    "max_foot_pitch": (0.0, 1.5, "rad", "limit of the toe-off / heel-strike foot pitch (0: eq. 4.1 unlimited)"),
    "swing_height": (0.0, 0.2, "m", "lift of the swing foot above the line between its end poses"),
    "lateral_omega": (0.0, 100.0, "rad/s", "ω3 of the lateral ZMP, eq. 3.19 (0: the default design; π/t_s: the "
                      "thesis' design with the appendix-A correction); must lie below π/t_ds"),
}
MODEL_OPTIONS = ("whole_body_iterations", "rest_correction")  # the trunk model (0 / false: the thesis')
PLAN_FIELDS = (*WALK_FIELDS, *EXTRA_RANGES, *MODEL_OPTIONS)
ONLINE_FIELDS = ("horizon_steps", "replan_lead_time")  # the receding horizon's (no replan of their own)


def parameter_specs(robot_config: str) -> tuple[ParameterSpec, ...]:
    """Every planner parameter in declaration order (``robot_config``: its default path)."""
    d = WalkParams()
    out = []
    for name, (lo, hi, unit, desc) in RANGES.items():
        text = f"{desc} [{unit}]" if unit else desc
        default = int(d.n_steps) if name == "n_steps" else float(getattr(d, name))
        out.append(ParameterSpec(name, default, text, lo, hi))
    out.append(ParameterSpec("heel_toe", d.heel_toe, "true: heel-toe walking; false: flat-foot baseline"))
    out.append(ParameterSpec("ik_method", d.ik_method, "leg inverse kinematics (thesis 6.4)", choices=IK_METHODS))
    for name, (lo, hi, unit, desc) in EXTRA_RANGES.items():
        default = {"max_foot_pitch": MAX_FOOT_PITCH, "swing_height": SWING_HEIGHT}.get(name, 0.0)
        out.append(ParameterSpec(name, float(default), f"{desc} [{unit}]", lo, hi))
    out += [
        ParameterSpec("whole_body_iterations", WHOLE_BODY_ITERATIONS,
                      "passes of the whole-body ZMP correction of the trunk (0: the thesis' three-mass trunk)", 0, 10),
        ParameterSpec("rest_correction", True,
                      "start/end rest correction of the trunk BVP (false: the thesis' plain boundary values)"),
        ParameterSpec("robot_config", robot_config, "robot description YAML (read-only)", read_only=True),
        # online walking (issue #14): /cmd_vel, receding horizon
        ParameterSpec("cmd_vel_stamped", True, "/cmd_vel is geometry_msgs/TwistStamped (false: geometry_msgs/Twist, "
                      "stamped on receipt; read-only)", read_only=True),
        ParameterSpec("cmd_vel_timeout", CMD_VEL_TIMEOUT, "a velocity command older than this counts as zero (the "
                      "robot finishes its step and stands) [s]", 0.01, 10.0),
        ParameterSpec("horizon_steps", HORIZON_STEPS,
                      "footsteps of a velocity command planned ahead of each splice (then the steps to rest)", 1, 20),
        ParameterSpec("replan_lead_time", LEAD_TIME, "a plan update splices in at the first step boundary at least "
                      "this far ahead of the walk [s]", 0.0, 5.0),
        ParameterSpec("initial_plan", True, "publish the fixed walk of the parameters at start (false: nothing "
                      "until a command or goal; read-only)", read_only=True),
    ]
    return tuple(out)


def walk_config(value: Callable[[str], Any], changes: Mapping[str, Any]) -> tuple[WalkParams, dict[str, Any]]:
    """WalkParams and the extra planner options from the current values (``value(name)``) with
    ``changes`` applied (raises PlanningError for an infeasible set)."""
    values = {n: changes.get(n, value(n)) for n in WALK_FIELDS}
    extra: dict[str, Any] = {n: float(changes.get(n, value(n))) for n in EXTRA_RANGES}
    for n in MODEL_OPTIONS:
        extra[n] = changes.get(n, value(n))
    return WalkParams(**values), extra


def refusal_reason(changes: Mapping[str, Any], err: Exception) -> str:
    """Why a parameter change is refused: the planner's reason, prefixed with the changed values
    unless it names them all."""
    text = str(err)
    if all(k in text for k in changes):
        return text
    return ", ".join(f"{k} = {v}" for k, v in changes.items()) + f": {text}"
