"""The assembled walk plan (thesis ch. 3-4 and 6.3-6.5): gait -> ZMP -> transitions -> feet and
trunk -> inverse kinematics -> joint velocities.

:func:`make_plan` runs the pipeline on the sample grid ``t_k = k · sample_time`` (plus the end
time, see :meth:`~heeltoe_planner.gait.Gait.sample_times`):

1. gait (eq. 3.1-3.3): footsteps and phases -- :func:`heeltoe_planner.gait.plan_gait`;
2. reference ZMP (eq. 3.14-3.22) -- :func:`heeltoe_planner.zmp_interpolation.interpolate_zmp`;
3. transition model (eq. 4.1-4.2): toe-off / heel-strike pitch and height --
   :func:`heeltoe_planner.transition.solve_transitions` (skipped for the flat-foot baseline),
   the pitch limited to ``max_foot_pitch`` (default :data:`MAX_FOOT_PITCH` = 0.6 rad: eq. 4.1
   gives 61.9° at table 7.1, beyond what the ankle can follow; see :func:`make_plan`);
4. feet (eq. 4.5, 4.8-4.9) -- :func:`heeltoe_planner.swing.foot_trajectories`;
5. trunk (eq. 4.3-4.7, 2.3-2.4) as one boundary value problem, starting and ending at rest --
   :func:`heeltoe_planner.three_mass.solve_trunk`;
6. joints: the sole pose relative to the (upright) trunk, ``R = Ry(φ)``, ``p = p_sole - p_trunk``,
   through the leg IK named by ``params.ik_method`` (6.4), vectorised over all samples; FK(q)
   is checked against every target and a plan that misses one by more than
   :data:`IK_POSITION_TOLERANCE` (1 mm) / :data:`IK_ORIENTATION_TOLERANCE` (0.01 rad) is refused;
7. joint velocities, eq. (6.12)-(6.13): ``q̇ = J(q)⁻¹ [v_sole - v_trunk; (0, φ̇, 0)]`` with the
   6x6 leg Jacobian relative to base_link (:mod:`heeltoe_model.joint_velocities`), from the
   feet's analytic velocities and the trunk's discrete ones.

Steps 6-7 (sole targets, IK, FK check, joint velocities) are :mod:`heeltoe_planner.plan_joints`.

The plan's first and last samples are the stand pose (feet flat under the hips, base_link at
``trunk_height``, knees bent; :func:`heeltoe_model.robot.stand_pose`), at rest.

The summary reports (and never asserts) the multi-body ZMP of the planned joint motion on the
real URDF mass distribution (Pinocchio, :meth:`RobotKinematics.whole_body_zmp`) against the
plan's reference: the three-mass model's modelling error.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from heeltoe_model.robot import RobotParams
from heeltoe_model.walk_params import InfeasibleGaitError, PlanningError, WalkParams
from heeltoe_msgs_py.contract import SIDES
from heeltoe_planner import swing
from heeltoe_planner.gait import Gait, plan_gait
from heeltoe_planner.plan_joints import (
    IK_ORIENTATION_TOLERANCE,
    IK_POSITION_TOLERANCE,
    KNEE_SINGULAR,
    _legs_ik,
    _legs_joint_velocities,
)
from heeltoe_planner.plan_summary import margin_summary, sole_summary, summary_head, zmp_error_summary
from heeltoe_planner.swing import SWING_HEIGHT, FootTrajectory, foot_trajectories
from heeltoe_planner.three_mass import PointMass, TrunkSolution, multi_mass_zmp, solve_trunk
from heeltoe_planner.transition import TransitionSolution, solve_transitions
from heeltoe_planner.whole_body import UPRIGHT, WHOLE_BODY_SENSITIVITY, plan_trunk, whole_body_correction

_log = logging.getLogger(__name__)

MAX_FOOT_PITCH = 0.6  # [rad] default limit of the toe-off / heel-strike pitch (see make_plan)
WHOLE_BODY_ITERATIONS = 3  # default passes of the whole-body ZMP correction (see whole_body_correction)
TRUNK_WHOLE_BODY, TRUNK_THREE_MASS = "whole_body", "three_mass"  # the trunk model a plan publishes
CONTACT_NAMES = {
    swing.CONTACT_SWING: "swing", swing.CONTACT_FLAT: "flat", swing.CONTACT_HEEL: "heel", swing.CONTACT_TOE: "toe",
}


@dataclass(frozen=True)
class Plan:
    """A complete walk plan sampled at ``t`` (N,) [s]; everything in ``odom`` (REP-103).

    zmp (N, 2): the reference ZMP the trunk tracks (the interpolated ZMP of ch. 3 plus the
    start/end rest correction of :mod:`heeltoe_planner.three_mass`) [m]; zmp_interpolated (N, 2):
    ch. 3's reference alone.  trunk_pos / trunk_vel / trunk_acc (N, 3): base_link position and
    its discrete derivatives [m, m/s, m/s²]; trunk_quat (N, 4) (x, y, z, w), upright.
    sole[side] (N, 4): x, y, z [m], pitch [rad] of ``<side>sole``; sole_vel[side] their rates;
    contact[side] (N,): 0 swing, 1 flat, 2 on the heel, 3 on the toe.  q, dq (N, 12): joint
    angles [rad] and velocities [rad/s] in JOINT_NAMES order.  transition: eq. (4.1)-(4.2)
    solution with residuals (None for the flat-foot baseline).  three_mass_zmp (N, 2): eq. (2.3)
    of the planned masses.  summary: figures (see :func:`make_plan`).
    """

    params: WalkParams
    robot: RobotParams
    gait: Gait
    zmp_traj: Any
    t: np.ndarray
    zmp: np.ndarray
    zmp_interpolated: np.ndarray
    trunk_pos: np.ndarray
    trunk_vel: np.ndarray
    trunk_acc: np.ndarray
    trunk_quat: np.ndarray
    sole: Mapping[str, np.ndarray]
    sole_vel: Mapping[str, np.ndarray]
    contact: Mapping[str, np.ndarray]
    q: np.ndarray
    dq: np.ndarray
    transition: TransitionSolution | None
    corrected_segments: Sequence[int]
    three_mass_zmp: np.ndarray
    feet: Mapping[str, FootTrajectory] = field(repr=False)
    trunk: TrunkSolution = field(repr=False)
    summary: Mapping[str, Any] = field(default_factory=dict)
    trunk_pos_three_mass: np.ndarray | None = field(default=None, repr=False)
    """base_link of the thesis' three-mass solution before the whole-body correction (N, 3)."""
    whole_body_zmp: np.ndarray | None = field(default=None, repr=False)
    """Multi-body ZMP (N, 2) of the final joint motion on the URDF (None if not computed)."""
    three_mass_zmp_published: np.ndarray | None = field(default=None, repr=False)
    """Eq. (2.3) of the published trunk (after the whole-body correction) and the feet (N, 2);
    ``three_mass_zmp`` is that of the pre-correction (thesis) trunk."""

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    @property
    def n_samples(self) -> int:
        return int(self.t.size)

    def footprints(self) -> list[np.ndarray]:
        """The sole rectangles (4, 2) of every footstep, both feet, in time order per foot."""
        return [fs.corners(self.robot) for s in SIDES for fs in self.gait.footsteps[s]]

    def summary_line(self) -> str:
        """One line for the log."""
        s = self.summary
        parts = [
            f"{'heel-toe' if self.params.heel_toe else 'flat-foot'} plan",
            f"{s['samples']} samples / {s['duration_s']:.2f} s",
            f"ZMP margin {1e3 * s['min_zmp_margin_m']:.1f} mm",
            f"three-mass ZMP err {1e3 * s['three_mass_zmp_error_max_m']:.2g} mm",
        ]
        if self.transition is not None:
            parts.append(
                f"θ_i {math.degrees(self.transition.theta_i):.1f}° z_i {1e3 * self.transition.z_i:.1f} mm"
                f" (residual {s['max_transition_residual_m']:.1e} m)"
            )
        if "whole_body_zmp_error_rms_m" in s:
            parts.append(
                f"whole-body ZMP err rms {1e3 * s['whole_body_zmp_error_rms_m']:.1f} / max "
                f"{1e3 * s['whole_body_zmp_error_max_m']:.1f} mm"
            )
        parts.append(f"planned in {s['planning_time_ms']:.0f} ms")
        return ", ".join(parts)


@dataclass(frozen=True)
class Motion:
    """The IK-free part of a plan (steps 1-5): gait, reference ZMP, transitions, feet, trunk.

    masses: the three-mass model's foot masses per side and the trunk ('trunk'); zmp3: their
    ZMP, eq. (2.3)-(2.4) (N, 2) [m]; stages: time per stage [ms].
    """

    params: WalkParams
    robot: RobotParams
    gait: Gait
    zmp_traj: Any
    t: np.ndarray
    zmp_ref: np.ndarray
    transition: TransitionSolution | None
    feet: Mapping[str, FootTrajectory]
    masses: Mapping[str, PointMass]
    trunk: TrunkSolution
    zmp3: np.ndarray
    stages: Mapping[str, float]


def _check_height(params: WalkParams, robot: RobotParams) -> None:
    h = params.trunk_height
    if h - robot.ankle_height >= robot.leg_length:
        raise InfeasibleGaitError(
            f"trunk_height = {h} m: the legs (l_t + l_s = {robot.leg_length} m) must bend to stand at that height "
            f"(trunk_height < {robot.leg_length + robot.ankle_height} m)"
        )


def plan_motion(
    params: WalkParams,
    robot: RobotParams,
    *,
    swing_height: float = SWING_HEIGHT,
    max_foot_pitch: float | None = MAX_FOOT_PITCH,
    dt: float | None = None,
    lateral_omega: float | None = None,
    rest_correction: bool = True,
) -> Motion:
    """Steps 1-5 of :func:`make_plan` (no IK) on the grid ``gait.sample_times(dt)``.

    ``lateral_omega`` [rad/s]: ω3 of the lateral ZMP (eq. 3.19; None: the default design, see
    :func:`heeltoe_planner.zmp_interpolation.interpolate_zmp`; π / t_s is the thesis' design, with
    the appendix-A correction where its parabola leaves the foot).  ``rest_correction=False``:
    the trunk BVP (eq. 4.4-4.7) with plain Dirichlet ends, as in the thesis (the trunk then
    starts and ends with a velocity)."""
    from heeltoe_planner.zmp_interpolation import interpolate_zmp

    if not isinstance(params, WalkParams):
        raise PlanningError(f"params must be a WalkParams, got {type(params).__name__}")
    stages: dict[str, float] = {}
    t0 = time.perf_counter()
    _check_height(params, robot)
    h = params.trunk_height
    gait = plan_gait(params, robot)
    t = gait.sample_times(dt)
    zmp_traj = interpolate_zmp(gait, robot, lateral_omega=lateral_omega)
    zmp_ref = np.asarray(zmp_traj.evaluate(t), dtype=float)
    t0 = _lap(stages, "gait_zmp", t0)
    transition = solve_transitions(robot, params.step_length, h, max_foot_pitch) if params.heel_toe else None
    t0 = _lap(stages, "transition", t0)
    feet = foot_trajectories(gait, t, transition, swing_height)
    masses: dict[str, PointMass] = {}
    for side, f in feet.items():
        pos, _, acc = f.point(0.0, robot.ankle_height)
        masses[side] = PointMass(robot.leg_mass, pos, acc)
    first, last = gait.phases[0].feet, gait.phases[-1].feet
    start_xy = (0.5 * (first["l_"].x + first["r_"].x), 0.5 * (first["l_"].y + first["r_"].y))
    end_xy = (0.5 * (last["l_"].x + last["r_"].x), 0.5 * (last["l_"].y + last["r_"].y))
    trunk = solve_trunk(
        t, zmp_ref, [masses["l_"], masses["r_"]], robot.trunk_mass, h, start_xy, end_xy,
        start_time=params.start_time if rest_correction else None,
        end_time=params.end_time if rest_correction else None,
    )
    masses["trunk"] = PointMass(robot.trunk_mass, trunk.pos, trunk.acc)
    zmp3 = multi_mass_zmp([masses["l_"], masses["trunk"], masses["r_"]])
    _lap(stages, "feet_trunk", t0)
    return Motion(params, robot, gait, zmp_traj, t, zmp_ref, transition, feet, masses, trunk, zmp3, stages)


def make_plan(
    params: WalkParams,
    robot: RobotParams,
    *,
    swing_height: float = SWING_HEIGHT,
    max_foot_pitch: float | None = MAX_FOOT_PITCH,
    whole_body: bool = True,
    whole_body_iterations: int = WHOLE_BODY_ITERATIONS,
    kinematics: Any = None,
    ik: Any = None,
    lateral_omega: float | None = None,
    rest_correction: bool = True,
) -> Plan:
    """Plan a walk (module docstring).  Raises :class:`PlanningError` / :class:`InfeasibleGaitError`.

    ``swing_height`` [m]: lift of the swing foot (:mod:`heeltoe_planner.swing`).
    ``max_foot_pitch`` [rad]: limit of the toe-off / heel-strike pitch (None: eq. 4.1 as it
    is).  Default :data:`MAX_FOOT_PITCH`: at table 7.1 eq. (4.1) gives θ_i = 61.9° (its only
    bent-knee root; the rear leg kneels), with which the swinging foot passes the ankle's
    joint limit (1.2 rad) and the double-support rotation needs > 20 rad/s; 0.6 rad is the
    smallest round value with which table 7.1 stays within the legs' reach (less pitch lowers
    the ankles at toe-off and heel strike and the leg runs out of reach by about 1 mm).
    ``whole_body``: also compute the multi-body ZMP of the joint motion with Pinocchio (the
    summary's ``whole_body_zmp_error_*``; all samples at once, a few ms).
    ``whole_body_iterations``: passes of :func:`whole_body_correction` (0: the thesis'
    three-mass trunk as it is; needs ``whole_body``).  The trunk then tracks the reference with
    the real mass distribution; ``trunk_pos_three_mass`` keeps the thesis' solution.
    ``lateral_omega`` / ``rest_correction``: see :func:`plan_motion` (None / True: the default
    design and the start/end rest correction; π / t_s and False: the thesis' model).
    ``summary["trunk_model"]`` names the trunk the plan publishes: ``whole_body`` (corrected)
    or ``three_mass`` (the thesis' trunk, ``whole_body_iterations`` = 0 or ``whole_body=False``).
    ``kinematics`` / ``ik``: reuse a :class:`RobotKinematics` / leg IK solver (built from ``robot`` otherwise).

    Summary keys: duration_s, samples, sample_time_s, heel_toe, ik_method, min_zmp_margin_m
    (signed distance of the reference ZMP to the support polygon, > 0 inside), max_transition_
    residual_m, three_mass_zmp_error_max_m (eq. 2.3 of the pre-correction trunk vs the reference),
    published_three_mass_zmp_error_max_m / _rms_m (of the published trunk), rest_correction_max_m, min_sole_height_m (lowest
    point of any sole), max_contact_edge_height_m (|height| of the edges in contact),
    max_joint_speed_rad_s, ik_fk_position_error_max_m / ik_fk_orientation_error_max_rad (the
    IK's worst miss, checked against the tolerances), whole_body_zmp_error_rms_m / _max_m, planning_time_ms (and per stage
    in timing_ms).
    """
    from heeltoe_model.inverse_kinematics import make_ik
    from heeltoe_model.kinematics import RobotKinematics

    tic = time.perf_counter()
    motion = plan_motion(
        params, robot, swing_height=swing_height, max_foot_pitch=max_foot_pitch,
        lateral_omega=lateral_omega, rest_correction=rest_correction,
    )
    stages: dict[str, float] = dict(motion.stages)
    t0 = time.perf_counter()
    gait, t, feet, trunk = motion.gait, motion.t, motion.feet, motion.trunk
    ik_solver = ik if ik is not None else make_ik(params.ik_method, robot)
    # the three-mass model's trunk point is base_link (robot.yaml's trunk_com_offset is 0; a
    # non-zero offset is left to the whole-body correction, which sees the real URDF)
    base_three_mass = trunk.pos
    kin = kinematics if kinematics is not None else RobotKinematics(robot)
    correct = whole_body and whole_body_iterations > 0
    base_pos, base_vel, base_acc, wb_zmp, wb_history, q_wb = plan_trunk(
        motion, kin, robot, whole_body_iterations if correct else 0, ik_solver)
    if correct:
        t0 = _lap(stages, "whole_body_correction", t0)
    q, ik_err, trig = _legs_ik(ik_solver, kin, feet, base_pos, t, gait, robot, params, known=q_wb)
    t0 = _lap(stages, "ik", t0)
    dq = _legs_joint_velocities(kin, feet, q, base_vel, trig)
    t0 = _lap(stages, "joint_velocities", t0)

    summary = _plan_summary(motion, rest_correction, bool(wb_history), dq, ik_err, base_acc)
    trunk_quat = np.tile(UPRIGHT, (t.size, 1))
    if whole_body:
        wb_zmp = _whole_body_summary(summary, kin, t, base_pos, trunk_quat, q, trunk.zmp, wb_zmp, wb_history, base_three_mass)
        t0 = _lap(stages, "whole_body_zmp", t0)
    zmp3_pub = _published_three_mass(motion, base_pos, base_acc, summary)
    summary["planning_time_ms"] = 1e3 * (time.perf_counter() - tic)
    summary["timing_ms"] = dict(stages)
    plan = _assemble_plan(motion, (base_pos, base_vel, base_acc, trunk_quat), q, dq, summary, wb_zmp, zmp3_pub)
    _log.info(plan.summary_line())
    return plan


def _lap(stages: dict[str, float], name: str, t0: float) -> float:
    """Records the milliseconds since ``t0`` as ``stages[name]``; returns the time now."""
    now = time.perf_counter()
    stages[name] = 1e3 * (now - t0)
    return now


def _published_three_mass(motion: Motion, base_pos: np.ndarray, base_acc: np.ndarray, summary: dict[str, Any]) -> np.ndarray:
    """The eq. (2.3) ZMP of the published trunk with the three-mass model's feet; adds its error
    against the reference to ``summary``."""
    robot, zmp = motion.robot, motion.trunk.zmp
    zmp3_pub = multi_mass_zmp(
        [motion.masses["l_"], PointMass(robot.trunk_mass, base_pos, base_acc), motion.masses["r_"]]
    )
    summary["published_three_mass_zmp_error_max_m"] = float(np.max(np.abs(zmp3_pub - zmp)))
    summary["published_three_mass_zmp_error_rms_m"] = float(np.sqrt(np.mean(np.sum((zmp3_pub - zmp) ** 2, axis=1))))
    return zmp3_pub


def _assemble_plan(
    motion: Motion, base: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray], q: np.ndarray, dq: np.ndarray,
    summary: dict[str, Any], wb_zmp: np.ndarray | None, zmp3_pub: np.ndarray,
) -> Plan:
    """The :class:`Plan` of ``motion`` with the published trunk ``base`` (pos, vel, acc, quat)."""
    base_pos, base_vel, base_acc, trunk_quat = base
    feet, trunk, zmp_traj = motion.feet, motion.trunk, motion.zmp_traj
    return Plan(
        params=motion.params, robot=motion.robot, gait=motion.gait, zmp_traj=zmp_traj, t=motion.t, zmp=trunk.zmp,
        zmp_interpolated=motion.zmp_ref, trunk_pos=base_pos, trunk_vel=base_vel, trunk_acc=base_acc,
        trunk_quat=trunk_quat, sole={s: f.pose for s, f in feet.items()}, sole_vel={s: f.vel for s, f in feet.items()},
        contact={s: f.contact for s, f in feet.items()}, q=q, dq=dq, transition=motion.transition,
        corrected_segments=tuple(getattr(zmp_traj, "corrected_segments", ())), three_mass_zmp=motion.zmp3, feet=feet,
        trunk=trunk, summary=summary, trunk_pos_three_mass=trunk.pos, whole_body_zmp=wb_zmp,
        three_mass_zmp_published=zmp3_pub,
    )


def _plan_summary(
    motion: Motion, rest_correction: bool, corrected: bool, dq: np.ndarray, ik_err: Mapping[str, float],
    base_acc: np.ndarray,
) -> dict[str, Any]:
    """:func:`make_plan`'s summary before the whole-body and published-trunk keys (its docstring)."""
    from heeltoe_planner.support_polygon import signed_distances

    params, robot, t, trunk, transition = motion.params, motion.robot, motion.t, motion.trunk, motion.transition
    mode = "thesis" if params.heel_toe else "hull"
    margin = signed_distances(motion.gait, t, trunk.zmp, mode=mode)
    summary: dict[str, Any] = {
        **summary_head(params, t, t.size),
        "trunk_model": TRUNK_WHOLE_BODY if corrected else TRUNK_THREE_MASS,
        "lateral_omega_rad_s": float(getattr(motion.zmp_traj, "lateral_omega", float("nan"))),
        "rest_correction": bool(rest_correction),
        **margin_summary(t, margin),
        "max_transition_residual_m": transition.max_residual if transition is not None else 0.0,
        **zmp_error_summary(motion.zmp3, trunk.zmp, trunk.correction),
        **sole_summary(robot, motion.feet),
        "max_joint_speed_rad_s": float(np.max(np.abs(dq))),
        "ik_fk_position_error_max_m": ik_err["position"],
        "ik_fk_orientation_error_max_rad": ik_err["orientation"],
        "max_trunk_acc_m_s2": float(np.max(np.linalg.norm(base_acc, axis=1))),
    }
    if transition is not None:
        summary.update({k: v for k, v in transition.summary().items() if k != "max_residual_m"})
    return summary


def _whole_body_summary(
    summary: dict[str, Any], kin: Any, t: np.ndarray, base_pos: np.ndarray, trunk_quat: np.ndarray, q: np.ndarray,
    zmp: np.ndarray, wb_zmp: np.ndarray | None, wb_history: list[float], base_three_mass: np.ndarray,
) -> np.ndarray:
    """Adds the multi-body ZMP's error against the reference ``zmp`` (and the correction's
    history, if any) to ``summary``; returns the whole-body ZMP (computed here unless given)."""
    if wb_zmp is None:
        wb_zmp = kin.whole_body_zmp(t, base_pos, trunk_quat, q)
    wb_err = np.linalg.norm(wb_zmp - zmp, axis=1)
    summary["whole_body_zmp_error_rms_m"] = float(np.sqrt(np.mean(wb_err * wb_err)))
    summary["whole_body_zmp_error_max_m"] = float(np.max(wb_err))
    if wb_history:
        summary["three_mass_whole_body_zmp_error_rms_m"] = wb_history[0]
        summary["whole_body_correction_rms_m"] = wb_history
        summary["whole_body_trunk_shift_max_m"] = float(np.max(np.abs(base_pos - base_three_mass)))
    return wb_zmp


def check_feasible(
    params: WalkParams, robot: RobotParams, max_foot_pitch: float | None = MAX_FOOT_PITCH
) -> TransitionSolution | None:
    """Quick feasibility check for parameter validation (no IK): gait, and the transition model
    for heel-toe walking.  Raises like :func:`make_plan`; returns the transition solution."""
    _check_height(params, robot)
    plan_gait(params, robot)
    if not params.heel_toe:
        return None
    return solve_transitions(robot, params.step_length, params.trunk_height, max_foot_pitch)


__all__ = [
    "Plan",
    "Motion",
    "make_plan",
    "plan_motion",
    "check_feasible",
    "MAX_FOOT_PITCH",
    "CONTACT_NAMES",
    "IK_POSITION_TOLERANCE",
    "IK_ORIENTATION_TOLERANCE",
    "KNEE_SINGULAR",
    "UPRIGHT",
    "WHOLE_BODY_SENSITIVITY",
    "whole_body_correction",
]
