"""The controller node's parameters, ROS-free: the declarations (name, default, type, range,
description, in declaration order), the parameter -> :class:`ControllerConfig` /
:class:`StepAdjustConfig` mapping and the on-set validation (refusals name the value and the limit).

``get(name)`` stands for the node's current value of a parameter; ``changes`` maps the names of
a pending change to their new values (taken before ``get``)."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

from heeltoe_controller.controller_config import (
    OUTPUT_ROWS,
    PLAN_ZMP_MODELS,
    RANGES,
    TRUNK_STATE_SOURCES,
    ControllerConfig,
    ControllerConfigError,
    plan_model_conflict,
)
from heeltoe_controller.preview_control import RICCATI_METHODS
from heeltoe_controller.step_adjust import MAX_ADJUSTMENT, MAX_ADJUSTMENT_RANGE, StepAdjustConfig, StepAdjustError

NODE_APPROACH_TIME = 1.0  # [s] the node moves to the plan's first pose smoothly (the core's default is 0)

# the float fields of ControllerConfig that are node parameters (ranges and units: controller_config.RANGES)
FLOAT_FIELDS = (
    "rate_hz",
    "preview_time",
    "zmp_weight",
    "jerk_weight",
    "sensor_timeout",
    "contact_force_threshold",
    "max_correction",
    "zmp_error_limit",
    "zmp_filter_time",
    "zmp_feedback_gain",
    "approach_time",
    "force_control_gain",
    "force_control_time",
    "force_control_limit",
    "swing_fade_time",
    "swing_fade_max_rate",
    "zmp_edge_margin",
    "ankle_damping",
    "ankle_damping_time",
    "ankle_roll_damping",
)
# parameters that change the controller's config (new gains on the worker): the float ones and these
TUNABLE = FLOAT_FIELDS + (
    "zmp_feedback",
    "zmp_delay_ticks",
    "plan_zmp_model",
    "output_row",
    "riccati",
    "swing_foot_feedback",
    "touchdown_adaptation",
)
STEP_PARAMETERS = ("step_adjustment", "step_adjustment_max")
# step parameters that also change the controller's config (step_adjustment gates swing_fade_max_rate)
CONFIG_STEP_PARAMETERS = ("step_adjustment",)


@dataclass(frozen=True)
class ParameterSpec:
    """One declared parameter: ``kind`` is float, int, bool or string; ``lo``/``hi`` the range of a
    float or int, ``choices`` the values of a string."""

    name: str
    default: Any
    kind: str
    description: str
    lo: float = 0.0
    hi: float = 0.0
    choices: tuple[str, ...] | None = None
    read_only: bool = False


def parameter_specs() -> tuple[ParameterSpec, ...]:
    """Every parameter of the controller node, in declaration order (that of
    :func:`heeltoe_controller.node.parameter_names`)."""
    d = ControllerConfig()
    out = []
    for name in FLOAT_FIELDS:
        lo, hi, unit, desc = RANGES[name]
        value = NODE_APPROACH_TIME if name == "approach_time" else getattr(d, name)
        out.append(ParameterSpec(name, float(value), "float", f"{desc} [{unit}]" if unit else desc, lo, hi))
    return tuple(out) + (
        ParameterSpec("touchdown_adaptation", d.touchdown_adaptation, "bool",
                      "a foot loaded before its planned touchdown keeps the rest of its planned descent as a height offset"),
        ParameterSpec("swing_foot_feedback", d.swing_foot_feedback, "bool",
                      "place the swing foot in odom through the measured trunk pose (false: through the planned one)"),
        ParameterSpec("plan_zmp_model", d.plan_zmp_model, "string",
                      "model of the plan's own ZMP in the preview error (whole_body: multi-body ZMP of the planned "
                      "motion; three_mass: eq. 2.3, the thesis); must be the plan's trunk model", choices=PLAN_ZMP_MODELS),
        ParameterSpec("output_row", d.output_row, "string",
                      "output row D of the preview model (three_mass: feet held at their planned poses; thesis: eq. 5.10 "
                      "literally, the feet moving with the trunk)", choices=OUTPUT_ROWS),
        ParameterSpec("riccati", d.riccati, "string",
                      "Riccati solver of the preview gains (dare: scipy; eigen: the thesis' eigenvector method, "
                      "eq. 5.19-5.20)", choices=RICCATI_METHODS),
        ParameterSpec("zmp_feedback", d.zmp_feedback, "bool",
                      "close the integral on the measured ZMP (false: on the model-predicted ZMP)"),
        ParameterSpec("step_adjustment", True, "bool",
                      "push recovery by stepping: ask the planner to move the next footstep when the capture point "
                      "leaves what the plan absorbs (issue #15)"),
        ParameterSpec("step_adjustment_max", MAX_ADJUSTMENT, "float",
                      "step adjustment: largest move of a footstep per axis [m]", *MAX_ADJUSTMENT_RANGE),
        ParameterSpec("autostart", False, "bool", "start as soon as a plan and sensors are there"),
        ParameterSpec("start_delay", 0.0, "float",
                      "a start (service or autostart) takes effect no earlier than this long after the episode's first "
                      "tick (sim time), so that a lockstep run starts at the same tick every time [s]", 0.0, 60.0),
        ParameterSpec("zmp_delay_ticks", d.zmp_delay_ticks, "int",
                      "age of the measured ZMP in control ticks (used for the model mismatch only)", 0, 20),
        ParameterSpec("trunk_state_source", d.trunk_state_source, "string", "trunk state estimate",
                      choices=TRUNK_STATE_SOURCES, read_only=True),
        ParameterSpec("robot_config", "", "string",
                      "robot description YAML (empty: the default config/robot.yaml)", read_only=True),
        ParameterSpec("thread_priority", 0, "int",
                      "SCHED_FIFO priority of the sensor thread that computes the ticks (0: the normal scheduler; "
                      "heeltoe_msgs_py.realtime)", 0, 99, read_only=True),
    )


def _as_float(v: Any) -> Any:
    """An int given for a float parameter (``-p rate_hz:=200``) counts as that float."""
    return float(v) if isinstance(v, int) and not isinstance(v, bool) else v


def config_from(get: Callable[[str], Any], changes: Mapping[str, Any]) -> ControllerConfig:
    """The controller config of the current parameters with ``changes`` applied.

    Raises :class:`ControllerConfigError` (a value outside its range, named) or TypeError/ValueError."""
    values = {name: changes[name] if name in changes else get(name) for name in TUNABLE + ("trunk_state_source",)}
    for name in FLOAT_FIELDS:
        values[name] = _as_float(values[name])
    if (changes["step_adjustment"] if "step_adjustment" in changes else get("step_adjustment")) is False:
        values["swing_fade_max_rate"] = 0.0  # part of push recovery (issue #15): off with step_adjustment
    return ControllerConfig(**values)


def step_config(get: Callable[[str], Any], changes: Mapping[str, Any]) -> StepAdjustConfig:
    """The step monitor's config of the current parameters with ``changes`` applied."""

    def value(name: str) -> Any:
        return changes[name] if name in changes else get(name)

    return StepAdjustConfig(enabled=value("step_adjustment"), max_adjustment=_as_float(value("step_adjustment_max")))


class _TrunkModel:
    """What :func:`plan_model_conflict` reads of a plan: its trunk model."""

    def __init__(self, trunk_model: str) -> None:
        self.trunk_model = trunk_model


def refusal(
    params: Sequence[tuple[str, Any]], get: Callable[[str], Any], config: ControllerConfig, latest_trunk_model: str
) -> str | None:
    """Why the parameter change ``params`` ((name, value) pairs) is refused, or None: it is accepted.

    No side effects.  ``config`` is the node's current config, ``latest_trunk_model`` the trunk
    model of the newest plan received ("" when none or unknown): ``plan_zmp_model`` must match it."""
    step = {n: v for n, v in params if n in STEP_PARAMETERS}
    if step:
        try:
            step_config(get, step)
        except StepAdjustError as err:
            return str(err)
    changes: dict[str, Any] = {}
    for name, v in params:
        if name in TUNABLE:
            changes[name] = v
        elif name == "autostart" and not isinstance(v, bool):
            return f"autostart = {v!r} must be a bool"
    if not changes:
        return None
    model = changes.get("plan_zmp_model")
    if model is not None and latest_trunk_model and model != latest_trunk_model:
        return plan_model_conflict(replace(config, plan_zmp_model=model), _TrunkModel(latest_trunk_model))
    try:
        config_from(get, changes)
    except ControllerConfigError as err:
        return str(err)
    except (TypeError, ValueError) as err:
        return f"invalid controller parameter: {err}"
    return None
