r"""Footstep plans with yaw: turning in place, curved walks, side steps (issue #14, beyond the thesis).

The thesis plans one straight walk (eq. 3.1-3.3: every footstep at yaw 0, the feet at y = ±w/2)
and names turning as future work.  :func:`plan_footsteps` plans the walk for an explicit list
of footsteps (x, y, yaw and side each, in ``odom``) with the same pipeline as
:func:`heeltoe_planner.plan.make_plan` -- gait, reference ZMP, transitions, feet, three-mass
trunk, IK, joint velocities -- with every x-aligned step generalised to the foot's own frame:

* **Gait** (section 2.3): the same timeline (start, SS_k / DS_k per footstep, end), the footsteps
  taken from the list; :func:`check_footsteps` refuses, with the reason, what the legs can't do
  (yaw between the feet beyond ``max_step_yaw``, feet that would cross or collide at landing or
  during the swing, steps longer than ``step_length`` or wider than ``step_width +
  max_lateral_step``).
* **Support polygons** (eq. 3.4-3.13): :mod:`heeltoe_planner.support_polygon` builds them from
  :meth:`Footstep.corners` / ``toe_edge`` / ``heel_edge``, which are already in the foot's
  (yawed) frame; a DS without heel-toe roll is marked ``last_step`` (the rear foot stays flat:
  hull of the rear sole and the front heel edge, like the thesis' closing step).
* **Reference ZMP** (eq. 3.14's via points in each foot's frame): in SS the ZMP rolls from the
  support foot's heel to its toe (or to its centre if the next DS does not roll) on a line
  ``ZMP_INSET`` inside the foot's inner edge; in DS it crosses from the rear foot's last via
  point to the front foot's heel.  Every segment is the half-cosine of eq. (3.15)-(3.17) with
  zero end slopes (``ẋ_a = 0``), applied to the 2-D point, so the ZMP is C¹ and, the via points
  lying in the convex polygons, inside them.  The thesis' lateral quadratic / cosine pair
  (eq. 3.18-3.21) assumes parallel feet at ±w/2 and is not used here.
* **Transitions** (eq. 4.1-4.2): solved per DS for the forward distance between the two sole
  frames (in the mean heading of the feet); a DS rolls (toe-off behind, heel strike in front)
  when that distance is at least ``MIN_HEEL_TOE_STEP`` and ``heel_toe`` is on, else both feet
  stay flat.  The rotations of eq. (4.8) act about each foot's own (yawed) toe / heel edge.
* **Swing** (eq. 4.5): x and y of the sole frame follow the cycloid from the lift-off pose to the
  landing pose, the height the cycloid plus the lift, pitch AND yaw the cycloid.
* **Trunk** (eq. 4.3-4.7): the BVP of :func:`heeltoe_planner.three_mass.solve_trunk` on the
  yawed feet's masses; its yaw is the mean of the two feet's yaws (so each hip yaw joint takes
  half of the angle between the feet).
* **IK** (6.4): the sole targets relative to the yawed trunk, ``R = Rz(ψ_f - ψ_b) Ry(φ)``,
  ``p = Rz(-ψ_b) (p_f - p_b)``; joint velocities (6.12)-(6.13) from the relative twist.

Zero yaw is not routed through here: :func:`make_plan` keeps today's arithmetic for the table
7.1 walk.

This module holds the trunk orientation, the IK targets and :func:`plan_footsteps`; the gait and
its checks are in :mod:`heeltoe_planner.turning_gait`, the reference ZMP in
:mod:`heeltoe_planner.turning_zmp` and the sole trajectories in :mod:`heeltoe_planner.turning_feet`
(their public names are re-exported here).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from heeltoe_model.footstep import LEFT, RIGHT, Footstep
from heeltoe_model.robot import RobotParams
from heeltoe_model.walk_params import InfeasibleGaitError, PlanningError, WalkParams
from heeltoe_msgs_py.contract import SIDES
from heeltoe_planner.gait import Gait
from heeltoe_planner.plan import MAX_FOOT_PITCH, TRUNK_THREE_MASS, TRUNK_WHOLE_BODY
from heeltoe_planner.plan_joints import solve_leg
from heeltoe_planner.plan_summary import margin_summary, sole_summary, summary_head, zmp_error_summary
from heeltoe_planner.swing import SWING_HEIGHT
from heeltoe_planner.turning_feet import YawedFootTrajectory, footstep_trajectories
from heeltoe_planner.turning_gait import (
    check_footsteps,
    footstep_gait,
    mark_flat_ds,
    relative_pose,
    rolling_transitions,
    stand_feet,
)
from heeltoe_planner.turning_zmp import FootstepZmp, footstep_zmp


# ---- trunk orientation and IK targets -----------------------------------------------------------
def yaw_quaternions(yaw: np.ndarray) -> np.ndarray:
    """(x, y, z, w) quaternions (N, 4) of rotations by ``yaw`` about +z."""
    h = 0.5 * np.asarray(yaw, dtype=float)
    return np.column_stack([np.zeros(h.size), np.zeros(h.size), np.sin(h), np.cos(h)])


def sole_targets(foot: YawedFootTrajectory, base_pos: np.ndarray, base_yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R (N,3,3), p (N,3)) of a yawed sole relative to the yawed upright trunk (6.4 targets)."""
    n = base_pos.shape[0]
    rel = foot.yaw - base_yaw
    cz, sz = np.cos(rel), np.sin(rel)
    cp, sp = np.cos(foot.pose[:, 3]), np.sin(foot.pose[:, 3])
    R = np.zeros((n, 3, 3))  # Rz(rel) Ry(φ)
    R[:, 0, 0], R[:, 0, 1], R[:, 0, 2] = cz * cp, -sz, cz * sp
    R[:, 1, 0], R[:, 1, 1], R[:, 1, 2] = sz * cp, cz, sz * sp
    R[:, 2, 0], R[:, 2, 2] = -sp, cp
    d = foot.pose[:, :3] - base_pos
    cb, sb = np.cos(base_yaw), np.sin(base_yaw)
    p = np.column_stack([cb * d[:, 0] + sb * d[:, 1], -sb * d[:, 0] + cb * d[:, 1], d[:, 2]])
    return R, p


def relative_twist(
    foot: YawedFootTrajectory, base_pos: np.ndarray, base_vel: np.ndarray, base_yaw: np.ndarray, base_yaw_rate: np.ndarray
) -> np.ndarray:
    """[v; ω] (N, 6) of the sole relative to the yawed trunk, in base_link axes (eq. 6.12's ẋ)."""
    d = foot.pose[:, :3] - base_pos
    v = foot.vel[:, :3] - base_vel
    v = v - np.column_stack([-base_yaw_rate * d[:, 1], base_yaw_rate * d[:, 0], np.zeros(d.shape[0])])  # - ω_b × d
    cb, sb = np.cos(base_yaw), np.sin(base_yaw)
    rel = foot.yaw - base_yaw
    out = np.zeros((d.shape[0], 6))
    out[:, 0], out[:, 1], out[:, 2] = cb * v[:, 0] + sb * v[:, 1], -sb * v[:, 0] + cb * v[:, 1], v[:, 2]
    dph = foot.vel[:, 3]
    out[:, 3], out[:, 4] = -np.sin(rel) * dph, np.cos(rel) * dph  # φ̇ Rz(ψ_f - ψ_b) e_y
    out[:, 5] = foot.yaw_vel - base_yaw_rate
    return out


def _ik_yawed(
    ik_solver: Any,
    feet: Mapping[str, YawedFootTrajectory],
    base_pos: np.ndarray,
    base_yaw: np.ndarray,
    rotations: dict[str, np.ndarray] | None = None,
    saturated: list[bool] | None = None,
) -> np.ndarray:
    """IK of both legs for the yawed trunk; ``rotations``: the sole orientations of
    :func:`sole_targets` per side, filled on the first call and reused (they depend on the feet
    and the trunk's yaw only, which the whole-body correction does not change); ``saturated``:
    gets whether the solver saturated a sample (see :func:`heeltoe_planner.plan_joints._ik_all`)."""
    q = np.zeros((base_pos.shape[0], 12))
    any_saturated = False
    for j, side in enumerate(SIDES):
        if rotations is not None and side in rotations:
            # sole_targets' position with the kept rotations (the same arithmetic)
            R, cb, sb = rotations[side], rotations["cos_yaw"], rotations["sin_yaw"]
            d = feet[side].pose[:, :3] - base_pos
            p_rel = np.column_stack([cb * d[:, 0] + sb * d[:, 1], -sb * d[:, 0] + cb * d[:, 1], d[:, 2]])
        else:
            R, p_rel = sole_targets(feet[side], base_pos, base_yaw)
            if rotations is not None:
                rotations[side] = R
                rotations["cos_yaw"], rotations["sin_yaw"] = np.cos(base_yaw), np.sin(base_yaw)
        q[:, 6 * j : 6 * j + 6], sat = solve_leg(ik_solver, side, R, p_rel)
        any_saturated |= sat
    if saturated is not None:
        saturated.append(any_saturated)
    return q


def whole_body_correction_yawed(
    t: np.ndarray,
    base_pos: np.ndarray,
    base_yaw: np.ndarray,
    feet: Mapping[str, YawedFootTrajectory],
    zmp_target: np.ndarray,
    kin: Any,
    iterations: int,
) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """:func:`heeltoe_planner.plan.whole_body_correction` with the yawed trunk and feet: shift
    the trunk so the multi-body ZMP of the joint motion (Pinocchio, the URDF's masses) tracks the
    reference (the same cart-table BVP per pass).  Returns (base_pos, whole-body ZMP, RMS error
    per pass)."""
    from heeltoe_model.inverse_kinematics import AnalyticLegIK
    from heeltoe_model.kinematics import whole_body_zmp_evaluator
    from heeltoe_planner.plan import WHOLE_BODY_SENSITIVITY
    from heeltoe_planner.three_mass import solve_trunk

    sat = AnalyticLegIK(kin.robot, saturate=True)
    pos = np.array(base_pos, dtype=float)
    quat = yaw_quaternions(base_yaw)
    rotations: dict[str, np.ndarray] = {}
    q = _ik_yawed(sat, feet, pos, base_yaw, rotations)
    z_c = float(kin.com(pos[0], quat[0], q[0])[2])
    wb_of = whole_body_zmp_evaluator(kin, t, quat)
    wb = wb_of(pos, q)
    history: list[float] = []
    for _ in range(max(0, int(iterations))):
        e = wb - zmp_target
        history.append(float(np.sqrt(np.mean(np.sum(e * e, axis=1)))))
        rhs = -e / WHOLE_BODY_SENSITIVITY
        pos[:, :2] += solve_trunk(t, rhs, (), 1.0, z_c, tuple(rhs[0]), tuple(rhs[-1])).pos[:, :2]
        q = _ik_yawed(sat, feet, pos, base_yaw, rotations)
        wb = wb_of(pos, q)
    e = wb - zmp_target
    history.append(float(np.sqrt(np.mean(np.sum(e * e, axis=1)))))
    return pos, wb, history


def plan_footsteps(
    steps: Sequence[Footstep],
    params: WalkParams,
    robot: RobotParams,
    *,
    start: Mapping[str, Footstep] | None = None,
    swing_height: float = SWING_HEIGHT,
    max_foot_pitch: float | None = MAX_FOOT_PITCH,
    kinematics: Any = None,
    ik: Any = None,
    whole_body_iterations: int = 0,
) -> Any:
    """Plan the walk over an explicit footstep list (module docstring); returns a
    :class:`heeltoe_planner.plan.Plan` (``feet`` are :class:`YawedFootTrajectory`, ``trunk_quat``
    yaws, ``zmp_traj`` a :class:`FootstepZmp`).  ``start``: the feet at t = 0 (default the stand
    pose); ``steps``: the footsteps in the order they are taken (the feet alternate); the
    timing (start, step, DSR, end), trunk height, heel-toe, IK method and the limits come from
    ``params``.  ``whole_body_iterations``: passes of :func:`whole_body_correction_yawed`
    (0: the three-mass trunk as it is).  Raises :class:`PlanningError` / :class:`InfeasibleGaitError` with the reason."""
    from heeltoe_model.inverse_kinematics import make_ik
    from heeltoe_model.kinematics import RobotKinematics
    from heeltoe_planner.plan import Plan

    if not isinstance(params, WalkParams):
        raise PlanningError(f"params must be a WalkParams, got {type(params).__name__}")
    tic = time.perf_counter()
    gait, rolling, t, zmp_traj, zmp_ref, feet, masses, trunk, zmp3 = _footstep_motion(
        steps, params, robot, start, swing_height, max_foot_pitch
    )
    base_yaw = 0.5 * (feet[LEFT].yaw + feet[RIGHT].yaw)
    base_yaw_rate = 0.5 * (feet[LEFT].yaw_vel + feet[RIGHT].yaw_vel)
    ik_solver = ik if ik is not None else make_ik(params.ik_method, robot)
    kin = kinematics if kinematics is not None else RobotKinematics(robot)
    base_pos, base_vel, base_acc, wb_zmp, wb_history = _yawed_trunk(t, trunk, base_yaw, feet, kin, whole_body_iterations)
    q, dq = _yawed_joints(feet, base_pos, base_vel, base_yaw, base_yaw_rate, kin, ik_solver)
    sol0 = next(iter(rolling.values()), None)
    summary = _footstep_summary(params, robot, gait, t, feet, trunk, zmp3, rolling, q, dq, base_acc, len(steps))
    summary["trunk_model"] = TRUNK_WHOLE_BODY if wb_history else TRUNK_THREE_MASS  # as make_plan's
    if wb_history:
        summary["three_mass_whole_body_zmp_error_rms_m"] = wb_history[0]
        summary["whole_body_correction_rms_m"] = wb_history
    summary["planning_time_ms"] = 1e3 * (time.perf_counter() - tic)
    summary["timing_ms"] = {}
    return Plan(
        params=params, robot=robot, gait=gait, zmp_traj=zmp_traj, t=t, zmp=trunk.zmp, zmp_interpolated=zmp_ref,
        trunk_pos=base_pos, trunk_vel=base_vel, trunk_acc=base_acc, trunk_quat=yaw_quaternions(base_yaw),
        sole={s: f.pose for s, f in feet.items()}, sole_vel={s: f.vel for s, f in feet.items()},
        contact={s: f.contact for s, f in feet.items()}, q=q, dq=dq, transition=sol0, corrected_segments=(),
        three_mass_zmp=zmp3, feet=feet, trunk=trunk, summary=summary, trunk_pos_three_mass=trunk.pos,
        whole_body_zmp=wb_zmp,
    )


def _footstep_motion(
    steps: Sequence[Footstep], params: WalkParams, robot: RobotParams, start: Mapping[str, Footstep] | None,
    swing_height: float, max_foot_pitch: float | None,
) -> tuple[Gait, dict[int, Any], np.ndarray, FootstepZmp, np.ndarray, dict[str, YawedFootTrajectory],
           dict[str, Any], Any, np.ndarray]:
    """Steps 1-5 of :func:`plan_footsteps` (no IK): gait, rolling transitions (eq. 4.1-4.2),
    sample times, reference ZMP, feet, the foot masses, the three-mass trunk (eq. 4.3-4.7, at
    rest at both ends) and its eq. (2.3) ZMP."""
    from heeltoe_planner.plan import _check_height
    from heeltoe_planner.three_mass import PointMass, multi_mass_zmp, solve_trunk

    max_pitch = max_foot_pitch
    _check_height(params, robot)
    gait = footstep_gait(list(steps), params, robot, start)
    rolling = rolling_transitions(gait, robot, params.heel_toe, max_pitch)
    gait = mark_flat_ds(gait, rolling)
    t = gait.sample_times()
    zmp_traj = footstep_zmp(gait, rolling)
    zmp_ref = zmp_traj.evaluate(t)
    feet = footstep_trajectories(gait, t, rolling, swing_height)
    masses = {}
    for side, f in feet.items():
        pos, _, acc = f.point(0.0, robot.ankle_height)
        masses[side] = PointMass(robot.leg_mass, pos, acc)
    first, last = gait.phases[0].feet, gait.phases[-1].feet
    start_xy = (0.5 * (first[LEFT].x + first[RIGHT].x), 0.5 * (first[LEFT].y + first[RIGHT].y))
    end_xy = (0.5 * (last[LEFT].x + last[RIGHT].x), 0.5 * (last[LEFT].y + last[RIGHT].y))
    h = params.trunk_height
    trunk = solve_trunk(
        t, zmp_ref, [masses[LEFT], masses[RIGHT]], robot.trunk_mass, h, start_xy, end_xy,
        start_time=params.start_time, end_time=params.end_time,
    )
    zmp3 = multi_mass_zmp([masses[LEFT], PointMass(robot.trunk_mass, trunk.pos, trunk.acc), masses[RIGHT]])
    return gait, rolling, t, zmp_traj, zmp_ref, feet, masses, trunk, zmp3


def _yawed_trunk(
    t: np.ndarray, trunk: Any, base_yaw: np.ndarray, feet: Mapping[str, YawedFootTrajectory], kin: Any,
    whole_body_iterations: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None, list[float]]:
    """The trunk :func:`plan_footsteps` publishes: the three-mass ``trunk`` or (with
    ``whole_body_iterations`` > 0) its :func:`whole_body_correction_yawed` with discrete
    velocities and accelerations; returns (pos, vel, acc, whole-body ZMP or None, RMS per pass)."""
    base_pos, base_vel, base_acc = trunk.pos, trunk.vel, trunk.acc
    n = t.size
    wb_zmp: np.ndarray | None = None
    wb_history: list[float] = []
    if whole_body_iterations > 0:
        from heeltoe_model.finite_difference import first_difference, second_difference

        base_pos, wb_zmp, wb_history = whole_body_correction_yawed(
            t, trunk.pos, base_yaw, feet, trunk.zmp, kin, whole_body_iterations
        )
        base_vel = np.column_stack([first_difference(t, base_pos[:, :2]), np.zeros(n)])
        base_acc = np.column_stack([second_difference(t, base_pos[:, :2]), np.zeros(n)])
    return base_pos, base_vel, base_acc, wb_zmp, wb_history


def _yawed_joints(
    feet: Mapping[str, YawedFootTrajectory], base_pos: np.ndarray, base_vel: np.ndarray, base_yaw: np.ndarray,
    base_yaw_rate: np.ndarray, kin: Any, ik_solver: Any,
) -> tuple[np.ndarray, np.ndarray]:
    """Joint angles (6.4) and velocities (eq. 6.12-6.13) (N, 12) of both legs for the yawed soles
    relative to the yawed trunk; raises InfeasibleGaitError where the IK fails."""
    from heeltoe_model.inverse_kinematics import IKError
    from heeltoe_planner.plan_joints import _joint_velocities

    n = base_pos.shape[0]
    q = np.zeros((n, 12))
    dq = np.zeros((n, 12))
    for j, side in enumerate(SIDES):
        R, p_rel = sole_targets(feet[side], base_pos, base_yaw)
        try:
            q[:, 6 * j : 6 * j + 6] = ik_solver.solve_many(side, R, p_rel)
        except IKError as err:
            raise InfeasibleGaitError(f"inverse kinematics (6.4) fails for the {side} leg of the footstep plan: {err}") from err
        twist = relative_twist(feet[side], base_pos, base_vel, base_yaw, base_yaw_rate)
        dq[:, 6 * j : 6 * j + 6] = _joint_velocities(kin, side, q[:, 6 * j : 6 * j + 6], twist)
    return q, dq


def _footstep_summary(
    params: WalkParams, robot: RobotParams, gait: Gait, t: np.ndarray, feet: Mapping[str, YawedFootTrajectory],
    trunk: Any, zmp3: np.ndarray, rolling: Mapping[int, Any], q: np.ndarray, dq: np.ndarray, base_acc: np.ndarray,
    footsteps: int,
) -> dict[str, Any]:
    """:func:`plan_footsteps`' summary before the trunk-model and timing keys."""
    from heeltoe_planner.support_polygon import signed_distances

    n = t.size
    mode = "thesis" if params.heel_toe else "hull"
    margin = signed_distances(gait, t, trunk.zmp, mode=mode)
    return {
        **summary_head(params, t, n),
        "footsteps": footsteps,
        "rolling_steps": len(rolling),
        **margin_summary(t, margin),
        **zmp_error_summary(zmp3, trunk.zmp, trunk.correction),
        **sole_summary(robot, feet),
        "max_joint_speed_rad_s": float(np.max(np.abs(dq))),
        "max_hip_yaw_rad": float(np.max(np.abs(q[:, [0, 6]]))),
        "max_trunk_acc_m_s2": float(np.max(np.linalg.norm(base_acc, axis=1))),
        "max_transition_residual_m": max((s.max_residual for s in rolling.values()), default=0.0),
    }


def straight_footsteps(params: WalkParams) -> list[Footstep]:
    """The footsteps of the table 7.1 walk (eq. 3.1-3.3) as a list (right foot first)."""
    n, l_step, w = int(params.n_steps), params.step_length, params.step_width
    out = []
    for k in range(1, n + 1):
        side = RIGHT if k % 2 == 1 else LEFT
        out.append(Footstep(min(k, n - 1) * l_step, (0.5 if side == LEFT else -0.5) * w, 0.0, side))
    return out


__all__ = [
    "FootstepZmp",
    "YawedFootTrajectory",
    "check_footsteps",
    "footstep_gait",
    "plan_footsteps",
    "relative_pose",
    "stand_feet",
    "straight_footsteps",
]
