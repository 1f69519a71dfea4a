r"""Plan continuation (receding horizon, issue #14): a new plan from a committed plan's state.

:func:`continue_plan` keeps a committed plan up to a **splice time** t_s -- the start of the
double support DS_k of its footstep k (a step boundary: both feet are on the ground and their
motion in DS_k depends only on footsteps 1..k) -- and plans the rest anew over a new footstep
list (new step length, a turn, a stop: :mod:`heeltoe_planner.commands`):

1. gait (section 2.3): the committed footsteps 1..k followed by the new ones, on the same
   timeline (start time, step time, DSR and sample time must not change: the committed samples
   keep their times); :func:`heeltoe_planner.turning.footstep_gait` checks only the new steps;
2. reference ZMP, transitions, feet: as :func:`heeltoe_planner.turning.plan_footsteps`;
3. trunk, eq. (4.3)-(4.7): the BVP (★) of :mod:`heeltoe_planner.three_mass` on the samples from
   t_{s-1} on, with the committed three-mass trunk's x_{s-1}, x_s as *initial conditions*
   (position and discrete velocity at t_s) instead of the rest at t = 0:
   :func:`heeltoe_planner.three_mass.solve_trunk_continued` (a sin² "start-velocity bump" of the
   reference after t_s, like the rest correction, takes the extra condition); the trunk then
   satisfies (★) at every interior sample of the concatenation, and its samples up to t_{s+1}
   are the committed ones;
4. the whole-body correction (:func:`heeltoe_planner.plan.whole_body_correction`) continued the
   same way: each pass solves the cart-table BVP for the trunk shift δ on the samples from
   t_{s-1} with δ_{s-1} = δ_s = 0 and no error fed back at t_s, so δ_{s+1} = 0 too; the first
   pass starts from the committed correction (published minus three-mass trunk), blended into
   the committed plan's final (standing) correction over the new plan's last step and end phase;
5. IK (6.4) and joint velocities (6.12)-(6.13) for the samples after t_s.

Result: a :class:`heeltoe_planner.plan.Plan` whose samples up to t_s equal the committed plan's
(exactly: they are copied) and whose trunk and joints are continuous in position and velocity
at t_s; ``summary`` gets ``splice_time_s``, ``splice_index``, ``splice_step`` and
``continuation_bump_m`` (the bump coefficients c_c per axis).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from heeltoe_model.finite_difference import first_difference, second_difference
from heeltoe_model.footstep import LEFT, RIGHT, Footstep
from heeltoe_model.inverse_kinematics import AnalyticLegIK, IKError, make_ik
from heeltoe_model.kinematics import RobotKinematics, whole_body_zmp_evaluator
from heeltoe_model.robot import RobotParams
from heeltoe_model.walk_params import InfeasibleGaitError, PlanningError, WalkParams
from heeltoe_msgs_py.contract import SIDES
from heeltoe_planner.commands import goal_footsteps, rest_footsteps, velocity_footsteps
from heeltoe_planner.plan import (
    MAX_FOOT_PITCH,
    TRUNK_THREE_MASS,
    TRUNK_WHOLE_BODY,
    WHOLE_BODY_ITERATIONS,
    WHOLE_BODY_SENSITIVITY,
    Plan,
)
from heeltoe_planner.plan_joints import _joint_velocities
from heeltoe_planner.plan_summary import summary_head
from heeltoe_planner.support_polygon import signed_distances
from heeltoe_planner.swing import SWING_HEIGHT
from heeltoe_planner.three_mass import PointMass, TrunkSolution, multi_mass_zmp, solve_trunk_continued
from heeltoe_planner.transition import TransitionSolution
from heeltoe_planner.turning import (
    _ik_yawed,
    footstep_gait,
    footstep_trajectories,
    footstep_zmp,
    mark_flat_ds,
    relative_twist,
    rolling_transitions,
    sole_targets,
    yaw_quaternions,
)

TIMELINE_FIELDS = ("step_time", "double_support_ratio", "start_time", "sample_time", "trunk_height", "heel_toe")


def committed_footsteps(plan: Plan) -> list[Footstep]:
    """The footsteps of a plan in the order they are taken (the landing pose of every SS)."""
    return [ph.swing_to for ph in plan.gait.phases if ph.kind == "ss" and ph.swing_to is not None]


def splice_times(plan: Plan) -> list[tuple[int, float]]:
    """(k, t_s) of every step boundary a continuation can start at: the start of each DS_k that
    is not the plan's closing one (nor flat: a DS without heel-toe roll is fine too)."""
    n = len(committed_footsteps(plan))
    return [(ph.step_index, float(ph.t0)) for ph in plan.gait.phases if ph.kind == "ds" and ph.step_index < n]


def splice_step_at(plan: Plan, t: float, lead: float = 0.0) -> tuple[int, float] | None:
    """The first step boundary (k, t_s) of ``plan`` with t_s >= t + lead, None if none is left."""
    for k, ts in splice_times(plan):
        if ts >= t + lead - 1e-9:
            return k, ts
    return None


def feet_after(plan: Plan, k: int) -> tuple[dict[str, Footstep], str]:
    """The footsteps (both feet) after step k of ``plan`` and the side that swings next."""
    cur = dict(plan.gait.phases[0].feet)
    steps = committed_footsteps(plan)
    for f in steps[:k]:
        cur[f.side] = f
    last = steps[k - 1].side if k >= 1 else LEFT
    return cur, RIGHT if last == LEFT else LEFT


def _old_three_mass(plan: Plan) -> np.ndarray:
    return np.asarray(plan.trunk_pos_three_mass if plan.trunk_pos_three_mass is not None else plan.trunk.pos)


def continue_plan(
    old: Plan,
    splice_step: int,
    steps: Sequence[Footstep],
    params: WalkParams | None = None,
    *,
    bump_time: float | None = None,
    swing_height: float = SWING_HEIGHT,
    max_foot_pitch: float | None = MAX_FOOT_PITCH,
    whole_body_iterations: int | None = None,
    kinematics: Any = None,
    ik: Any = None,
) -> Plan:
    """Continue ``old`` at the start of its DS_{splice_step} with the new footsteps ``steps``
    (module docstring).  ``params``: the new walking parameters (default the old plan's; the
    timeline fields :data:`TIMELINE_FIELDS` must be the old plan's); ``bump_time`` [s]: the
    start-velocity bump's duration (default one ``step_time``); ``whole_body_iterations``:
    passes of the continued whole-body correction (default: 3 if the old plan's trunk is
    ``whole_body``, else 0).  Raises :class:`PlanningError` / :class:`InfeasibleGaitError`
    naming the value and the limit."""

    tic = time.perf_counter()
    params, steps, t_s, T_b, done = _checked_continuation(old, splice_step, steps, params, bump_time)
    robot = old.robot
    start = dict(old.gait.phases[0].feet)
    stages: dict[str, float] = {}
    lap_t = [time.perf_counter()]

    def lap(name: str) -> None:
        now = time.perf_counter()
        stages[name] = 1e3 * (now - lap_t[0])
        lap_t[0] = now

    gait, rolling, t, s = _continued_gait(old, done, steps, params, start, t_s, max_foot_pitch)
    lap("gait_transition")
    zmp_traj = footstep_zmp(gait, rolling)
    zmp_ref = np.asarray(zmp_traj.evaluate(t), dtype=float)
    feet = footstep_trajectories(gait, t, rolling, swing_height)
    masses = _foot_masses(feet, robot)
    n = t.size
    old3m = _old_three_mass(old)
    lap("zmp_feet")
    tr = _continued_trunk(old, old3m, gait, t, s, zmp_ref, masses, params, T_b)
    pos3 = np.vstack([old3m[: s - 1], tr.pos])
    pos3[:, 2] = params.trunk_height
    zmp = np.vstack([old.zmp[:s], tr.zmp[1:]])
    zmp_interp = np.vstack([np.asarray(old.zmp_interpolated)[:s], zmp_ref[s:]])
    base_yaw = 0.5 * (feet[LEFT].yaw + feet[RIGHT].yaw)
    base_yaw_rate = 0.5 * (feet[LEFT].yaw_vel + feet[RIGHT].yaw_vel)
    kin = kinematics if kinematics is not None else RobotKinematics(robot)
    ik_solver = ik if ik is not None else make_ik(params.ik_method, robot)
    wb_iters = _kept_trunk_model(old, whole_body_iterations)
    lap("trunk")
    base, wb_history, q_known = _continued_whole_body(
        old, pos3, old3m, t, s, zmp, feet, base_yaw, params, kin, int(wb_iters), T_b, ik_solver)
    lap("whole_body_correction")
    vel = np.column_stack([first_difference(t, base[:, :2]), np.zeros(n)])
    acc = np.column_stack([second_difference(t, base[:, :2]), np.zeros(n)])
    # IK and joint velocities after the splice; the committed samples up to t_s are copied
    j0 = s + 1
    q, dq = _continued_joints(old, j0, feet, base, vel, base_yaw, base_yaw_rate, kin, ik_solver, q_known)
    lap("ik_joint_velocities")
    quat, sole, sole_vel, contact = _spliced_trunk_feet(old, j0, feet, base, vel, acc, base_yaw)
    trunk, zmp3, zmp3_pub = _continued_three_mass(t, pos3, base, acc, masses, robot, zmp, zmp_interp, tr)
    summary = _continued_summary(
        params, gait, t, j0, zmp, trunk, tr, rolling, q, dq, acc, zmp3, zmp3_pub, wb_history,
        footsteps=len(done) + len(steps), splice=(float(t_s), int(s), int(splice_step)),
    )
    summary["planning_time_ms"] = 1e3 * (time.perf_counter() - tic)
    lap("summary")
    summary["timing_ms"] = stages
    return Plan(
        params=params, robot=robot, gait=gait, zmp_traj=zmp_traj, t=t, zmp=zmp, zmp_interpolated=zmp_interp,
        trunk_pos=base, trunk_vel=vel, trunk_acc=acc, trunk_quat=quat, sole=sole, sole_vel=sole_vel,
        contact=contact, q=q, dq=dq, transition=next(iter(rolling.values()), old.transition), corrected_segments=(),
        three_mass_zmp=zmp3, feet=feet, trunk=trunk, summary=summary, trunk_pos_three_mass=pos3,
        whole_body_zmp=None, three_mass_zmp_published=zmp3_pub,
    )


def _foot_masses(feet: Mapping[str, Any], robot: RobotParams) -> dict[str, PointMass]:
    """The three-mass model's foot masses (2.2): each leg's mass at its ankle point."""
    masses = {}
    for side, f in feet.items():
        pos, _, acc = f.point(0.0, robot.ankle_height)
        masses[side] = PointMass(robot.leg_mass, pos, acc)
    return masses


def _continued_three_mass(
    t: np.ndarray, pos3: np.ndarray, base: np.ndarray, acc: np.ndarray, masses: Mapping[str, PointMass],
    robot: RobotParams, zmp: np.ndarray, zmp_interp: np.ndarray, tr: TrunkSolution,
) -> tuple[TrunkSolution, np.ndarray, np.ndarray]:
    """The continued plan's three-mass trunk ``pos3`` as a TrunkSolution, with the eq. (2.3) ZMP
    of it and of the published trunk ``base`` (acceleration ``acc``)."""
    n = t.size
    acc3 = np.column_stack([second_difference(t, pos3[:, :2]), np.zeros(n)])
    zmp3 = multi_mass_zmp([masses[LEFT], PointMass(robot.trunk_mass, pos3, acc3), masses[RIGHT]])
    zmp3_pub = multi_mass_zmp([masses[LEFT], PointMass(robot.trunk_mass, base, acc), masses[RIGHT]])
    trunk = TrunkSolution(
        t, pos3, np.column_stack([first_difference(t, pos3[:, :2]), np.zeros(n)]), acc3, zmp,
        zmp - zmp_interp, tr.coefficients, tr.snap,
    )
    return trunk, zmp3, zmp3_pub


def _continued_gait(
    old: Plan, done: list[Footstep], steps: list[Footstep], params: WalkParams, start: dict[str, Footstep],
    t_s: float, max_foot_pitch: float | None,
) -> tuple[Any, dict[int, TransitionSolution], np.ndarray, int]:
    """The continued gait of :func:`continue_plan` (the committed footsteps ``done`` then
    ``steps``), its rolling transitions (eq. 4.1-4.2), sample times and the splice index s
    (raises PlanningError if t_s is not a common sample of both plans)."""
    robot = old.robot
    gait = footstep_gait(done + steps, params, robot, start, checked_from=len(done))
    rolling = rolling_transitions(gait, robot, params.heel_toe, max_foot_pitch)
    gait = mark_flat_ds(gait, rolling)
    t = gait.sample_times()
    dt = params.sample_time
    s = int(round(t_s / dt))
    if s < 2 or s + 2 >= t.size or abs(t[s] - t_s) > 1e-9 or s + 1 >= old.t.size or not np.allclose(t[: s + 2], old.t[: s + 2]):
        raise PlanningError(f"the splice time {t_s:.4f} s is not a common sample of the committed and the new plan")
    return gait, rolling, t, s


def _kept_trunk_model(old: Plan, whole_body_iterations: int | None) -> int:
    """The whole-body passes of a continuation (default: 3 for a ``whole_body`` committed trunk,
    else 0); raises PlanningError if they would change the committed plan's trunk model."""
    old_model = str(old.summary.get("trunk_model", TRUNK_THREE_MASS))
    if whole_body_iterations is None:
        whole_body_iterations = WHOLE_BODY_ITERATIONS if old_model == TRUNK_WHOLE_BODY else 0
    if (whole_body_iterations > 0) != (old_model == TRUNK_WHOLE_BODY):
        raise PlanningError(
            f"whole_body_iterations = {whole_body_iterations} contradicts the committed plan's trunk model "
            f"{old_model!r}: a continuation keeps the trunk model"
        )
    return whole_body_iterations


def _spliced_trunk_feet(
    old: Plan, j0: int, feet: Mapping[str, Any], base: np.ndarray, vel: np.ndarray, acc: np.ndarray,
    base_yaw: np.ndarray,
) -> tuple[np.ndarray, dict[str, np.ndarray], dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The committed samples up to t_s (indices < ``j0``) copied into the trunk ``base``, ``vel``,
    ``acc`` (in place); returns the trunk orientation (yaw quaternions after the splice) and the
    soles' poses, velocities and contact states, committed then continued."""
    quat = yaw_quaternions(base_yaw)
    quat[:j0] = np.asarray(old.trunk_quat)[:j0]
    base[:j0] = np.asarray(old.trunk_pos)[:j0]
    vel[:j0], acc[:j0] = np.asarray(old.trunk_vel)[:j0], np.asarray(old.trunk_acc)[:j0]
    sole = {sd: np.vstack([np.asarray(old.sole[sd])[:j0], feet[sd].pose[j0:]]) for sd in SIDES}
    sole_vel = {sd: np.vstack([np.asarray(old.sole_vel[sd])[:j0], feet[sd].vel[j0:]]) for sd in SIDES}
    contact = {sd: np.concatenate([np.asarray(old.contact[sd])[:j0], feet[sd].contact[j0:]]) for sd in SIDES}
    return quat, sole, sole_vel, contact


def _continued_summary(
    params: WalkParams, gait: Any, t: np.ndarray, j0: int, zmp: np.ndarray, trunk: TrunkSolution, tr: TrunkSolution,
    rolling: Mapping[int, TransitionSolution], q: np.ndarray, dq: np.ndarray, acc: np.ndarray, zmp3: np.ndarray,
    zmp3_pub: np.ndarray, wb_history: list[float], *, footsteps: int, splice: tuple[float, int, int],
) -> dict[str, Any]:
    """The summary of a continued plan (:func:`continue_plan`; margins and errors after the
    splice, samples >= ``j0``); ``splice``: (t_s, its sample index, its step)."""
    n = t.size
    mode = "thesis" if params.heel_toe else "hull"
    margin = signed_distances(gait, t[j0:], zmp[j0:], mode=mode)
    summary: dict[str, Any] = {
        **summary_head(params, t, n),
        "trunk_model": TRUNK_WHOLE_BODY if wb_history else TRUNK_THREE_MASS,
        "footsteps": footsteps,
        "rolling_steps": len(rolling),
        "splice_time_s": splice[0],
        "splice_index": splice[1],
        "splice_step": splice[2],
        "continuation_bump_m": tr.coefficients[:, 0].tolist(),
        "continuation_snap_m": tr.snap[0].tolist(),
        "min_zmp_margin_m": float(np.min(margin)),
        "min_zmp_margin_t_s": float(t[j0 + int(np.argmin(margin))]),
        "three_mass_zmp_error_max_m": float(np.max(np.abs(zmp3[j0:] - zmp[j0:]))),
        "rest_correction_max_m": float(np.max(np.abs(trunk.correction))),
        "max_joint_speed_rad_s": float(np.max(np.abs(dq))),
        "max_hip_yaw_rad": float(np.max(np.abs(q[:, [0, 6]]))),
        "max_trunk_acc_m_s2": float(np.max(np.linalg.norm(acc, axis=1))),
        "max_transition_residual_m": max((sol.max_residual for sol in rolling.values()), default=0.0),
        "published_three_mass_zmp_error_max_m": float(np.max(np.abs(zmp3_pub[j0:] - zmp[j0:]))),
    }
    if wb_history:
        summary["whole_body_correction_rms_m"] = wb_history
    return summary


def _checked_continuation(
    old: Plan, splice_step: int, steps: Sequence[Footstep], params: WalkParams | None, bump_time: float | None,
) -> tuple[WalkParams, list[Footstep], float, float, list[Footstep]]:
    """:func:`continue_plan`'s input checks: (params, steps, splice time t_s [s], bump time T_b [s],
    the committed footsteps 1..k); raises naming the value and the limit."""
    if not isinstance(old, Plan):
        raise PlanningError(f"old must be a Plan, got {type(old).__name__}")
    params = old.params if params is None else params
    if not isinstance(params, WalkParams):
        raise PlanningError(f"params must be a WalkParams, got {type(params).__name__}")
    for name in TIMELINE_FIELDS:
        if getattr(params, name) != getattr(old.params, name):
            raise PlanningError(
                f"{name} = {getattr(params, name)} differs from the committed plan's {getattr(old.params, name)}: "
                "a continuation keeps the timeline (it takes effect with a new walk)"
            )
    steps = list(steps)
    if not steps:
        raise PlanningError("a continuation needs at least one new footstep (the closing step included)")
    bounds = dict(splice_times(old))
    if splice_step not in bounds:
        raise PlanningError(
            f"splice_step = {splice_step}: the committed plan can be continued at the start of DS_k for k in "
            f"{sorted(bounds)} (not its closing step)"
        )
    t_s = bounds[splice_step]
    T_b = float(params.step_time if bump_time is None else bump_time)
    if not (math.isfinite(T_b) and 0.0 < T_b):
        raise PlanningError(f"bump_time = {T_b} s must be > 0")
    done = committed_footsteps(old)[:splice_step]
    if steps[0].side == done[-1].side:
        raise InfeasibleGaitError(
            f"the first new footstep is the {steps[0].side} foot, which took the committed step {splice_step} "
            "(the feet must alternate)"
        )
    return params, steps, t_s, T_b, done


def _continued_trunk(
    old: Plan, old3m: np.ndarray, gait: Any, t: np.ndarray, s: int, zmp_ref: np.ndarray, masses: dict[str, Any],
    params: WalkParams, T_b: float,
) -> Any:
    """Step 3 of the module docstring: the BVP (★), eq. (4.3)-(4.7), on the samples from t_{s-1}
    on with the committed three-mass trunk's x_{s-1}, x_s as initial conditions, ending at rest
    between the last footsteps (:func:`heeltoe_planner.three_mass.solve_trunk_continued`)."""

    last = gait.phases[-1].feet
    end_xy = (0.5 * (last[LEFT].x + last[RIGHT].x), 0.5 * (last[LEFT].y + last[RIGHT].y))
    i0 = s - 1  # the sub-grid of the continued BVP starts one sample before the splice
    sub = slice(i0, None)
    sub_masses = [PointMass(m.mass, m.pos[sub], m.acc[sub]) for m in (masses[LEFT], masses[RIGHT])]
    return solve_trunk_continued(
        t[sub], zmp_ref[sub], sub_masses, old.robot.trunk_mass, params.trunk_height, tuple(old3m[i0, :2]),
        tuple(old3m[s, :2]), end_xy, zmp_splice=tuple(old.zmp[s]), bump_time=T_b, end_time=params.end_time,
    )


def _continued_whole_body(
    old: Plan, pos3: np.ndarray, old3m: np.ndarray, t: np.ndarray, s: int, zmp: np.ndarray, feet: dict[str, Any],
    base_yaw: np.ndarray, params: WalkParams, kin: Any, iterations: int, T_b: float, ik_solver: Any,
) -> tuple[np.ndarray, list[float], np.ndarray | None]:
    """Step 4 of the module docstring: the whole-body correction continued from t_{s-1} (the
    cart-table BVP for the trunk shift δ with δ_{s-1} = δ_s = 0, ``iterations`` passes, starting
    from the committed correction blended into its final one).  Returns the corrected trunk
    positions, the whole-body ZMP error RMS [m] before each pass and after the last, and the
    joint angles (N, 12) of the last pass from two samples before t_{s-1} on if it saturated no
    sample and ``ik_solver`` is the same AnalyticLegIK model (bit for bit its answer), else None;
    ``iterations`` 0: (a copy of pos3, [], None)."""

    if iterations <= 0:
        return pos3.copy(), [], None
    n = t.size
    i0 = s - 1
    d_old = np.asarray(old.trunk_pos) - old3m  # the committed whole-body correction
    m = min(n, d_old.shape[0])
    d_ext = np.vstack([d_old[:m], np.repeat(d_old[m - 1 : m], n - m, axis=0)])
    # ... blended into the committed plan's final (standing) correction over the new plan's
    # last step and end phase: the static offset of the stand pose the new plan ends in too
    w = _smooth((t - (t[-1] - params.end_time - params.step_time)) / (params.end_time + params.step_time))
    d_ext = (1.0 - w)[:, None] * d_ext + w[:, None] * d_old[-1][None, :]
    base = pos3 + d_ext
    base[: s + 2] = np.asarray(old.trunk_pos)[: s + 2]  # exactly the committed samples
    sat = AnalyticLegIK(old.robot, saturate=True)
    w0 = max(0, i0 - 2)  # whole-body ZMP from two samples earlier: central differences at t_{s-1}
    tw = t[w0:]
    quat_w = yaw_quaternions(base_yaw[w0:])
    wb_of = whole_body_zmp_evaluator(kin, tw, quat_w)
    z_c = None
    feet_w = {k_: _slice_foot(f, w0) for k_, f in feet.items()}
    rotations: dict[str, np.ndarray] = {}
    history: list[float] = []
    saturated: list[bool] = []
    for it in range(iterations + 1):
        qw = _ik_yawed(sat, feet_w, base[w0:], base_yaw[w0:], rotations, saturated)
        if z_c is None:
            z_c = float(kin.com(base[i0], quat_w[i0 - w0], qw[i0 - w0])[2])
        wb = wb_of(base[w0:], qw)[i0 - w0 :]
        e = wb - zmp[i0:]
        history.append(float(np.sqrt(np.mean(np.sum(e[2:] * e[2:], axis=1)))))
        if it == iterations:
            break
        rhs = -e / WHOLE_BODY_SENSITIVITY
        rhs[:2] = 0.0  # the committed samples are not corrected again
        delta = solve_trunk_continued(
            t[i0:], rhs, (), 1.0, z_c, (0.0, 0.0), (0.0, 0.0), tuple(rhs[-1]), bump_time=T_b
        ).pos[:, :2]
        base[i0:, :2] += delta
    known = None
    if not saturated[-1] and sat.same_model(ik_solver):
        known = np.zeros((n, 12))
        known[w0:] = qw
    return base, history, known


def _continued_joints(
    old: Plan, j0: int, feet: dict[str, Any], base: np.ndarray, vel: np.ndarray, base_yaw: np.ndarray,
    base_yaw_rate: np.ndarray, kin: Any, ik_solver: Any, known: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Step 5: joint angles by IK (6.4) and velocities (6.12)-(6.13) for the samples from ``j0``
    on (``known``: ``ik_solver``'s angles, already solved); the committed samples before ``j0`` are copied."""

    n = base.shape[0]
    q = np.zeros((n, 12))
    dq = np.zeros((n, 12))
    q[:j0], dq[:j0] = np.asarray(old.q)[:j0], np.asarray(old.dq)[:j0]
    for j, side in enumerate(SIDES):
        f = _slice_foot(feet[side], j0)
        try:
            q[j0:, 6 * j : 6 * j + 6] = (
                ik_solver.solve_many(side, *sole_targets(f, base[j0:], base_yaw[j0:]))
                if known is None else known[j0:, 6 * j : 6 * j + 6]
            )
        except IKError as err:
            raise InfeasibleGaitError(f"inverse kinematics (6.4) fails for the {side} leg of the continuation: {err}") from err
        twist = relative_twist(f, base[j0:], vel[j0:], base_yaw[j0:], base_yaw_rate[j0:])
        dq[j0:, 6 * j : 6 * j + 6] = _joint_velocities(kin, side, q[j0:, 6 * j : 6 * j + 6], twist)
    return q, dq


def _smooth(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)


def _slice_foot(f: Any, i: int) -> Any:
    """A (yawed) foot trajectory from sample i on."""
    kw: dict[str, Any] = {"t": f.t[i:], "pose": f.pose[i:], "vel": f.vel[i:], "acc": f.acc[i:], "contact": f.contact[i:]}
    for name in ("yaw", "yaw_vel", "yaw_acc"):
        if hasattr(f, name):
            kw[name] = getattr(f, name)[i:]
    return replace(f, **kw)


def continuation_footsteps(
    old: Plan,
    splice_step: int,
    params: WalkParams,
    *,
    cmd: Sequence[float] | None = None,
    goal: Sequence[float] | None = None,
    n_steps: int = 4,
    robot: RobotParams | None = None,
) -> list[Footstep]:
    """The new footsteps after step ``splice_step`` of ``old`` for a velocity command (v_x, v_y,
    ω_z) held for ``n_steps`` steps and then to rest, or for a goal pose (x, y, ψ) in odom
    (:mod:`heeltoe_planner.commands`); a zero command gives the steps to rest."""

    feet, nxt = feet_after(old, splice_step)
    if (cmd is None) == (goal is None):
        raise PlanningError("give exactly one of cmd and goal")
    if goal is not None:
        out = goal_footsteps(feet, nxt, goal, params, robot=robot)
    else:
        out = velocity_footsteps(feet, nxt, cmd, params, n_steps, then_rest=True, robot=robot)  # type: ignore[arg-type]
    if not out:  # already at rest with the feet side by side: step in place once to close the walk
        out = rest_footsteps(feet, nxt, params, alternate=True) or [feet[nxt]]
    return out


__all__ = [
    "TIMELINE_FIELDS",
    "committed_footsteps",
    "continuation_footsteps",
    "continue_plan",
    "feet_after",
    "splice_step_at",
    "splice_times",
]
