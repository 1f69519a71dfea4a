"""Walking parameters (thesis table 7.1) as a frozen, validated dataclass.

Construction validates every value and raises :class:`PlanningError` (or its subclass
:class:`InfeasibleGaitError` for geometric infeasibility) with a message naming the parameter
and the limit.  The planner node builds a new :class:`WalkParams` in its on-set callback and
refuses the change with ``str(err)``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Any

from heeltoe_model.ik_common import IK_METHODS


class PlanningError(ValueError):
    """A walking parameter (or combination) the planner cannot use."""


class InfeasibleGaitError(PlanningError):
    """The parameters are valid numbers but no gait satisfies the thesis' equations.

    The message names the equation, the parameters and why.
    """


# name -> (lower, upper, unit, description); ranges are the descriptors' ranges too.
RANGES: dict[str, tuple[float, float, str, str]] = {
    "n_steps": (2, 200, "", "number of steps (even: right foot first, stop with the left; eq. 3.1-3.2)"),
    "step_length": (0.0, 1.5, "m", "l_step: distance between the feet in x at double support"),
    "step_time": (0.2, 5.0, "s", "t_s = t_ss + t_ds: duration of one step"),
    "double_support_ratio": (0.01, 0.9, "", "DSR = t_ds / t_s"),
    "start_time": (0.1, 5.0, "s", "t_start: duration of the start phase"),
    "end_time": (0.1, 5.0, "s", "t_end: duration of the end phase"),
    "trunk_height": (0.2, 1.5, "m", "h: height of the trunk (base_link, hip centre) above the ground"),
    "step_width": (0.05, 0.6, "m", "w: distance between the two foot centres in y"),
    "sample_time": (0.001, 0.05, "s", "planner sample period"),
    "max_lateral_step": (0.0, 0.4, "m", "footstep plans: largest widening of the stance beyond step_width (side steps)"),
    "max_step_yaw": (0.0, 1.2, "rad", "footstep plans: largest yaw between the two feet (hip yaw: half of it per leg)"),
}


@dataclass(frozen=True)
class WalkParams:
    """Thesis table 7.1 defaults.  Units in brackets."""

    n_steps: int = 12  # N_step [-]
    step_length: float = 0.6  # l_step [m]
    step_time: float = 1.0  # t_s [s]
    double_support_ratio: float = 0.1  # DSR [-]
    start_time: float = 0.7  # t_start [s]
    end_time: float = 0.8  # t_end [s]
    trunk_height: float = 0.55  # h [m]
    step_width: float = 0.23  # w [m]
    sample_time: float = 0.005  # [s]
    heel_toe: bool = True  # False: flat-foot baseline (feet lift and land flat)
    ik_method: str = "analytic"  # analytic | numerical | sampling
    max_lateral_step: float = 0.2  # [m] footstep plans (turning.py): widening of the stance per step
    max_step_yaw: float = 0.4  # [rad] footstep plans (turning.py): yaw between the feet

    def __post_init__(self) -> None:
        for name, (lo, hi, unit, _) in RANGES.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise PlanningError(f"{name} = {value!r} must be a number")
            if not math.isfinite(value):
                raise PlanningError(f"{name} = {value} must be finite (allowed [{lo}, {hi}] {unit})")
            if value < lo or value > hi:
                raise PlanningError(f"{name} = {value} {unit} is outside the allowed range [{lo}, {hi}] {unit}")
        if int(self.n_steps) != self.n_steps or self.n_steps % 2:
            raise PlanningError(
                f"n_steps = {self.n_steps} must be an even integer (eq. 3.1-3.2: right foot first, stop with the left)"
            )
        if self.ik_method not in IK_METHODS:
            raise PlanningError(f"ik_method = {self.ik_method!r} must be one of {IK_METHODS}")
        if not isinstance(self.heel_toe, bool):
            raise PlanningError(f"heel_toe = {self.heel_toe!r} must be a bool")
        if self.t_ds < self.sample_time:
            raise PlanningError(
                f"double_support_ratio * step_time = {self.t_ds:.4f} s is shorter than sample_time = {self.sample_time} s"
            )

    # ---- derived ---------------------------------------------------------------------------
    @property
    def t_ds(self) -> float:
        """Double support duration t_ds = DSR t_s [s]."""
        return self.double_support_ratio * self.step_time

    @property
    def t_ss(self) -> float:
        """Single support duration t_ss = t_s - t_ds [s]."""
        return self.step_time - self.t_ds

    @property
    def duration(self) -> float:
        """Total plan duration t_start + N t_s + t_end [s]."""
        return self.start_time + self.n_steps * self.step_time + self.end_time

    @property
    def walking_speed(self) -> float:
        """Average forward speed over the steps, l_step / t_s [m/s]."""
        return self.step_length / self.step_time

    def with_changes(self, **changes: Any) -> WalkParams:
        """A validated copy with ``changes`` applied (raises like the constructor)."""
        return replace(self, **changes)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)
