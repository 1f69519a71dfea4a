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

   with e[k] the MEASURED error (``zmp_feedback=True``: the model error plus the low-passed
   disagreement of the measurement with the model ZMP of its tick, ``zmp_delay_ticks`` old;
   the model error when no foot is loaded) or the model error e_model = D δ - ε
   (``zmp_feedback=False``); anti-windup and the clip of δ at ``max_correction``, the clip of the
   measured e at ``zmp_error_limit`` and the propagation of missed ticks are in
   :mod:`heeltoe_controller.zmp_feedback`.  The state fed back through K_x is the controller's
   own cart state δ (the commanded correction, as in Kajita 2003's cart-table model); the sensor
   enters through the integral of e;
5. the command answering observation t_k is the desired state at t_{k+1}: corrected trunk =
   planned trunk[k+1] + (δx, δy, 0), legs by analytic IK of the planned sole poses relative to
   it, joint velocities = plan dq[k+1] + the IK correction's finite difference
   (:mod:`heeltoe_controller.leg_command`).

Beyond the thesis, on in ``config/controller.yaml`` and, except the first, off by default in
the core (docs/experiments.md has what each did to the PyBullet walk's ZMP error): the plan's own ZMP
from the multi-body model (``plan_zmp_model``, :class:`~heeltoe_controller.plan_zmp.PlanZmp`), the IDLE
approach (``approach_time``, :mod:`heeltoe_controller.approach`) and the walk aids of :mod:`heeltoe_controller.stabilizer`, each a
class the controller composes: the single-support ZMP edge margin (``zmp_edge_margin``, a
per-plan shift of the law's aim), foot force difference control (``force_control_*``), touchdown
adaptation (``touchdown_adaptation``), ankle damping control (``ankle_damping``,
``ankle_roll_damping``) and swing foot feedback (``swing_foot_feedback``).  What a plan
determines for them (contact segments, lowest sole edges, in-swing, load share, CoP targets) is
computed once per plan in :meth:`PreviewController.prepare` into a
:class:`~heeltoe_controller.stabilizer.ContactGeometry`; each tick updates the aids' state after
the preview law (:class:`~heeltoe_controller.stabilizer.walk_aids.WalkAids`), and the command's sole poses take their offsets.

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
from collections.abc import Mapping

import numpy as np

from heeltoe_controller.approach import MinimumJerkApproach
from heeltoe_controller.controller_config import (
    DEFAULT_STAND_HEIGHT,
    DONE,
    FALLEN,
    FAULT,
    IDLE,
    MAX_ZMP_DELAY_TICKS,
    WALKING,
    ControllerConfig,
    ControllerError,
)
from heeltoe_controller.controller_output import ControllerOutput, ControllerStats, TrunkCommand, held_output, tick_output
from heeltoe_controller.estimator import TrunkEstimator
from heeltoe_controller.fk_cache import LastFk
from heeltoe_controller.leg_command import LegCommand
from heeltoe_controller.observation_check import _invalid_field, command_is_finite, fall_reason
from heeltoe_controller.plan_preparation import Prepared, prepare_plan
from heeltoe_controller.plan_zmp import PlanZmp
from heeltoe_controller.preview_control import PreviewGains, PreviewLaw
from heeltoe_controller.reference import ReferenceGrid, ReferenceTrajectory
from heeltoe_controller.stabilizer.walk_aids import WalkAids
from heeltoe_controller.trunk_pose import trunk_pose
from heeltoe_controller.zmp_feedback import propagate_missed, saturating_step, zmp_error
from heeltoe_controller.zmp_measurement import ankle_poses, measure_zmp
from heeltoe_model.robot import RobotParams, stand_pose
from heeltoe_msgs_py.types import JointCommand, Observation

_log = logging.getLogger(__name__)

_CURRENT = object()


class PreviewController:
    """See the module docstring.  ``reference`` may be None (stand until one is set)."""

    def __init__(
        self,
        robot: RobotParams,
        reference: ReferenceTrajectory | None = None,
        config: ControllerConfig | None = None,
        kinematics: object | None = None,
    ) -> None:
        from heeltoe_model.kinematics import RobotKinematics

        self.robot = robot
        self.kinematics = kinematics if kinematics is not None else (
            reference.kinematics if reference is not None else RobotKinematics(robot)
        )
        # leg FK of the measured joints, once per tick for the estimator and the measured ZMP
        self._fk = LastFk(self.kinematics.geometry.fk)  # type: ignore[attr-defined]
        self.estimator: TrunkEstimator | None = None
        self.estimate: tuple[np.ndarray, np.ndarray] | None = None  # the estimator's last (R, p)
        self._stand = stand_pose(robot, DEFAULT_STAND_HEIGHT)
        self.stats = ControllerStats()
        self.state = IDLE
        self._meas_filt = np.zeros(2)
        self._state_before_fault = IDLE
        self._resume_pending = False  # a walk paused by FAULT: re-anchor t0 at the next tick
        self._t0: float | None = None
        self._k_prev = -1
        self._zmp_model_hist = np.zeros((MAX_ZMP_DELAY_TICKS + 1, 2))  # ring buffer by tick
        self._last_output: ControllerOutput | None = None
        self._last_safe: JointCommand | None = None
        self.plan_zmp = PlanZmp()  # p_plan of a grid (the whole-body one kept per grid)
        self.approach = MinimumJerkApproach()  # IDLE: to the plan's first sample
        # the walk aids (heeltoe_controller.stabilizer), configured and given the plan by _install
        self.aids = a = WalkAids()
        # step 5: the IK command of the corrected sole targets (it applies the aids' sole offsets)
        self.legs = LegCommand(robot, a.force_difference, a.touchdown, a.ankle_damping, a.swing_feedback)
        self._base_meas: tuple[np.ndarray, np.ndarray] | None = None  # measured (R, p) of base_link at t_k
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
    def grid(self) -> ReferenceGrid | None:
        """The control grid of the running reference (read-only use: the step monitor)."""
        return self._grid

    @property
    def gains(self) -> PreviewGains:
        return self._p.gains

    @property
    def prepared(self) -> Prepared:
        return self._p

    @property
    def foot_forces(self) -> np.ndarray:
        """(2,) [N]: the vertical ground forces of the feet (l, r) of the last tick (a copy)."""
        return self._fz.copy()

    @property
    def zmp_model_history(self) -> np.ndarray:
        """(MAX_ZMP_DELAY_TICKS + 1, 2) [m]: the model ZMP of the last ticks, a ring buffer by
        plan tick (row k mod its length), which a delayed measurement is compared with (a copy)."""
        return self._zmp_model_hist.copy()

    def prepare(self, config: ControllerConfig, reference: ReferenceTrajectory | None | object = _CURRENT) -> Prepared:
        """Gains (and the reference on the control grid) for ``config``; pure, thread-safe.

        ``reference`` defaults to the current one.
        """
        ref = self._p.reference if reference is _CURRENT else reference
        return prepare_plan(self.robot, config, ref, self.plan_zmp)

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
        self.aids.prepare(p.config, p.contact)
        if p.grid is not None:
            g = p.grid
            self._grid = g
            self._last_k = g.n_plan - 1
            self._kmax = g.size - 1
            self._q_first = g.q[0].copy()
            self._zmp_first = g.zmp[0].copy()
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
        self.approach.clear()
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
        self.legs.reset()
        self.aids.reset()
        self._set_state(WALKING, f"start at t = {t:.3f} s")

    def approach_remaining(self, t: float) -> float:
        """Time [s] until the IDLE approach to the plan's first sample is complete (0: there).

        Before the first IDLE tick (no approach begun yet) this is the whole ``approach_time``."""
        if self.state != IDLE or self._p.reference is None or self.config.approach_time <= 0.0:
            return 0.0
        return self.approach.remaining(t, self._q_first, self.config.approach_time)

    def set_fault(self, reason: str, t: float | None = None) -> None:
        """Enter FAULT (hold the last safe command) -- the node calls this on stale sensors."""
        self.stats.last_reason = reason
        if self.state in (FAULT, FALLEN):
            return
        self._state_before_fault = self.state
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
        self._set_state(self._state_before_fault, "sensors fresh again")

    def reset(self) -> None:
        """Back to IDLE (also from FALLEN), integral and correction cleared."""
        self.law.reset()
        self._meas_filt = np.zeros(2)
        self._t0 = None
        self._k_prev = -1
        self.legs.reset()
        self._resume_pending = False
        self._state_before_fault = IDLE
        self.approach.clear()  # a new episode: approach the plan again from the measured pose
        self._last_safe = None
        self.aids.reset()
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
        why = fall_reason(R_base, p_base, self._p.config.fall_tilt, self._p.config.fall_height)
        if why is not None:
            self.stats.last_reason = why
            self._set_state(FALLEN, why)
            return self._hold(why, t)
        # 3. measured ZMP
        poses = ankle_poses(self._fk, obs.q, R_base, p_base, self.robot.ankle_height)
        self._q_obs = obs.q
        self._fz[0] = float(poses["l_"][0][2] @ obs.wrench_l.force)
        self._fz[1] = float(poses["r_"][0][2] @ obs.wrench_r.force)
        meas = measure_zmp({"l_": obs.wrench_l, "r_": obs.wrench_r}, poses, self._thr)
        zmp_meas = None if meas is None else meas.zmp
        if meas is None:
            self.stats.zmp_undefined += 1
        # 4./5. by state
        if self.state == WALKING and g is not None:
            out = self._walk_tick(k, zmp_meas, p_base, {} if meas is None else meas.cop, poses)
        else:
            out = self._static_output(zmp_meas, t, p_base)
        if not command_is_finite(out.command):
            self.stats.invalid_observations += 1
            return self._hold("command not finite", t)
        self._last_safe = out.command
        self._last_output = out
        return out

    def _walk_tick(
        self,
        k: int,
        zmp_meas: np.ndarray | None,
        p_base: np.ndarray,
        cop: Mapping[str, np.ndarray],
        poses: Mapping[str, tuple[np.ndarray, np.ndarray]],
    ) -> ControllerOutput:
        g, law, d = self._grid, self.law, self._d
        eps, deps, zc = self._p.eps, self._p.deps, self._p.zmp_ctrl
        assert eps is not None and deps is not None and zc is not None
        n = self._n
        if k <= self._k_prev and self._last_output is not None:
            return self._last_output  # same tick again: the same answer
        # catch up on missed ticks with the model error (no measurement for them)
        start = self._k_prev + 1
        if k - start > 0:
            self.stats.missed_ticks += k - start
            propagate_missed(law, d, eps, deps, zc, self._zmp_model_hist, start, k, n)
        self._k_prev = k
        cfg = self._p.config
        e, zmp_model, self._meas_filt = zmp_error(law, d, eps, zc, self._zmp_model_hist, k, cfg, zmp_meas, self._meas_filt)
        if saturating_step(law, e, deps[k + 1 : k + 1 + n], cfg.max_correction):
            self.stats.saturated_corrections += 1
        X = law.X
        k1 = min(k + 1, self._kmax)
        self.aids.update(k, k1, self._fz, cop, poses)  # the walk aids (each does nothing when off)
        cmd, trunk = self._command(k1, X[0], X[1])
        if k1 >= self._last_k:
            self._set_state(DONE, "end of the plan")
        return tick_output(cmd, zmp_meas, g.zmp[k].copy(), zmp_model, self.state, trunk, k, p_base)

    def _command(self, k1: int, delta: np.ndarray, delta_vel: np.ndarray) -> tuple[JointCommand, TrunkCommand]:
        base_meas = self._base_meas if self.state == WALKING else None
        return self.legs.command(self._grid, k1, delta, delta_vel, base_meas, self._dt, self.stats)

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
            q_from = self._last_safe.position if self._last_safe is not None else self._q_obs
            cmd = self.approach.command(
                t, self._dt, self._q_first, self.config.approach_time, self._q_first if q_from is None else q_from
            )
            if g is not None:
                trunk = TrunkCommand(g.trunk_pos[0].copy(), np.zeros(3), np.zeros(2))
            else:
                trunk = TrunkCommand(np.array([0.0, 0.0, DEFAULT_STAND_HEIGHT]), np.zeros(3), np.zeros(2))
            zref = self._zmp_first.copy()
            zmodel = zref.copy()
            tick = -1
        return tick_output(cmd, zmp_meas, zref, zmodel, self.state, trunk, tick, p_base)

    def held_command(self) -> JointCommand:
        """The command FAULT/FALLEN hold: the last safe one at rest (the first sample before any)."""
        cmd = self._last_safe
        if cmd is None:
            return JointCommand(position=self._q_first.copy(), velocity=np.zeros(12))
        return JointCommand(position=cmd.position.copy(), velocity=np.zeros(12))

    def _hold(self, why: str, t: float) -> ControllerOutput:
        """The last safe command (or the stand pose before any) with the reason."""
        return held_output(self.held_command(), self._last_output, self._zmp_first, self.state, why)

    def _trunk_estimate(self, obs: Observation, k: int) -> tuple[np.ndarray, np.ndarray]:
        if self.estimator is not None:
            self.estimate = self.estimator.update(obs)
            if self._p.config.trunk_state_source == "estimator":
                return self.estimate
        return trunk_pose(obs, self._p.config.trunk_state_source, self._fk, self._grid, k, self.robot.hip_width)

