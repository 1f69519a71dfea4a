"""The controller core: ZMP preview control of the trunk closed on the measured ZMP (thesis ch. 5).

One tick (:meth:`PreviewController.update`, observation at t_k, plan tick k):

1. validate the observation (any NaN/inf: keep the last safe command);
2. trunk state estimate: the ground-truth base pose/twist (``trunk_state_source='odom'``) or
   leg kinematics + IMU (``'kinematics'``: orientation from the IMU, position such that the
   planned support foot sits at its planned pose: p_base = p_sole,plan - R_imu leg_fk(q)_p) or
   the trunk state estimator (``'estimator'``: IMU + contact-aided leg odometry, no ground truth
   and no plan, :mod:`heeltoe_controller.estimator`; it runs only with this source, and its
   estimate is published and compared with ground truth);
   a tilt > ``fall_tilt`` or a height < ``fall_height`` latches FALLEN;
3. measured ZMP from the ankle wrenches (:mod:`heeltoe_controller.zmp_measurement`) with the
   ankle poses from leg FK of the measured joints and the estimated base pose;
4. preview control (:mod:`heeltoe_controller.preview_control`) of a trunk correction δ per axis.
   The plan's trunk X_ref already produces the plan's three-mass ZMP, so with
   ``p = D (X_ref + δ) + E + F[k]`` the error is ``e[k] = D δ[k] - ε[k]``,
   ``ε = p_ref - p_3m(plan) = r - D X_ref`` (the planner's own model mismatch), and eq. (5.16)
   becomes, for the correction (incremental form, see :class:`PreviewLaw`; δ = 0 at rest
   before the walk),

       Δu[k] = -K_s e[k] - K_x Δδ[k] + Σ_{j=1}^{N} G[j] Δε[k+j],   δ[k+1] = A δ[k] + B u[k]

   with e[k] the MEASURED error (``zmp_feedback=True``; the model error when no foot is loaded)
   or the model-predicted error e_model = D δ - ε (``zmp_feedback=False``).  A measurement that
   is ``zmp_delay_ticks`` = d old is used for the model mismatch only:
   ``e[k] = e_model[k] + (p_meas - p_model[k-d])``, p_model = p_ref + e_model; for d = 0 this is
   exactly p_meas[k] - p_ref[k], and for d > 0 the fast, known part (the reference moving during
   the delay) is not mistaken for an error.  The state fed back through K_x is the controller's
   own cart state δ (the commanded correction, as in Kajita 2003's cart-table model); the sensor
   enters through the integral of e.  While |δ| is at ``max_correction`` on an axis that axis'
   integral is held (anti-windup, per axis) and δ is clipped; the measured e is clipped to ``zmp_error_limit`` per axis
   (default 1 m: off, the thesis' loop) -- in PyBullet the load rocks between the feet at heel
   strike and the measured ZMP jumps by decimetres for a few ticks;
5. the command answering observation t_k is the desired state at t_{k+1} (what the world should
   reach by the next observation): corrected trunk = planned trunk[k+1] + (δx, δy, 0); legs by
   analytic IK of the planned sole poses relative to the corrected trunk,
   ``p_sole^base = leg_fk(q_plan)_p - R_trunkᵀ (δx, δy, 0)``, orientation unchanged; joint
   velocities = plan dq[k+1] + the finite difference of the IK correction
   ``(Δq[k+1] - Δq[k]) / Δt``, Δq = q_ik - q_plan (the correction's velocity through the leg's
   inverse Jacobian, to first order, without a Jacobian evaluation per tick).

Beyond the thesis, on in ``config/controller.yaml`` and, except the first, off by default in
the core (what took the PyBullet walk's ZMP error from 122/69 to 28/16 mm, README "Status"): the
plan's own ZMP from the multi-body model (``plan_zmp_model``, :meth:`PreviewController._plan_zmp`), the IDLE
approach (``approach_time``), foot force difference control (``force_control_*``,
:meth:`PreviewController._force_control`), swing foot feedback (``swing_foot_feedback``,
:meth:`PreviewController._swing_target`) and the single-support ZMP edge margin
(``zmp_edge_margin``, :func:`edge_margin`), the touchdown adaptation (``touchdown_adaptation``,
:meth:`PreviewController._touchdown`) and the ankle damping control (``ankle_damping``,
:meth:`PreviewController._ankle_damping`).

States: IDLE (hold the plan's first sample; with no plan ``stand_pose(robot, 0.55)``), WALKING,
DONE (hold the final sample with the last correction frozen, so that nothing jumps), FAULT (set
by the node on stale sensors: hold the last safe command; the plan pauses and resumes with the
tick after the last one answered, whatever the fault lasted), FALLEN (latched until
:meth:`PreviewController.reset`: hold).  A new reference is refused while WALKING, FAULT or
FALLEN (:meth:`PreviewController.reference_refusal`): the plan and the held command stay.  A plan
*update* that continues the running plan (issue #14) is spliced in while WALKING by
:mod:`heeltoe_controller.splice` (:meth:`PreviewController.splice_reference`).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from heeltoe_controller.estimator import TrunkEstimator
from heeltoe_controller.preview_control import (
    RICCATI_METHODS,
    PreviewGains,
    PreviewLaw,
    gain_synthesis,
    offset_e,
    output_row,
)
from heeltoe_controller.reference import ReferenceGrid, ReferenceTrajectory
from heeltoe_controller.zmp_measurement import measure_zmp
from heeltoe_msgs_py.contract import SIDES
from heeltoe_msgs_py.conversions import rotation_matrix_from_quat
from heeltoe_msgs_py.robot import RobotParams, stand_pose
from heeltoe_msgs_py.types import JointCommand, Observation

_log = logging.getLogger(__name__)

IDLE, WALKING, DONE, FAULT, FALLEN = "IDLE", "WALKING", "DONE", "FAULT", "FALLEN"
CONTROLLER_STATES = (IDLE, WALKING, DONE, FAULT, FALLEN)
TRUNK_STATE_SOURCES = ("odom", "kinematics", "estimator")
PLAN_ZMP_MODELS = ("whole_body", "three_mass")
OUTPUT_ROWS = ("three_mass", "thesis")  # D: feet held at their planned poses | eq. 5.10 literally
DEFAULT_STAND_HEIGHT = 0.55  # [m] stand pose without a plan
MAX_CATCH_UP_STEPS = 20  # missed ticks propagated by the model at most
MAX_ZMP_DELAY_TICKS = 20
ANKLE_LIMIT = 0.05  # [rad] |θ| of the ankle damping control
TOUCHDOWN_LEAK = 1.0  # [s] time constant with which a touchdown height offset leaks away
SWING_TOLERANCE = 3e-4  # [m] swing foot feedback acts while the planned sole's lowest edge is higher than this
_CURRENT = object()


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


@dataclass(frozen=True)
class TrunkCommand:
    position: np.ndarray  # (3,) commanded base_link position in odom [m]
    velocity: np.ndarray  # (3,) [m/s]
    correction: np.ndarray  # (2,) δ (x, y) [m]


@dataclass(frozen=True)
class ControllerOutput:
    command: JointCommand
    zmp_measured: np.ndarray | None  # (2,) [m] in odom, None = undefined (no foot loaded)
    zmp_reference: np.ndarray  # (2,) [m] reference at the observation time
    zmp_error: np.ndarray | None  # (2,) measured - reference [m] (None if undefined)
    zmp_model: np.ndarray  # (2,) model-predicted ZMP of the commanded motion at t_k [m]
    state: str
    trunk_command: TrunkCommand
    tick: int  # plan tick k (-1 before the walk)
    trunk_position_estimate: np.ndarray | None = None  # (3,) [m]
    note: str = ""  # why the last safe command was held, if it was


@dataclass
class ControllerStats:
    """Counters for diagnostics."""

    ticks: int = 0
    invalid_observations: int = 0
    missed_ticks: int = 0
    ik_saturations: int = 0
    zmp_undefined: int = 0
    saturated_corrections: int = 0
    last_reason: str = ""


@dataclass(frozen=True)
class Prepared:
    """Everything a config/reference change needs, computed off the control tick
    (:meth:`PreviewController.prepare`) and swapped in at once (:meth:`PreviewController.apply`)."""

    config: ControllerConfig
    reference: ReferenceTrajectory | None
    gains: PreviewGains
    grid: ReferenceGrid | None
    eps: np.ndarray | None  # (K, 2) ε = p_ref - p_3m(plan) [m] on the grid
    deps: np.ndarray | None  # (K, 2) Δε[k] = ε[k] - ε[k-1] (Δε[0] = 0: at rest before the walk)
    F: np.ndarray | None  # (K, 2) F[k] of eq. (5.10) [m]
    r: np.ndarray | None  # (K, 2) r[k] = p_ref - E - F (eq. 5.11's p_base^ref) [m]
    E: np.ndarray  # (2,)
    trunk_height: float  # h used in D [m]
    synthesis_ms: float  # time the gain synthesis took [ms]
    zmp_ctrl: np.ndarray | None = None  # (K, 2) the ZMP the preview law aims at: p_ref + edge margin [m]


class PreviewController:
    """See the module docstring.  ``reference`` may be None (stand until one is set)."""

    def __init__(
        self,
        robot: RobotParams,
        reference: ReferenceTrajectory | None = None,
        config: ControllerConfig | None = None,
        kinematics: object | None = None,
    ) -> None:
        from heeltoe_planner.inverse_kinematics import make_ik
        from heeltoe_planner.kinematics import RobotKinematics

        self.robot = robot
        self.kinematics = kinematics if kinematics is not None else (
            reference.kinematics if reference is not None else RobotKinematics(robot)
        )
        self._fk = self.kinematics.geometry.fk  # type: ignore[attr-defined]
        self.estimator: TrunkEstimator | None = None
        self.estimate: tuple[np.ndarray, np.ndarray] | None = None  # the estimator's last (R, p)
        self._ik = make_ik("analytic", robot)
        self._ik_saturating = make_ik("analytic", robot, saturate=True)
        self._stand = stand_pose(robot, DEFAULT_STAND_HEIGHT)
        self.stats = ControllerStats()
        self.state = IDLE
        self._meas_filt = np.zeros(2)
        self._state_before_fault = IDLE
        self._fault_since: float | None = None
        self._resume_pending = False  # a walk paused by FAULT: re-anchor t0 at the next tick
        self._t0: float | None = None
        self._k_prev = -1
        self._dq_corr_prev = np.zeros(12)
        self._zmp_model_hist = np.zeros((MAX_ZMP_DELAY_TICKS + 1, 2))  # ring buffer by tick
        self._last_output: ControllerOutput | None = None
        self._last_safe: JointCommand | None = None
        self._prev_base: tuple[float, np.ndarray] | None = None
        self._plan_zmp_cache: dict[tuple[int, str], tuple[ReferenceGrid, np.ndarray]] = {}
        self._approach: tuple[float, np.ndarray, np.ndarray] | None = None  # (t_0, q_0, q_target)
        self._td_off = np.zeros(2)
        self._td_armed = [False, False]
        self._cop_s = np.full(2, math.nan)
        self._cop_t = np.full(2, math.nan)
        self._phi = np.zeros(2)
        self._th = np.zeros(2)
        self._dz = 0.0  # foot force difference control: relative foot height Δz [m]
        self._base_meas: tuple[np.ndarray, np.ndarray] | None = None  # measured (R, p) of base_link at t_k
        self._swing_corr = [np.zeros(3), np.zeros(3)]  # per foot: sole target offset in base [m], rotation vector [rad]
        self._swing_w = np.zeros(2)
        self._swing_rot = [np.zeros(3), np.zeros(3)]
        self._fz = np.zeros(2)  # vertical ground forces of the feet (l, r) this tick [N]
        self._q_obs: np.ndarray | None = None
        self._p: Prepared = self.prepare(config or ControllerConfig(), reference)
        self.law = PreviewLaw(self._p.gains)
        self._install(self._p)

    # ---- configuration --------------------------------------------------------------------------
    @property
    def config(self) -> ControllerConfig:
        return self._p.config

    @property
    def reference(self) -> ReferenceTrajectory | None:
        return self._p.reference

    @property
    def gains(self) -> PreviewGains:
        return self._p.gains

    @property
    def prepared(self) -> Prepared:
        return self._p

    def prepare(self, config: ControllerConfig, reference: ReferenceTrajectory | None | object = _CURRENT) -> Prepared:
        """Gains (and the reference on the control grid) for ``config``; pure, thread-safe.

        ``reference`` defaults to the current one.
        """
        ref = self._p.reference if reference is _CURRENT else reference
        if ref is not None and not isinstance(ref, ReferenceTrajectory):
            raise ControllerError(f"reference must be a ReferenceTrajectory or None, got {type(ref).__name__}")
        why = plan_model_conflict(config, ref)
        if why:
            raise ControllerError(why)
        h = ref.trunk_height if ref is not None else DEFAULT_STAND_HEIGHT
        d = output_row(self.robot, h, feet_follow_trunk=config.output_row == "thesis")
        t_start = time.perf_counter()
        gains = gain_synthesis(
            config.dt, config.preview_steps, d, config.zmp_weight, config.jerk_weight, method=config.riccati
        )
        ms = (time.perf_counter() - t_start) * 1e3
        E = offset_e(self.robot)
        grid = eps = deps = F = r = None
        if ref is not None:
            grid = ref.grid(config.dt, pad_steps=config.preview_steps + 2)
            X_pos = grid.trunk_pos[:, :2]
            X_acc = grid.trunk_acc[:, :2]
            DX = d[0] * X_pos + d[2] * X_acc  # D X_ref per axis
            F = self._plan_zmp(ref, grid, config.plan_zmp_model) - DX - E
            r = grid.zmp - E - F
            eps = r - DX  # = p_ref - p_3m(plan)
            zmp_ctrl = grid.zmp
            if config.zmp_edge_margin > 0.0:
                m = edge_margin(self.robot, grid, config.zmp_edge_margin)
                eps = eps + m
                zmp_ctrl = grid.zmp + m
            deps = np.diff(eps, axis=0, prepend=eps[:1])
            return Prepared(config, ref, gains, grid, eps, deps, F, r, E, h, ms, zmp_ctrl)
        return Prepared(config, ref, gains, grid, eps, deps, F, r, E, h, ms)

    def _plan_zmp(self, ref: ReferenceTrajectory, grid: ReferenceGrid, model: str) -> np.ndarray:
        """p_plan (K, 2): the ZMP the planned motion itself produces, on the grid [m].

        ``three_mass``: eq. (2.3)-(2.4) of the plan's three masses (the thesis' controller);
        ``whole_body``: the multi-body ZMP of the planned joint motion on the URDF
        (:meth:`heeltoe_planner.kinematics.RobotKinematics.whole_body_zmp`).  The planner's
        whole-body correction already made the latter equal the reference (3.9 mm RMS at
        table 7.1) while the three-mass ZMP of that corrected trunk differs from it by the
        correction itself (~8 cm): with ``three_mass`` the controller would "correct" the plan
        back by that much.  ε = p_ref - p_plan is then only what is left of the modelling error.
        """
        if model == "three_mass":
            return grid.zmp_model
        key = (id(grid), model)
        cached = self._plan_zmp_cache.get(key)
        if cached is not None and cached[0] is grid:
            return cached[1]
        kin: Any = ref.kinematics
        zmp = np.asarray(kin.whole_body_zmp(grid.t, grid.trunk_pos, grid.trunk_quat, grid.q), dtype=float)
        n = grid.n_plan
        if n < zmp.shape[0]:
            zmp[n:] = zmp[n - 1]  # held after the end (the motion is at rest there)
        self._plan_zmp_cache = {key: (grid, zmp)}
        return zmp

    def reference_refusal(self) -> str | None:
        """Why a new reference cannot be taken now ("while WALKING", "while FAULT (walk paused)",
        "while FALLEN"), or None when it can (IDLE, DONE).  A walk paused by FAULT is still a walk
        (taking a plan would restart it mid-stride), a FAULT or FALLEN holds the last safe command
        (a plan would replace it by the new plan's first sample); the node defers the plan."""
        if self.state == FAULT:
            return "while FAULT (walk paused)" if self._state_before_fault == WALKING else "while FAULT"
        if self.state in (WALKING, FALLEN):
            return f"while {self.state}"
        return None

    def apply(self, prepared: Prepared) -> None:
        """Swap in a :meth:`prepare` result (call from the control thread, between ticks)."""
        why = self.reference_refusal()
        if prepared.reference is not self._p.reference and why is not None:
            raise ControllerError(f"a new reference is refused {why} (take it when IDLE or DONE)")
        old_dt = self._p.config.dt
        new_dt = prepared.config.dt
        if new_dt != old_dt and self._k_prev >= 0:
            # the tick index counts periods: keep the same plan time on the new grid
            self._k_prev = int(round(self._k_prev * old_dt / new_dt))
            if self._last_output is not None:  # the model-ZMP history is indexed by tick too
                self._zmp_model_hist[:] = self._last_output.zmp_model
        self._p = prepared
        self.law.set_gains(prepared.gains)
        self._install(prepared)

    def _install(self, p: Prepared) -> None:
        self._dt = p.config.dt
        self._n = p.config.preview_steps
        self._d = p.gains.d
        self._thr = p.config.contact_force_threshold
        if p.config.trunk_state_source != "estimator":
            self.estimator = None  # not in the tick (~150 us) when nothing uses it
        elif self.estimator is None:
            self.estimator = TrunkEstimator(self.robot, self._fk, p.config.dt, contact_force=self._thr)
        else:
            self.estimator.configure(p.config.dt, self._thr)
        if p.grid is not None:
            g = p.grid
            self._grid = g
            self._last_k = g.n_plan - 1
            self._kmax = g.size - 1
            self._q_first = g.q[0].copy()
            self._zmp_first = g.zmp[0].copy()
            # the per-plan tables the walk's ticks look up, built now instead of lazily on the
            # first tick that needs each (the walk's first tick, its first double support: ~1 ms each)
            self._lowest_edge()
            self._in_swing()
            self._contact_segments()
            self._cop_targets()
            self._desired_share_right(0)
        else:
            self._grid = None  # type: ignore[assignment]
            self._q_first = self._stand.copy()
            self._zmp_first = np.zeros(2)

    @property
    def next_tick(self) -> int:
        """The plan tick the next walking :meth:`update` answers (k_prev + 1; 0 before the walk)."""
        return self._k_prev + 1

    @property
    def walk_start(self) -> float | None:
        """The time [s] of plan time 0 of the walk (None when no walk runs or ran)."""
        return self._t0

    def splice_reference(self, prepared: Prepared) -> None:
        """Swap in a plan update while walking, between two ticks: only the grid and its tables
        change; the walk's time origin, the preview law's state and the walk aids' states stay.
        :func:`heeltoe_controller.splice.apply_update` checks first that the update agrees with
        the running plan up to its splice tick and that the splice is still ahead."""
        self._p = prepared
        self.law.set_gains(prepared.gains)
        self._install(prepared)

    def reconfigure(self, config: ControllerConfig) -> Prepared:
        """Recompute gains for ``config`` now and swap them in."""
        p = self.prepare(config)
        self.apply(p)
        return p

    def set_reference(self, reference: ReferenceTrajectory | None | Prepared) -> None:
        """Take a new plan (refused while WALKING, FAULT or FALLEN: :meth:`reference_refusal`)
        -- a reference, or a :meth:`prepare` result for it computed off the tick; the state
        returns to IDLE (DONE -> IDLE)."""
        why = self.reference_refusal()
        if why is not None:
            raise ControllerError(f"a new reference is refused {why} (take it when IDLE or DONE)")
        prepared = reference if isinstance(reference, Prepared) else self.prepare(self.config, reference)
        changed = prepared.reference is not self._p.reference
        self.apply(prepared)
        if changed:
            if self.state == DONE:
                self._set_state(IDLE, "new reference")
            self.law.reset()
            self._meas_filt = np.zeros(2)
            self._t0 = None
            self._k_prev = -1
            self._last_safe = None
            self._last_output = None

    # ---- state machine --------------------------------------------------------------------------
    def _set_state(self, state: str, why: str) -> None:
        if state != self.state:
            _log.info("controller state %s -> %s (%s)", self.state, state, why)
            self.state = state

    def start(self, t: float) -> None:
        """Begin the walk at time ``t`` [s] (plan time 0 = t)."""
        if not math.isfinite(t):
            raise ControllerError(f"start time {t} must be finite")
        if self._p.reference is None:
            raise ControllerError("cannot start: no reference (plan) has been set")
        if self.state not in (IDLE, DONE):
            raise ControllerError(f"cannot start in state {self.state} (only from IDLE or DONE)")
        left = self.approach_remaining(t)
        if self.state == IDLE and left > 0.0:
            raise ControllerError(
                f"still approaching the plan's first pose for {left:.3f} s (approach_time = {self.config.approach_time} s)"
            )
        self._approach = None
        self._t0 = float(t)
        self._k_prev = -1
        self._resume_pending = False
        self.law.reset()
        self._meas_filt = np.zeros(2)
        g = self._grid
        # the model ZMP at rest before the walk (δ = 0): the plan's own ZMP p_plan = zmp_ctrl - ε
        # (the corrected plan's, e.g. whole-body, not the three-mass one of its trunk)
        p = self._p
        if p.zmp_ctrl is not None and p.eps is not None:
            self._zmp_model_hist[:] = p.zmp_ctrl[0] - p.eps[0]
        else:
            self._zmp_model_hist[:] = g.zmp_model[0] if g is not None else 0.0
        self._dq_corr_prev = np.zeros(12)
        self._dz = 0.0
        self._th = np.zeros(2)
        self._phi = np.zeros(2)
        self._td_off = np.zeros(2)
        self._td_armed = [False, False]
        self._swing_corr = [np.zeros(3), np.zeros(3)]
        self._swing_w = np.zeros(2)
        self._swing_rot = [np.zeros(3), np.zeros(3)]
        self._set_state(WALKING, f"start at t = {t:.3f} s")

    def approach_remaining(self, t: float) -> float:
        """Time [s] until the IDLE approach to the plan's first sample is complete (0: there).

        Before the first IDLE tick (no approach begun yet) this is the whole ``approach_time``."""
        if self.state != IDLE or self._p.reference is None or self.config.approach_time <= 0.0:
            return 0.0
        ap = self._approach
        if ap is None or not np.array_equal(ap[2], self._q_first):
            return self.config.approach_time
        return max(0.0, ap[0] + self.config.approach_time - t)

    def set_fault(self, reason: str, t: float | None = None) -> None:
        """Enter FAULT (hold the last safe command) -- the node calls this on stale sensors."""
        self.stats.last_reason = reason
        if self.state in (FAULT, FALLEN):
            return
        self._state_before_fault = self.state
        self._fault_since = t
        self._set_state(FAULT, reason)

    def clear_fault(self, t: float | None = None) -> None:
        """Leave FAULT to the state before it; a walk resumes where it paused: the next
        :meth:`update` answers plan tick k_prev + 1 (the one after the last answered), so
        t0 is re-anchored there, t0 = t - (k_prev + 1) Δt.  Neither the time at which the
        fault was detected (``sensor_timeout`` after the last data) nor ``t`` matter."""
        if self.state != FAULT:
            return
        if self._state_before_fault == WALKING:
            self._resume_pending = True
        self._fault_since = None
        self._set_state(self._state_before_fault, "sensors fresh again")

    def reset(self) -> None:
        """Back to IDLE (also from FALLEN), integral and correction cleared."""
        self.law.reset()
        self._meas_filt = np.zeros(2)
        self._t0 = None
        self._k_prev = -1
        self._dq_corr_prev = np.zeros(12)
        self._resume_pending = False
        self._state_before_fault = IDLE
        self._approach = None  # a new episode: approach the plan again from the measured pose
        self._last_safe = None
        self._dz = 0.0
        self._th = np.zeros(2)
        self._phi = np.zeros(2)
        self._td_off = np.zeros(2)
        self._td_armed = [False, False]
        self._swing_corr = [np.zeros(3), np.zeros(3)]
        self._swing_rot = [np.zeros(3), np.zeros(3)]
        self._swing_w = np.zeros(2)
        if self.estimator is not None:
            self.estimator.reset()
        self.estimate = None
        self._set_state(IDLE, "reset")

    # ---- the tick ------------------------------------------------------------------------------
    def update(self, obs: Observation, t: float) -> ControllerOutput:
        """One control tick for the observation at time ``t`` [s]; see the module docstring."""
        self.stats.ticks += 1
        bad = _invalid_field(obs) if math.isfinite(t) else "t"
        if bad is not None:
            self.stats.invalid_observations += 1
            return self._hold(f"observation field {bad} is not finite", t)
        if self.state == FAULT:
            return self._hold(self.stats.last_reason or "FAULT", t)
        if self.state == FALLEN:
            return self._hold("FALLEN", t)
        g = self._grid
        # plan tick of this observation
        if self.state == WALKING and self._resume_pending:
            self._t0 = t - (self._k_prev + 1) * self._dt  # resume after a FAULT: the next plan tick
            self._resume_pending = False
        if self.state == WALKING and self._t0 is not None:
            k = int(round((t - self._t0) / self._dt))
            k = max(0, min(k, self._last_k))
        elif self.state == DONE and g is not None:
            k = self._last_k
        else:
            k = -1
        # 2. trunk state estimate
        R_base, p_base = self._trunk_estimate(obs, max(k, 0))
        self._base_meas = (R_base, p_base)
        tilt = math.acos(max(-1.0, min(1.0, R_base[2, 2])))
        cfg = self._p.config
        if tilt > cfg.fall_tilt or p_base[2] < cfg.fall_height:
            why = (
                f"trunk tilt {math.degrees(tilt):.1f} deg > {math.degrees(cfg.fall_tilt):.1f} deg"
                if tilt > cfg.fall_tilt
                else f"trunk height {p_base[2]:.3f} m < {cfg.fall_height} m"
            )
            self.stats.last_reason = why
            self._set_state(FALLEN, why)
            return self._hold(why, t)
        # 3. measured ZMP
        poses = {}
        q = obs.q
        ah = self.robot.ankle_height
        for i, side in enumerate(SIDES):
            Rs, ps = self._fk(side, q[6 * i : 6 * i + 6])
            Ra = R_base @ Rs
            pa = R_base @ ps + p_base
            if ah:
                pa = pa + ah * Ra[:, 2]
            poses[side] = (Ra, pa)
        self._q_obs = q
        self._fz[0] = float(poses["l_"][0][2] @ obs.wrench_l.force)
        self._fz[1] = float(poses["r_"][0][2] @ obs.wrench_r.force)
        meas = measure_zmp({"l_": obs.wrench_l, "r_": obs.wrench_r}, poses, self._thr)
        zmp_meas = None if meas is None else meas.zmp
        for i, side in enumerate(SIDES):
            cop = None if meas is None else meas.cop.get(side)
            if cop is None:
                self._cop_s[i] = math.nan
                self._cop_t[i] = math.nan
            else:
                Ra, pa = poses[side]
                dx, dy = float(cop[0] - pa[0]), float(cop[1] - pa[1])
                nx = max(1e-9, math.hypot(Ra[0, 0], Ra[1, 0]))
                ny = max(1e-9, math.hypot(Ra[0, 1], Ra[1, 1]))
                self._cop_s[i] = (dx * Ra[0, 0] + dy * Ra[1, 0]) / nx
                self._cop_t[i] = (dx * Ra[0, 1] + dy * Ra[1, 1]) / ny
        if meas is None:
            self.stats.zmp_undefined += 1
        # 4./5. by state
        if self.state == WALKING and g is not None:
            out = self._walk_tick(k, zmp_meas, t, p_base)
        else:
            out = self._static_output(zmp_meas, t, p_base)
        cmd = out.command
        if not (np.isfinite(cmd.position).all() and np.isfinite(cmd.velocity).all()):
            self.stats.invalid_observations += 1
            return self._hold("command not finite", t)
        self._last_safe = cmd
        self._last_output = out
        return out

    def _walk_tick(self, k: int, zmp_meas: np.ndarray | None, t: float, p_base: np.ndarray) -> ControllerOutput:
        g, law, d = self._grid, self.law, self._d
        eps, deps, zc = self._p.eps, self._p.deps, self._p.zmp_ctrl
        assert eps is not None and deps is not None and zc is not None
        n = self._n
        if k <= self._k_prev and self._last_output is not None:
            return self._last_output  # same tick again: the same answer
        # catch up on missed ticks with the model error (no measurement for them)
        start = self._k_prev + 1
        if k - start > 0:
            missed = k - start
            self.stats.missed_ticks += missed
            for j in range(max(start, k - MAX_CATCH_UP_STEPS), k):
                e_model = d[0] * law.X[0] + d[2] * law.X[2] - eps[j]
                self._zmp_model_hist[j % self._zmp_model_hist.shape[0]] = zc[j] + e_model
                law.step(e_model, deps[j + 1 : j + 1 + n])
        self._k_prev = k
        e_model = d[0] * law.X[0] + d[2] * law.X[2] - eps[k]
        zmp_model = zc[k] + e_model
        hist = self._zmp_model_hist
        hist[k % hist.shape[0]] = zmp_model
        cfg = self._p.config
        if cfg.zmp_feedback and zmp_meas is not None:
            kd = k - cfg.zmp_delay_ticks
            model_then = hist[kd % hist.shape[0]] if kd >= 0 else zc[0] - eps[0]
            # the measurement's disagreement with the model, low-passed (time constant
            # zmp_filter_time): heel-strike impacts make the measured ZMP jump by decimetres for a
            # few ms, which the integral must not wind up on
            raw = zmp_meas - model_then
            if cfg.zmp_filter_time > 0.0:
                a = cfg.dt / (cfg.zmp_filter_time + cfg.dt)
                self._meas_filt += a * (raw - self._meas_filt)
            else:
                self._meas_filt = raw
            e = e_model + cfg.zmp_feedback_gain * self._meas_filt
            lim_e = cfg.zmp_error_limit
            if abs(e[0]) > lim_e or abs(e[1]) > lim_e:
                e = np.clip(e, -lim_e, lim_e)
        else:
            e = e_model
        saturated = np.abs(law.X[0]) >= self._p.config.max_correction  # per axis (x, y)
        law.step(e, deps[k + 1 : k + 1 + n], integrate=~saturated if saturated.any() else True)
        lim = self._p.config.max_correction
        X = law.X
        over = np.abs(X[0]) > lim
        if over.any():
            self.stats.saturated_corrections += 1
            X[0] = np.clip(X[0], -lim, lim)
            out_vel = over & (X[1] * X[0] > 0.0)
            X[1, out_vel] = 0.0
            X[2, over] = 0.0
            law.u[over] = 0.0
        k1 = min(k + 1, self._kmax)
        if cfg.touchdown_adaptation:
            self._touchdown(k)
        if cfg.force_control_gain > 0.0:
            self._force_control(k1)
        if cfg.ankle_damping > 0.0 or cfg.ankle_roll_damping > 0.0:
            self._ankle_damping(k)
        cmd, trunk = self._command(k1, X[0], X[1])
        if k1 >= self._last_k:
            self._set_state(DONE, "end of the plan")
        return ControllerOutput(
            command=cmd,
            zmp_measured=zmp_meas,
            zmp_reference=g.zmp[k].copy(),
            zmp_error=None if zmp_meas is None else zmp_meas - g.zmp[k],
            zmp_model=zmp_model,
            state=self.state,
            trunk_command=trunk,
            tick=k,
            trunk_position_estimate=p_base,
        )

    def _swing_target(self, k1: int, i: int, target: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Swing foot feedback (beyond the thesis): place the swing sole at its planned pose in
        ``odom`` through the MEASURED trunk pose (R_b, p_b at t_k), not through the planned one:

            p_sole^base = R_bᵀ (p_sole^odom - p_b),   R_sole^base = R_bᵀ R_sole^odom.

        The stance foot's ground contact is compliant: under the rolling load the trunk tilts by
        ~0.17 deg and sinks ~0.7 mm in single support, which put the swing heel 2.4 mm low, so
        it struck 90 ms before the plan and carried load the plan did not expect.  The feedback
        acts while the planned sole's lowest edge is more than ``SWING_TOLERANCE`` (0.3 mm) above
        the ground (:meth:`_in_swing`); then the offset against the base-relative target is frozen
        and fades out linearly over ``swing_fade_time``, so the command stays continuous.

        Measured (table 7.1, in process): with the grid's 2 mm contact tolerance the feedback let
        go ~60 ms before touchdown -- the planned heel approaches tangentially -- just when the
        stance foot tips on its toe edge, and the heel struck ~55 ms early; 0.3 mm took ZMP RMS
        37.6 / 21.8 -> 34.2 / 17.0 mm (x / y) and helped the five other gaits tried (README).
        Much tighter (<= 50 µs) freezes the offset at the impact itself and the walk falls.  p_b
        is not predicted to t_k+1 with the measured velocity any more: that velocity spikes at
        every touchdown (part of the gain above)."""
        g = self._grid
        corr_p, corr_r = self._swing_corr[i], None
        if bool(self._in_swing()[k1, i]):
            Rb, pb = self._base_meas  # type: ignore[misc]
            p_w = g.sole_p[k1, i]
            R_w = g.sole_R[k1, i]
            t_new = Rb.T @ (p_w - pb)
            R_new = Rb.T @ R_w
            dR = R_new @ R.T
            corr_r = 0.5 * np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]])  # small-angle vector
            self._swing_corr[i] = corr_p = t_new - target
            self._swing_rot[i] = corr_r
            self._swing_w[i] = 1.0
            return t_new, R_new
        w = self._swing_w[i]
        if w <= 0.0:
            return target, R
        w = max(0.0, w - self._dt / self._p.config.swing_fade_time)
        self._swing_w[i] = w
        w = w * w * (3.0 - 2.0 * w)  # smoothstep: no velocity step at either end of the fade
        return target + w * corr_p, _rotate(w * self._swing_rot[i], R)

    def _force_control(self, k: int) -> None:
        """Foot force difference control (Kajita et al. 2010; beyond the thesis).

        A position-controlled robot with both feet on the ground is statically indeterminate:
        how the load splits between the feet -- and with it the ZMP in double support, where
        the feet touch only along their heel / toe edges and cannot shift their own centre of
        pressure -- is set by millimetre errors of the relative foot heights, not by the plan.
        The desired split follows the reference ZMP p_ref: α_r of :meth:`_desired_share_right`
        (1 if only r touches, 0 if only l touches),

            ΔF_d = (2 α_r - 1) (F_l + F_r),   ΔF = F_r - F_l

        and the relative height Δz (right foot down by Δz/2, left foot up by Δz/2) follows

            dΔz/dt = K_f (ΔF_d - ΔF) - Δz / T_f,   |Δz| <= force_control_limit.

        In single support the same law lifts a swing foot that touches the ground early (its
        desired force is 0), instead of letting it carry load ahead of the plan."""
        g = self._grid
        cfg = self._p.config
        fz = np.maximum(self._fz, 0.0)
        ftot = float(fz[0] + fz[1])
        if ftot <= cfg.contact_force_threshold:
            return
        cl, cr = bool(g.contact[k, 0]), bool(g.contact[k, 1])
        if cl and cr:
            if bool(self._both_flat()[k]):
                # both feet flat (start, end, flat-foot DS): each foot can shift its own centre
                # of pressure, the split is not the only way to the ZMP -- and with 2 x 4
                # stiff contact corners the loop gain is twice an edge's: leave it alone
                self._dz -= self._dt * self._dz / cfg.force_control_time
                return
            a_r = self._desired_share_right(k)
        else:
            a_r = 1.0 if cr else 0.0
        err = (2.0 * a_r - 1.0) * ftot - float(fz[1] - fz[0])
        dz = self._dz + self._dt * (cfg.force_control_gain * err - self._dz / cfg.force_control_time)
        lim = cfg.force_control_limit
        self._dz = min(lim, max(-lim, dz))

    def _cop_target(self, k: int, i: int) -> float:
        """s_d [m]: where foot i should have its centre of pressure at grid tick k, along its x
        axis from the sole origin: the ZMP the preview law aims at (p_ref + edge margin) clamped
        into the foot's contact segment (:meth:`_contact_segments`: the edge it rests on when
        pitched, heel..toe when flat)."""
        return float(self._cop_targets()[0][k, i])

    def _cop_targets(self) -> tuple[np.ndarray, np.ndarray]:
        """(s_d, t_d), each (K, 2): the CoP targets of both feet on the whole grid along their x
        axis (:meth:`_cop_target`) and y axis (0 for a foot on its heel or toe edge, else the aim
        clamped 1 cm inside the sole), computed once per grid and parameter set."""
        g = self._grid
        zc = self._p.zmp_ctrl if self._p.zmp_ctrl is not None else g.zmp
        cache = getattr(self, "_cop_cache", None)
        if cache is not None and cache[0] is g and cache[1] is zc:
            return cache[2]
        seg = self._contact_segments()  # (K, foot, end, xy)
        s_d = np.empty((g.size, 2))
        t_d = np.empty((g.size, 2))
        hw = 0.5 * self.robot.foot_width - 0.01
        for i in range(2):
            R = g.sole_R[:, i]
            o = g.sole_p[:, i, :2]
            xf = R[:, :2, 0] / np.maximum(1e-9, np.linalg.norm(R[:, :2, 0], axis=1))[:, None]
            yf = R[:, :2, 1] / np.maximum(1e-9, np.linalg.norm(R[:, :2, 1], axis=1))[:, None]
            a = np.einsum("kj,kj->k", seg[:, i, 0] - o, xf)
            b = np.einsum("kj,kj->k", seg[:, i, 1] - o, xf)
            sa = np.einsum("kj,kj->k", zc - o, xf)
            s_d[:, i] = np.minimum(np.maximum(a, b), np.maximum(np.minimum(a, b), sa))
            ta = np.clip(np.einsum("kj,kj->k", zc - o, yf), -hw, hw)
            t_d[:, i] = np.where(np.abs(R[:, 2, 0]) > 0.01, 0.0, ta)
        out = (s_d, t_d)
        self._cop_cache = (g, zc, out)
        return out

    def _ankle_damping(self, k: int) -> None:
        """Ankle damping control (after Kajita et al. 2010; beyond the thesis), pitch and roll.

        Each foot in planned contact and loaded turns its sole about its y axis through its CoP
        target by θ_i and about its x axis through the sole origin by φ_i (:meth:`_command`):

            dθ_i/dt = -F_z,i (s_i - s_d,i) / D   - θ_i / T_a,   |θ_i| <= ``ANKLE_LIMIT``
            dφ_i/dt = +F_z,i (t_i - t_d,i) / D_r - φ_i / T_a,   |φ_i| <= ``ANKLE_LIMIT``

        s_i, t_i: the foot's measured CoP (ankle F/T sensor) along its x and y axes from the
        ankle; s_d,i: :meth:`_cop_target`; t_d,i: 0 (the foot's centre line) for a foot on its
        heel or toe edge, for a flat one the aim ZMP's lateral coordinate clamped 1 cm inside
        the sole; D = ``ankle_damping``, D_r = ``ankle_roll_damping``, T_a = ``ankle_damping_time``.
        A CoP ahead of its target (a forefoot slapping down before the planned foot-flat, a front
        foot loaded ahead of the reference) turns the toe up, one to the left of it raises the
        left edge.  The joints are position-stiff, so a foot's moment is set by tenths of a
        millimetre of contact deflection; this gives the ankle a compliance of 1/D per second
        instead.  It matters most on the heel and toe edges of double support, where the foot
        rests on two corners and a roll error of 0.1 deg puts the load on one of them: the
        PyBullet walk's front heel sat on one corner for ~40 ms of every double support and
        switched to both in one tick (a 160 mm jump of the measured ZMP).  Measured (table 7.1,
        12 steps, in process, with ``swing_fade_time`` 0.4 s): pitch only, D = 1000 N m s/rad,
        T_a = 1 s: x / y RMS 20.4 / 15.4 mm; with roll D_r = 2000: 20.2 / 13.3, 1000: 19.6 /
        12.5, 500: 17.9 / 10.9, 300: 16.9 / 9.8, 200: 20.9 / 40.5 (oscillates in roll), 100:
        47.8 / 63.2 mm.  Pitch: D = 300 oscillates; 600-3000 are within 1 mm of each other."""
        cfg = self._p.config
        sw = self._in_swing()
        for i in range(2):
            loaded = not sw[k, i] and self._fz[i] > self._thr
            if cfg.ankle_damping > 0.0:
                th = self._th[i]
                if loaded and math.isfinite(self._cop_s[i]):
                    th -= self._dt * self._fz[i] * (self._cop_s[i] - self._cop_target(k, i)) / cfg.ankle_damping
                th -= self._dt * th / cfg.ankle_damping_time
                self._th[i] = min(ANKLE_LIMIT, max(-ANKLE_LIMIT, th))
            if cfg.ankle_roll_damping > 0.0:
                ph = self._phi[i]
                if loaded and math.isfinite(self._cop_t[i]):
                    t_d = float(self._cop_targets()[1][k, i])
                    ph += self._dt * self._fz[i] * (self._cop_t[i] - t_d) / cfg.ankle_roll_damping
                ph -= self._dt * ph / cfg.ankle_damping_time
                self._phi[i] = min(ANKLE_LIMIT, max(-ANKLE_LIMIT, ph))

    def _lowest_edge(self) -> np.ndarray:
        """(K, 2): height [m] of the planned sole's lowest edge (heel or toe) per grid tick (cached)."""
        g = self._grid
        cache = getattr(self, "_low_cache", None)
        if cache is not None and cache[0] is g:
            return cache[1]
        out = lowest_edge(self.robot, g)
        self._low_cache = (g, out)
        return out

    def _touchdown(self, k: int) -> None:
        """Touchdown adaptation (beyond the thesis): a landing foot that the ankle sensor finds
        loaded (F_z > ``contact_force_threshold``) while its planned lowest sole edge is still a
        height h_c > 0 above the ground has met the ground h_c early; the rest of its landing is
        then commanded h_c higher (the offset leaks away with ``TOUCHDOWN_LEAK``), so that the
        leg does not go on pushing the heel h_c into the ground.

        The planned heel approaches the ground tangentially (its last 0.3 mm take ~40 ms) and the
        robot stands a few tenths of a millimetre lower than planned on its compliant contacts,
        so the heel met the ground at h_c ≈ 0.2 mm, ~10 ms early, and the position-controlled leg
        pushed it on into a ~2e6 N/m contact: 100-250 N on the front heel, 0.38 m ahead of a
        reference still on the rear toe, i.e. 50-150 mm of ZMP error (table 7.1, in process:
        x RMS 27.2 -> 23.8 mm with the ankle damping control on).  Armed once the foot was more
        than 1 mm up, fired once per landing."""
        low = self._lowest_edge()
        sw = self._in_swing()
        for i in range(2):
            if sw[k, i] and low[k, i] > 1e-3:
                self._td_armed[i] = True
            if self._td_armed[i] and self._fz[i] > self._thr and low[k, i] > 0.0:
                self._td_off[i] = float(low[k, i])
                self._td_armed[i] = False
            elif not sw[k, i]:
                self._td_armed[i] = False
            self._td_off[i] -= self._dt * self._td_off[i] / TOUCHDOWN_LEAK

    def _in_swing(self) -> np.ndarray:
        """(K, 2) bool: the planned foot (l, r) is in the air -- its lowest sole edge, heel or toe,
        higher than ``SWING_TOLERANCE`` -- per grid tick (cached per grid).  Stricter than the
        grid's ``contact`` (edge within 2 mm, for the support polygon)."""
        g = self._grid
        cache = getattr(self, "_swing_cache", None)
        if cache is not None and cache[0] is g:
            return cache[1]
        out = self._lowest_edge() > SWING_TOLERANCE
        self._swing_cache = (g, out)
        return out

    def _both_flat(self) -> np.ndarray:
        """(K,) bool: both planned feet flat on the ground (cached with the contact segments)."""
        self._contact_segments()
        return self._cp_cache[2]

    def _desired_share_right(self, k: int) -> float:
        """α_r: the share of the vertical load the right foot should carry at grid tick ``k``
        in double support for the reference ZMP p_ref, from where each planned foot can put its
        own centre of pressure (:meth:`_contact_segments`: a flat sole anywhere from its heel to
        its toe edge, a pitched one only on the edge it rests on).  Along the line between the
        segments' mid points m_l -> m_r (coordinate s(p) = (p - m_l)·(m_r - m_l) / |m_r - m_l|²),
        with s_l the left segment's end nearest the right foot and s_r the right segment's end
        nearest the left foot:

            α_r = 0 if s(p_ref) <= s_l,   1 if s(p_ref) >= s_r,   (s(p_ref) - s_l) / (s_r - s_l) between

        so a reference on a flat foot asks nothing of the other foot (the heel that has just
        touched down ahead of a flat stance foot, the toe about to lift behind a flat new stance
        foot), and the split is forced only where the reference lies between the two supports.
        (Splitting between the segments' mid points instead asked ~20 % of the weight of the
        rear toe just before it lifts and of the front heel before the reference reaches it --
        the heel touched down early and the toe lifted with load.)  Overlapping segments (feet
        side by side): the mid points."""
        g = self._grid
        cache = getattr(self, "_share_cache", None)
        if cache is None or cache[0] is not g or cache[1] is not g.zmp:
            seg = self._contact_segments()  # (K, foot, end, xy)
            mid = seg.mean(axis=2)  # (K, foot, xy)
            d = mid[:, 1] - mid[:, 0]
            n2 = np.einsum("kj,kj->k", d, d)
            ok = n2 >= 1e-12
            n2 = np.where(ok, n2, 1.0)
            s_ends = np.einsum("kfej,kj->kfe", seg - mid[:, 0, None, None, :], d) / n2[:, None, None]
            s_ref = np.einsum("kj,kj->k", g.zmp - mid[:, 0], d) / n2
            s_l, s_r = s_ends[:, 0].max(axis=1), s_ends[:, 1].min(axis=1)
            overlap = s_r - s_l < 1e-9
            s_l, s_r = np.where(overlap, 0.0, s_l), np.where(overlap, 1.0, s_r)
            share = np.where(ok, np.clip((s_ref - s_l) / (s_r - s_l), 0.0, 1.0), 0.5)
            cache = self._share_cache = (g, g.zmp, share)
        return float(cache[2][k])

    def _contact_segments(self) -> np.ndarray:
        """(K, 2, 2, 2): per grid tick and foot (l, r) the xy of the two ends (heel, toe) of the
        segment on which the planned foot can put its centre of pressure along its x axis: the
        heel and toe edges' mid points when it is flat, the edge it rests on twice when it is
        pitched (cached)."""
        g = self._grid
        cache = getattr(self, "_cp_cache", None)
        if cache is not None and cache[0] is g:
            return cache[1]
        r = self.robot
        out = np.empty((g.size, 2, 2, 2))
        flat = np.ones(g.size, dtype=bool)
        for i in range(2):
            R = g.sole_R[:, i]  # (K, 3, 3)
            p = g.sole_p[:, i]
            heel = (p + R[:, :, 0] * r.heel_offset)[:, :2]
            toe = (p + R[:, :, 0] * r.toe_offset)[:, :2]
            pitch_z = R[:, 2, 0]  # z of the foot's x axis: < 0 toe down (heel up), > 0 toe up
            toe_down, heel_down = (pitch_z < -0.01)[:, None], (pitch_z > 0.01)[:, None]
            out[:, i, 0] = np.where(toe_down, toe, heel)
            out[:, i, 1] = np.where(heel_down, heel, toe)
            flat &= np.abs(pitch_z) <= 0.01
        flat &= g.contact[:, 0] & g.contact[:, 1]
        self._cp_cache = (g, out, flat)
        return out

    def _command(self, k1: int, delta: np.ndarray, delta_vel: np.ndarray) -> tuple[JointCommand, TrunkCommand]:
        g = self._grid
        Rt = g.trunk_R[k1]
        dx, dy = float(delta[0]), float(delta[1])
        # R_tᵀ (δx, δy, 0)
        sx = Rt[0, 0] * dx + Rt[1, 0] * dy
        sy = Rt[0, 1] * dx + Rt[1, 1] * dy
        sz = Rt[0, 2] * dx + Rt[1, 2] * dy
        q_plan = g.q[k1]
        q = np.empty(12)
        dz = self._dz
        swing_fb = self._p.config.swing_foot_feedback and self.state == WALKING and self._base_meas is not None
        for i, side in enumerate(SIDES):
            p = g.sole_p_in_base[k1, i]
            td = float(self._td_off[i])
            if td > 0.0:  # hold the height the foot met the ground at: rise continuously to h_c
                td = max(0.0, td - float(self._lowest_edge()[k1, i]))
            zs = (0.5 * dz if i == 0 else -0.5 * dz) + td  # world-z shift of this sole: R_tᵀ (0, 0, zs)
            target: tuple[float, float, float] | np.ndarray = (
                p[0] - sx + zs * Rt[2, 0], p[1] - sy + zs * Rt[2, 1], p[2] - sz + zs * Rt[2, 2]
            )
            R = g.sole_R_in_base[k1, i]
            th = float(self._th[i])
            if th != 0.0:  # ankle damping: turn the sole about its y axis through the CoP target
                c, sn = math.cos(th), math.sin(th)
                Ry = np.array([[c, 0.0, sn], [0.0, 1.0, 0.0], [-sn, 0.0, c]])
                sd = self._cop_target(min(k1, self._kmax), i)
                pc = R @ np.array([sd, 0.0, 0.0])  # CoP target relative to the sole origin, in base axes
                R_new = R @ Ry
                target = np.asarray(target) + pc - R_new @ np.array([sd, 0.0, 0.0])
                R = R_new
            ph = float(self._phi[i])
            if ph != 0.0:  # ankle roll damping: turn the sole about its x axis through its origin
                c, sn = math.cos(ph), math.sin(ph)
                R = R @ np.array([[1.0, 0.0, 0.0], [0.0, c, -sn], [0.0, sn, c]])
            if swing_fb:
                target, R = self._swing_target(k1, i, np.asarray(target), R)
            try:
                q[6 * i : 6 * i + 6] = self._ik.solve(side, R, target)
            except Exception:  # IKError: out of reach / limits -> the nearest feasible pose
                self.stats.ik_saturations += 1
                q[6 * i : 6 * i + 6] = self._ik_saturating.solve(side, R, target)
        dq_corr = q - q_plan
        dq = g.dq[k1] + (dq_corr - self._dq_corr_prev) / self._dt
        self._dq_corr_prev = dq_corr
        pos = g.trunk_pos[k1].copy()
        pos[0] += dx
        pos[1] += dy
        vel = g.trunk_vel[k1].copy()
        vel[0] += float(delta_vel[0])
        vel[1] += float(delta_vel[1])
        return JointCommand(position=q, velocity=dq), TrunkCommand(pos, vel, np.array([dx, dy]))

    def _static_output(self, zmp_meas: np.ndarray | None, t: float, p_base: np.ndarray) -> ControllerOutput:
        g = self._grid
        if self.state == DONE and g is not None:
            k = self._last_k
            delta = self.law.X[0].copy()
            cmd, trunk = self._command(k, delta, np.zeros(2))
            cmd = JointCommand(position=cmd.position, velocity=np.zeros(12))
            trunk = TrunkCommand(trunk.position, np.zeros(3), trunk.correction)
            zref = g.zmp[k].copy()
            zmodel = zref + self._d[0] * delta
            tick = k
        else:  # IDLE
            cmd = self._approach_command(t)
            if g is not None:
                trunk = TrunkCommand(g.trunk_pos[0].copy(), np.zeros(3), np.zeros(2))
            else:
                trunk = TrunkCommand(np.array([0.0, 0.0, DEFAULT_STAND_HEIGHT]), np.zeros(3), np.zeros(2))
            zref = self._zmp_first.copy()
            zmodel = zref.copy()
            tick = -1
        return ControllerOutput(
            command=cmd,
            zmp_measured=zmp_meas,
            zmp_reference=zref,
            zmp_error=None if zmp_meas is None else zmp_meas - zref,
            zmp_model=zmodel,
            state=self.state,
            trunk_command=trunk,
            tick=tick,
            trunk_position_estimate=p_base,
        )

    def _approach_command(self, t: float) -> JointCommand:
        """IDLE: a minimum-jerk move to the plan's first sample q_1 over ``approach_time`` T,

            q(t) = q_0 + (q_1 - q_0) s(τ),   s = 10τ³ - 15τ⁴ + 6τ⁵,   τ = (t + Δt - t_0) / T

        (evaluated at the end of the tick, like every command), starting from the measured pose
        (after a reset) or the last command (a new plan while IDLE), so nothing jumps: a step to
        the plan's first pose made the stance feet slide ~3 cm in PyBullet, which shifted the
        whole walk against its reference.  Then q_1 is held."""
        target = self._q_first
        T = self.config.approach_time
        ap = self._approach
        if ap is None or not np.array_equal(ap[2], target):
            if self._last_safe is not None:
                q0 = self._last_safe.position
            elif self._q_obs is not None:
                q0 = self._q_obs
            else:
                q0 = target
            ap = (float(t), np.array(q0, dtype=float), target.copy())
            self._approach = ap
            _log.info("approaching the plan's first pose from t = %.3f s (%.2f s, max joint change %.3f rad)",
                      t, T, float(np.max(np.abs(target - ap[1]))))
        t0, q0, q1 = ap
        tau = 1.0 if T <= 0.0 else (t + self._dt - t0) / T
        if tau >= 1.0:
            return JointCommand(position=q1.copy(), velocity=np.zeros(12))
        tau = max(tau, 0.0)
        s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)
        ds = 30.0 * tau * tau * (1.0 - tau) ** 2 / T
        return JointCommand(position=q0 + (q1 - q0) * s, velocity=(q1 - q0) * ds)

    def held_command(self) -> JointCommand:
        """The command FAULT/FALLEN hold: the last safe one at rest (the first sample before any)."""
        cmd = self._last_safe
        if cmd is None:
            return JointCommand(position=self._q_first.copy(), velocity=np.zeros(12))
        return JointCommand(position=cmd.position.copy(), velocity=np.zeros(12))

    def _hold(self, why: str, t: float) -> ControllerOutput:
        """The last safe command (or the stand pose before any) with the reason."""
        cmd = self.held_command()
        last = self._last_output
        zref = last.zmp_reference if last is not None else self._zmp_first.copy()
        trunk = last.trunk_command if last is not None else TrunkCommand(np.zeros(3), np.zeros(3), np.zeros(2))
        return ControllerOutput(
            command=cmd,
            zmp_measured=None,
            zmp_reference=zref,
            zmp_error=None,
            zmp_model=zref,
            state=self.state,
            trunk_command=trunk,
            tick=last.tick if last is not None else -1,
            note=why,
        )

    def _trunk_estimate(self, obs: Observation, k: int) -> tuple[np.ndarray, np.ndarray]:
        if self.estimator is not None:
            self.estimate = self.estimator.update(obs)
            if self._p.config.trunk_state_source == "estimator":
                return self.estimate
        if self._p.config.trunk_state_source == "odom":
            return rotation_matrix_from_quat(obs.base_orientation), np.asarray(obs.base_position, dtype=float)
        R_imu = rotation_matrix_from_quat(obs.imu_orientation)
        g = self._grid
        if g is None:
            sup, p_sole = 0, np.array([0.0, 0.5 * self.robot.hip_width, 0.0])
        else:
            kk = min(k, self._kmax)
            sup = int(g.support[kk])
            p_sole = g.sole_p[kk, sup]
        side = SIDES[sup]
        _, p_fk = self._fk(side, obs.q[6 * sup : 6 * sup + 6])
        return R_imu, p_sole - R_imu @ p_fk


def _rotate(rv: np.ndarray, R: np.ndarray) -> np.ndarray:
    """exp([rv]×) R: ``R`` turned by the rotation vector ``rv`` [rad] (Rodrigues)."""
    th = float(np.linalg.norm(rv))
    if th <= 1e-12:
        return R
    a = rv / th
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return (np.eye(3) + math.sin(th) * K + (1.0 - math.cos(th)) * (K @ K)) @ R


def lowest_edge(robot: RobotParams, g: ReferenceGrid) -> np.ndarray:
    """(K, 2): height [m] of each planned sole's lowest edge, heel or toe, per grid tick (l, r)."""
    z_heel = g.sole_p[..., 2] + robot.heel_offset * g.sole_R[..., 2, 0]
    z_toe = g.sole_p[..., 2] + robot.toe_offset * g.sole_R[..., 2, 0]
    return np.minimum(z_heel, z_toe)


def edge_margin(robot: RobotParams, g: ReferenceGrid, margin: float) -> np.ndarray:
    """(K, 2): the shift m [m] of the ZMP the preview law aims at, p_ctrl = p_ref + m (beyond the thesis).

    The thesis' single-support ZMP (eq. 3.14-3.16) runs from the stance foot's heel edge to its
    toe edge with zero speed at both ends, so for ~150 ms after the double support and before the
    next one the reference sits within a few millimetres of an edge.  The real robot's ZMP
    (whole-body dynamics, tracking errors) can't follow it past the edge: the foot tips about
    it -- measured (table 7.1): the whole robot rocking back ~0.4 deg on the new stance heel for
    ~0.3 s after every double support, its ZMP on the heel edge 50 mm behind the reference.
    With the stance foot flat and the other in the air (single support), the reference's
    coordinate s along the stance foot's x axis x_f (s_heel = ``heel_offset``, s_toe =
    ``toe_offset`` from the sole origin) is pushed inside by

        m = ( max(0, s_heel + margin - s) - max(0, s - (s_toe - margin)) ) x_f,

    and m = 0 elsewhere (double support, start, end: there the reference must reach the edges).
    ``zmp_reference`` (and every error the controller reports) stays the plan's p_ref: the
    margin is a bias of at most ``margin`` at the ends of each single support that the walk
    pays to keep the stance foot from tipping (README "Status": 34.2 -> 28.2 mm x at 2 cm)."""
    out = np.zeros((g.size, 2))
    low = lowest_edge(robot, g)
    lowest = [low[:, 0], low[:, 1]]
    for i in range(2):
        R, p = g.sole_R[:, i], g.sole_p[:, i]
        xf = R[:, :2, 0] / np.linalg.norm(R[:, :2, 0], axis=1)[:, None]
        single = (np.abs(R[:, 2, 0]) <= 1e-3) & (lowest[i] < SWING_TOLERANCE) & (lowest[1 - i] > SWING_TOLERANCE)
        s = np.einsum("kj,kj->k", g.zmp - p[:, :2], xf)
        ms = np.maximum(0.0, robot.heel_offset + margin - s) - np.maximum(0.0, s - (robot.toe_offset - margin))
        out += np.where(single[:, None], ms[:, None] * xf, 0.0)
    return out


def _invalid_field(obs: Observation) -> str | None:
    """Name of the first non-finite field the controller uses, else None."""
    fields: tuple[tuple[str, Any], ...] = (
        ("q", obs.q),
        ("dq", obs.dq),
        ("wrench_l.force", obs.wrench_l.force),
        ("wrench_l.torque", obs.wrench_l.torque),
        ("wrench_r.force", obs.wrench_r.force),
        ("wrench_r.torque", obs.wrench_r.torque),
        ("imu_orientation", obs.imu_orientation),
        ("base_position", obs.base_position),
        ("base_orientation", obs.base_orientation),
        ("base_linear_velocity", obs.base_linear_velocity),
    )
    try:  # the common case: one check instead of ten (1-D float arrays, as the sim and the node give)
        if np.isfinite(np.concatenate([v for _, v in fields])).all():
            return None
    except (TypeError, ValueError):  # other shapes or types: the field-by-field check below
        pass
    for name, v in fields:
        a = np.asarray(v, dtype=float)
        if not np.isfinite(a).all():
            return name
    return None


def observation_is_finite(obs: Observation) -> bool:
    return _invalid_field(obs) is None


__all__ = [
    "ControllerConfig",
    "ControllerConfigError",
    "ControllerError",
    "ControllerOutput",
    "ControllerStats",
    "PreviewController",
    "Prepared",
    "RANGES",
    "TrunkCommand",
    "CONTROLLER_STATES",
]
