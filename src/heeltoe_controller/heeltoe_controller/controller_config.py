"""The controller's configuration (thesis ch. 5 and the walk aids): states, limits, errors.

:class:`ControllerConfig` -- the frozen parameter set of :class:`heeltoe_controller.controller.
PreviewController` (control period Δt, preview horizon N of eq. 5.16, the weights Q and R of
eq. 5.14, the ZMP feedback, the trunk state source, fall limits and the walk aids' gains), each
field checked against :data:`RANGES` (name -> lower, upper, unit, description; the node's
parameter descriptors use the same ranges) with a :class:`ControllerConfigError` naming the value
and the limit; the controller's states (IDLE, WALKING, DONE, FAULT, FALLEN) and
:func:`plan_model_conflict` (a ``plan_zmp_model`` that contradicts the plan's trunk model).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Any

from heeltoe_controller.preview_control import (
    RICCATI_METHODS,
)

IDLE, WALKING, DONE, FAULT, FALLEN = "IDLE", "WALKING", "DONE", "FAULT", "FALLEN"
CONTROLLER_STATES = (IDLE, WALKING, DONE, FAULT, FALLEN)
TRUNK_STATE_SOURCES = ("odom", "kinematics", "estimator")
PLAN_ZMP_MODELS = ("whole_body", "three_mass")
OUTPUT_ROWS = ("three_mass", "thesis")  # D: feet held at their planned poses | eq. 5.10 literally
DEFAULT_STAND_HEIGHT = 0.55  # [m] stand pose without a plan
MAX_CATCH_UP_STEPS = 20  # missed ticks propagated by the model at most
MAX_ZMP_DELAY_TICKS = 20


class ControllerError(RuntimeError):
    """An operation the controller refuses in its current state (message says why)."""


class ControllerConfigError(ValueError):
    """A controller parameter outside its limits; the message names the value and the limit."""


# name -> (lower, upper, unit, description); the node's descriptors use the same ranges.
RANGES: dict[str, tuple[float, float, str, str]] = {
    "rate_hz": (10.0, 2000.0, "Hz", "control rate (the sim's control_rate_hz must match)"),
    "preview_time": (0.0, 10.0, "s", "preview horizon N Δt (at least one tick)"),
    "zmp_weight": (1e-9, 1e9, "", "Q: weight of the ZMP-error (integral) state, eq. 5.15"),
    "jerk_weight": (1e-15, 1e3, "", "R: weight of the incremental trunk jerk, eq. 5.15"),
    "contact_force_threshold": (1.0, 2000.0, "N", "a foot counts for the measured ZMP above this F_z"),
    "sensor_timeout": (0.0, 10.0, "s", "sensor data older than this -> FAULT (at least one tick)"),
    "max_correction": (0.0, 0.5, "m", "limit of the trunk correction per axis"),
    "zmp_error_limit": (1e-4, 1.0, "m", "the ZMP error fed to the integral is clipped to this per axis"),
    "zmp_filter_time": (0.0, 2.0, "s", "low-pass time constant of the measured-vs-model ZMP error (0: off)"),
    "zmp_feedback_gain": (0.0, 1.0, "", "share of the measured-vs-model ZMP error fed to the integral"),
    "force_control_gain": (
        0.0, 1e-3, "m/(N s)", "foot force difference control: rate of the relative foot height per N of split error"
    ),
    "force_control_time": (1e-3, 10.0, "s", "foot force difference control: leak time constant of the relative foot height"),
    "force_control_limit": (0.0, 0.05, "m", "foot force difference control: limit of the relative foot height"),
    "swing_fade_time": (1e-3, 2.0, "s", "swing foot feedback: time its correction fades out after touchdown"),
    "swing_fade_max_rate": (
        0.0, 10.0, "rad/s", "swing foot feedback: largest mean rate of its rotation fade after touchdown (0: off)"
    ),
    "zmp_edge_margin": (
        0.0, 0.1, "m", "single support: aim the ZMP at least this far inside the stance heel and toe edges (0: off)"
    ),
    "ankle_damping": (0.0, 1e6, "N m s/rad", "ankle damping control: D, foot pitch rate per N m of foot moment error (0: off)"),
    "ankle_damping_time": (1e-3, 10.0, "s", "ankle damping control: leak time constant of the foot pitch and roll offsets"),
    "ankle_roll_damping": (
        0.0, 1e6, "N m s/rad", "ankle damping control: D_r, foot roll rate per N m of foot roll moment error (0: off)"
    ),
    "approach_time": (0.0, 10.0, "s", "IDLE: time to move from the measured pose to the plan's first sample"),
    "fall_tilt": (0.0, math.pi / 2, "rad", "trunk tilt beyond which the robot is FALLEN"),
    "fall_height": (0.0, 2.0, "m", "trunk height below which the robot is FALLEN"),
}


@dataclass(frozen=True)
class ControllerConfig:
    """Controller parameters (contract defaults).  Units in brackets."""

    rate_hz: float = 200.0  # [Hz]
    preview_time: float = 1.6  # [s]
    zmp_weight: float = 1.0  # Q [-]
    jerk_weight: float = 1e-6  # R [-]
    zmp_feedback: bool = True
    swing_foot_feedback: bool = False  # swing foot placed in odom from the measured trunk pose
    swing_fade_time: float = 0.1  # [s] that correction fades out after touchdown
    swing_fade_max_rate: float = 0.0  # [rad/s] ... at most this fast on average for its rotation (0: off)
    zmp_edge_margin: float = 0.0  # [m] single support: aim the ZMP this far inside the heel / toe edges (0: thesis)
    contact_force_threshold: float = 20.0  # [N]
    sensor_timeout: float = 0.05  # [s]
    trunk_state_source: str = "odom"  # odom | kinematics | estimator (heeltoe_controller.estimator)
    plan_zmp_model: str = "whole_body"  # whole_body | three_mass: the model of the plan's own ZMP p_plan (ε)
    output_row: str = "three_mass"  # three_mass (feet held, D of eq. 5.10 as derived) | thesis (its literal D)
    riccati: str = "dare"  # dare (scipy) | eigen (eq. 5.19-5.20, the thesis' eigenvector method)
    max_correction: float = 0.1  # [m]
    zmp_error_limit: float = 1.0  # [m] clip of e[k] per axis (robustness to contact chatter)
    zmp_delay_ticks: int = 0  # age of the measured ZMP [ticks] (the ideal world's is 1)
    zmp_filter_time: float = 0.0  # [s] low-pass time constant of the measured-vs-model ZMP error (0: off)
    zmp_feedback_gain: float = 1.0  # [-] share of the measured-vs-model ZMP error fed to the integral
    force_control_gain: float = 0.0  # [m/(N s)] K_f of the foot force difference control (0: off)
    force_control_time: float = 0.05  # [s] T_f, its leak
    force_control_limit: float = 0.01  # [m] |Δz| limit
    ankle_damping: float = 0.0  # [N m s/rad] D of the ankle damping control (0: off)
    ankle_damping_time: float = 0.5  # [s] T_a, its leak (pitch and roll)
    ankle_roll_damping: float = 0.0  # [N m s/rad] D_r of the ankle damping control about the foot's x axis (0: off)
    touchdown_adaptation: bool = False  # a foot touching down before its plan keeps the remaining descent as a height offset
    approach_time: float = 0.0  # [s] IDLE: minimum-jerk move from the measured pose to the plan's first sample (node: 1.0)
    fall_tilt: float = math.radians(15.0)  # [rad]
    fall_height: float = 0.4  # [m]

    def __post_init__(self) -> None:
        for name, (lo, hi, unit, _) in RANGES.items():
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ControllerConfigError(f"{name} = {v!r} must be a number")
            if not math.isfinite(v) or v < lo or v > hi:
                raise ControllerConfigError(f"{name} = {v} {unit} is outside the allowed range [{lo}, {hi}] {unit}")
        tick = 1.0 / self.rate_hz
        if self.preview_time < tick:
            raise ControllerConfigError(
                f"preview_time = {self.preview_time} s is shorter than one control tick 1/rate_hz = {tick:.6g} s"
            )
        if self.sensor_timeout < tick:
            raise ControllerConfigError(
                f"sensor_timeout = {self.sensor_timeout} s is shorter than one control tick 1/rate_hz = {tick:.6g} s"
            )
        if isinstance(self.zmp_delay_ticks, bool) or not isinstance(self.zmp_delay_ticks, int) or not (
            0 <= self.zmp_delay_ticks <= MAX_ZMP_DELAY_TICKS
        ):
            raise ControllerConfigError(
                f"zmp_delay_ticks = {self.zmp_delay_ticks!r} must be an integer in [0, {MAX_ZMP_DELAY_TICKS}]"
            )
        if not isinstance(self.touchdown_adaptation, bool):
            raise ControllerConfigError(f"touchdown_adaptation = {self.touchdown_adaptation!r} must be a bool")
        if not isinstance(self.swing_foot_feedback, bool):
            raise ControllerConfigError(f"swing_foot_feedback = {self.swing_foot_feedback!r} must be a bool")
        if not isinstance(self.zmp_feedback, bool):
            raise ControllerConfigError(f"zmp_feedback = {self.zmp_feedback!r} must be a bool")
        if self.plan_zmp_model not in PLAN_ZMP_MODELS:
            raise ControllerConfigError(
                f"plan_zmp_model = {self.plan_zmp_model!r} must be one of {PLAN_ZMP_MODELS}"
            )
        if self.output_row not in OUTPUT_ROWS:
            raise ControllerConfigError(f"output_row = {self.output_row!r} must be one of {OUTPUT_ROWS}")
        if self.riccati not in RICCATI_METHODS:
            raise ControllerConfigError(f"riccati = {self.riccati!r} must be one of {RICCATI_METHODS}")
        if self.trunk_state_source not in TRUNK_STATE_SOURCES:
            raise ControllerConfigError(
                f"trunk_state_source = {self.trunk_state_source!r} must be one of {TRUNK_STATE_SOURCES}"
            )

    @property
    def dt(self) -> float:
        """Control period Δt = 1 / rate_hz [s]."""
        return 1.0 / self.rate_hz

    @property
    def preview_steps(self) -> int:
        """N = round(preview_time / Δt) (>= 1)."""
        return max(1, int(round(self.preview_time * self.rate_hz)))

    def with_changes(self, **changes: Any) -> ControllerConfig:
        return replace(self, **changes)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def plan_model_conflict(config: ControllerConfig, ref: Any) -> str:
    """Why ``config.plan_zmp_model`` contradicts the trunk model that produced ``ref`` ("" if it
    does not, or the plan does not say).  A whole-body-corrected trunk under ``three_mass`` is
    "corrected" back by the controller (~5 cm at table 7.1); the thesis' three-mass trunk under
    ``whole_body`` is fought for the whole three-mass modelling error (~8 cm RMS)."""
    model = str(getattr(ref, "trunk_model", "") or "")
    if not model or model == config.plan_zmp_model:
        return ""
    return (
        f"plan_zmp_model = {config.plan_zmp_model!r} contradicts the plan, whose trunk comes from the "
        f"{model!r} model (planner whole_body_iterations {'> 0' if model == 'whole_body' else '= 0'}): "
        f"set plan_zmp_model to {model!r} or replan"
    )
